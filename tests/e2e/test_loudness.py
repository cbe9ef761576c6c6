"""Loudness still means distance in a busy street: measured on rendered WAVs (Python render API,
scenes with known truth) and on the sidecar's limiter report."""

import math

import numpy as np
import pytest

from sonify.inputs.timeline import scene_timeline
from sonify.objects import find_objects
from sonify.pipeline import encode, resolve
from sonify.preset import load_preset
from sonify.render.offline import render_offline
from sonify.scene import Camera, Scene, SceneObject

PERSON = SceneObject(kind="person", name="pedestrian", x_m=0.0, y_m=5.12, velocity_mps=(0.0, -0.8))
WALL = SceneObject(kind="wall", name="wall", start_m=(1.4, 0.5), end_m=(1.4, 9.0), height_m=2.0)
WALK_S = 4.7


def render(resolved, *objects, duration=WALK_S):
    s = Scene(camera=Camera(), objects=tuple(objects), duration_s=duration)
    return render_offline(scene_timeline(s, resolved, 15.0, None, {"kind": "test"}), resolved)


def windows_db(audio, sr, width_s=0.5):
    n = int(width_s * sr)
    a = audio.astype(np.float64)
    return np.array([10 * math.log10(np.mean(a[i * n:(i + 1) * n] ** 2) + 1e-30) for i in range(len(a) // n)])


@pytest.fixture(scope="module", params=["visual-system", "default"])
def street(request):
    r = resolve(load_preset(request.param))
    return r, render(r, PERSON, WALL), render(r, WALL)


def test_the_walk_spans_4_7_to_1_1_m():
    s = Scene(camera=Camera(), objects=(PERSON,))
    first, last = find_objects(s.grid(15, 16, 0.0)), find_objects(s.grid(15, 16, WALK_S - 1 / 15))
    assert first[0].nearest_m == pytest.approx(4.7, abs=0.05) and last[0].nearest_m == pytest.approx(1.1, abs=0.05)


def test_the_persons_part_rises_by_the_law_and_never_falls(street):
    """The person's part = the mix minus the wall alone, sample by sample (the static wall runs the
    same oscillators from the first sample in both renders, so the difference is exactly what the
    person adds): it rises >= 18 dB over the walk and never falls > 1 dB between 0.5 s windows."""
    r, both, wall = street
    sr = both.rendered.sample_rate
    part = windows_db(both.rendered.audio - wall.rendered.audio, sr)
    assert part[-1] - part[0] >= 18.0, part
    assert np.min(np.diff(part)) >= -1.0, part
    assert both.sidecar["limiter"]["limited_blocks"] == 0         # nothing squashed on the way


def test_the_wall_stays_within_1_db_and_keeps_its_gains_beside_the_person(street):
    r, both, wall = street
    alone = windows_db(wall.rendered.audio, wall.rendered.sample_rate)
    assert np.ptp(alone) <= 1.0, alone
    # in the mix, the wall's own voices keep the power they have alone (the cues, frame by frame):
    # an approaching person neither ducks nor swells it
    s_both = Scene(camera=Camera(), objects=(PERSON, WALL), duration_s=WALK_S)
    s_wall = Scene(camera=Camera(), objects=(WALL,), duration_s=WALK_S)
    tl = lambda s: scene_timeline(s, r, 15.0, None, {"kind": "test"})   # noqa: E731
    def power(voices):   # same-pitch voices add in amplitude (one oscillator), pitches in power
        per_pitch = {}
        for x in voices:
            per_pitch[x.freq_hz] = per_pitch.get(x.freq_hz, 0.0) + x.gain
        return sum(a * a for a in per_pitch.values())

    for (gb, cb), (gw, cw) in zip(encode(tl(s_both), r), encode(tl(s_wall), r)):
        with np.errstate(invalid="ignore"):
            wall_cells = np.isfinite(gw.distance) & (np.abs(gb.distance - gw.distance) < 1e-6)
        mine = [x for x in cb.voices if wall_cells[x.key[1], x.key[2]]]
        if mine:
            assert abs(10 * math.log10(power(mine) / power(cw.voices))) <= 1.0


def test_a_pole_and_a_wall_at_the_same_distance_sound_within_3_db():
    r = resolve(load_preset("visual-system"))
    pole = render(r, SceneObject(kind="pole", x_m=0.0, y_m=2.0, radius_m=0.08, height_m=2.5), duration=1.0)
    wall = render(r, SceneObject(kind="wall", start_m=(-3.0, 2.0), end_m=(3.0, 2.0), height_m=2.5), duration=1.0)
    lp = windows_db(pole.rendered.audio, pole.rendered.sample_rate)[1]
    lw = windows_db(wall.rendered.audio, wall.rendered.sample_rate)[1]
    assert abs(lp - lw) <= 3.0, (lp, lw)


@pytest.mark.parametrize("preset", ["visual-system", "default"])
def test_the_demo_street_rarely_touches_the_limiter(preset):
    """The built-in demo street (pole, wall, approaching person): the sidecar reports the limiter's
    gain reduction, and it acts in at most 5 % of blocks (it was 120 of 120 before per-object
    loudness)."""
    from importlib import resources

    from sonify.params import tomllib

    text = (resources.files("sonify") / "data" / "demo-street.toml").read_text(encoding="utf-8")
    scene = Scene.from_table(tomllib.loads(text))
    r = resolve(load_preset(preset))
    side = render_offline(scene_timeline(scene, r, 15.0, None, {"kind": "test"}), r).sidecar
    lim = side["limiter"]
    assert set(lim) == {"blocks", "limited_blocks", "limited_fraction", "max_gain_reduction_db",
                        "p99_gain_reduction_db"}
    assert lim["blocks"] > 0 and lim["limited_fraction"] <= 0.05, lim
    assert lim["limited_blocks"] == side["limited_blocks"]
