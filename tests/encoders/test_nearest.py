"""nearest encoder: the contract; one voice for the nearest obstacle only, panned to it, pitched by
its height, bleeping faster and louder when nearer, measured on cues and on rendered WAVs."""

import numpy as np
import pytest
import soundfile as sf

from sonify.encoders.nearest import NearestEncoder, NearestParams
from sonify.encoders._pulses import rate_for
from sonify.scene import Camera, Scene, SceneObject
from sonify.testing import check_encoder

CAM = Camera(height_m=1.2, pitch_deg=10.0, max_range_m=8.0)


def test_nearest_keeps_the_encoder_contract():
    assert "hole" in check_encoder(NearestEncoder).events


def test_only_the_nearest_sounds_at_its_direction():
    scene = Scene(camera=CAM, objects=(SceneObject(kind="pole", x_m=-0.6, y_m=1.5, height_m=2.0),
                                       SceneObject(kind="box", x_m=0.8, y_m=3.0, height_m=1.0)))
    grid = scene.grid(15, 16)
    enc = NearestEncoder()
    v = enc.encode(grid, enc.new_state()).voices
    assert len(v) == 1 and v[0].azimuth_deg < -10      # the pole, on the left (atan(-0.6 / ~1.5))
    assert v[0].azimuth_deg == pytest.approx(np.degrees(np.arctan2(-0.6, 1.5)), abs=60 / 16)


def test_height_sets_the_pitch():
    low = Scene(camera=CAM, objects=(SceneObject(kind="box", y_m=2.0, height_m=0.3),))
    sign = Scene(camera=CAM, objects=(SceneObject(kind="box", y_m=2.0, height_m=0.3, base_m=1.5),))
    enc = NearestEncoder()
    f = [enc.encode(s.grid(15, 16), enc.new_state()).voices[0].freq_hz for s in (low, sign)]
    assert f[1] > 2 * f[0]                              # a head-height sign is more than an octave above a kerb-high box


def bleeps(enc, grid, seconds=4.0, fps=15.0):
    state = enc.new_state()
    on = [bool(enc.encode(grid.at_time(k / fps), state).voices) for k in range(int(seconds * fps))]
    starts = [k / fps for k in range(len(on)) if on[k] and (k == 0 or not on[k - 1])]
    return (len(starts) - 1) / (starts[-1] - starts[0])


@pytest.mark.parametrize("z", [0.5, 1.5, 3.0, 4.5])
def test_bleep_rate_follows_distance(z):
    d = np.full((15, 16), np.inf, np.float32)
    d[7, 8] = z
    from sonify.grid import DepthGrid
    grid = DepthGrid(d, np.ones((15, 16)), 60.0, 45.0)
    p = NearestParams()
    assert bleeps(NearestEncoder(), grid) == pytest.approx(rate_for(z, p.min_distance_m, p.max_distance_m,
                                                                    p.rate_near_hz, p.rate_far_hz), rel=0.08)


def test_rendered_bleeps_are_faster_and_louder_when_nearer(tmp_path, run_cli):
    out = []
    for y in (1.0, 4.0):
        path = tmp_path / "s.toml"
        path.write_text(f'[scene]\nduration_s = 4.0\n[camera]\nheight_m = 1.2\npitch_deg = 10.0\n'
                        f'[[object]]\nkind = "pole"\nx_m = 0.4\ny_m = {y}\nheight_m = 2.0\n')
        assert run_cli("render", path, "-o", tmp_path / "o.wav", "--preset", "nearest")[0] == 0
        x, sr = sf.read(str(tmp_path / "o.wav"), dtype="float64")
        env = np.sqrt(np.convolve(x.sum(axis=1) ** 2, np.ones(480) / 480, mode="same"))
        db = 20 * np.log10(env + 1e-9)
        on = db > db.max() - 15
        starts = np.flatnonzero(on[1:] & ~on[:-1]) / sr
        out.append(((len(starts) - 1) / (starts[-1] - starts[0]), db.max(), x[:, 0].std() < x[:, 1].std()))
    (fast, loud, right1), (slow, quiet, right2) = out
    assert fast > 2 * slow and loud > quiet + 10 and right1 and right2


def _bleep_azimuths(x, sr):
    """The direction of each bleep in a rendered WAV: its left/right level ratio inverted through
    the pan law (one value per 20 ms window that carries a bleep)."""
    from sonify.audio.engine import AudioParams
    from sonify.audio.pan import pan_gains

    win = int(0.02 * sr)
    n = len(x) // win
    frames = x[: n * win].reshape(n, win, 2)
    rms = np.sqrt((frames ** 2).mean(axis=1))
    on = rms.sum(axis=1) > rms.sum(axis=1).max() * 0.3
    az = np.linspace(-90, 90, 3601)
    gl, gr = pan_gains(AudioParams(), az)
    ratio = 20 * np.log10(np.abs(gl) / np.maximum(np.abs(gr), 1e-12))
    got = 20 * np.log10(rms[on, 0] / np.maximum(rms[on, 1], 1e-12))
    return az[np.argmin(np.abs(ratio[None, :] - got[:, None]), axis=1)]


def test_a_frontal_barrier_straight_ahead_holds_the_pan_in_the_middle(tmp_path, run_cli):
    """A barrier 2 m wide straight ahead: every point of it has the same optical-axis depth; the
    nearest by range is the one straight ahead (its geometry), and the pan stays there."""
    path = tmp_path / "barrier.toml"
    path.write_text('[scene]\nduration_s = 3.0\n[camera]\nheight_m = 1.2\npitch_deg = 10.0\n'
                    '[[object]]\nkind = "wall"\nstart_m = [-1.0, 2.0]\nend_m = [1.0, 2.0]\nheight_m = 1.0\n'
                    'thickness_m = 0.1\n')
    assert run_cli("render", path, "-o", tmp_path / "o.wav", "--preset", "nearest")[0] == 0
    x, sr = sf.read(str(tmp_path / "o.wav"), dtype="float64")
    az = _bleep_azimuths(x, sr)
    assert az.size > 10 and np.all(np.abs(az) <= 5.0), az
    sides = np.sign(az[np.abs(az) > 1.0])
    assert np.count_nonzero(np.diff(sides)) == 0


def test_an_obstacle_outside_the_walking_corridor_is_not_the_nearest():
    """A pole 1.0 m to the side at 1.5 m is outside the 1.6 m corridor; a box 0.65 m off the axis at
    3 m is in it: the box sounds (geometry: |x| - half its width vs half the corridor)."""
    scene = Scene(camera=CAM, objects=(SceneObject(kind="pole", x_m=-1.0, y_m=1.5, radius_m=0.05, height_m=2.0),
                                       SceneObject(kind="box", x_m=0.65, y_m=3.0, width_m=0.3, height_m=1.0)))
    enc = NearestEncoder()
    z, az, _, _ = enc.nearest(scene.grid(15, 16))
    assert az > 0 and z == pytest.approx(float(np.hypot(0.5, 2.85)), abs=0.3)
    narrow = NearestEncoder(NearestParams(corridor_width_m=0.6)).nearest(scene.grid(15, 16))
    assert narrow is None  # the box (0.5..0.8 m right) is outside a 0.6 m corridor
