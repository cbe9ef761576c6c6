"""objects encoder: the contract; three boxes ranked by C = Csize + Cdepth + Cdev computed from the
scene's truth, the top K voiced in that order; an object moving across the view keeps its id and
its voice (key, pitch, timbre) while its pan follows it, measured on cues and on the rendered WAV."""

import math

import numpy as np
import pytest
import soundfile as sf

from sonify.encoders.objects import ObjectsEncoder, ObjectsParams
from sonify.scene import Camera, Hole, Scene, SceneObject
from sonify.testing import check_encoder

CAM = Camera(height_m=1.2, pitch_deg=10.0, hfov_deg=60.0, vfov_deg=45.0, max_range_m=8.0)
BOXES = (  # (x, y, width, length, height): different sizes and distances
    SceneObject(kind="box", name="small near", x_m=-0.9, y_m=1.8, width_m=0.4, length_m=0.4, height_m=0.5),
    SceneObject(kind="box", name="big middle", x_m=0.3, y_m=3.2, width_m=1.2, length_m=0.5, height_m=1.4),
    SceneObject(kind="box", name="medium far", x_m=1.9, y_m=4.5, width_m=0.6, length_m=0.5, height_m=0.9),
)


def truth_importance(boxes, cols=16):
    """C from the scene's geometry: S = width x height, Z = the front face's depth at the box's
    top (the nearest point), D = |image X| of the box's centre, floored at half a column."""
    p, t = math.radians(CAM.pitch_deg), math.tan(math.radians(CAM.hfov_deg) / 2)
    s = np.array([b.width_m * b.height_m for b in boxes])
    z = np.array([(b.y_m - b.length_m / 2) * math.cos(p) + (CAM.height_m - b.height_m) * math.sin(p) for b in boxes])
    zc = np.array([b.y_m * math.cos(p) + (CAM.height_m - b.height_m / 2) * math.sin(p) for b in boxes])
    dev = np.maximum(np.abs(np.array([b.x_m for b in boxes]) / zc / t), 1 / cols)
    return s / s.max() + z.min() / z + dev.min() / dev


def test_objects_keeps_the_encoder_contract():
    assert "hole" in check_encoder(ObjectsEncoder).events


def test_the_top_k_follow_the_importance_order():
    truth = truth_importance(BOXES)
    order = list(np.argsort(-truth))
    assert np.min(np.abs(np.diff(np.sort(truth)))) > 0.15           # a ranking worth testing
    grid = Scene(camera=CAM, objects=BOXES).grid(15, 16)
    enc = ObjectsEncoder(ObjectsParams(voices=3))
    state = enc.new_state()
    enc.encode(grid, state)
    got = state["objects"]
    assert [o["importance"] for o in got] == pytest.approx(sorted(truth, reverse=True), abs=0.12)
    az_truth = [math.degrees(math.atan2(b.x_m, b.y_m)) for b in BOXES]
    assert [o["azimuth_deg"] for o in got] == pytest.approx([az_truth[i] for i in order], abs=4.0)
    for k in (1, 2):
        enc = ObjectsEncoder(ObjectsParams(voices=k))
        voices = enc.encode(grid, enc.new_state()).voices
        assert sorted(v.azimuth_deg for v in voices) == pytest.approx(sorted(az_truth[i] for i in order[:k]), abs=4.0)


def test_size_sets_the_timbre_and_distance_the_loudness():
    grid = Scene(camera=CAM, objects=BOXES).grid(15, 16)
    enc = ObjectsEncoder()
    voices = {round(v.azimuth_deg): v for v in enc.encode(grid, enc.new_state()).voices}
    by_az = sorted(voices.values(), key=lambda v: v.azimuth_deg)          # small near, big middle, medium far
    assert by_az[1].timbre == "harmonic" and by_az[0].timbre == "sine"
    assert by_az[0].gain > by_az[1].gain > by_az[2].gain                    # nearer = louder


def test_a_moving_object_keeps_its_id_and_voice(tmp_path, run_cli):
    path = tmp_path / "cross.toml"
    path.write_text('[scene]\nduration_s = 4.0\n[camera]\nheight_m = 1.2\npitch_deg = 10.0\n'
                    '[[object]]\nkind = "person"\nx_m = -1.4\ny_m = 3.0\nvelocity_mps = [0.7, 0.0]\n')
    scene = Scene.load(path)
    enc = ObjectsEncoder()
    state = enc.new_state()
    frames = [enc.encode(scene.grid(15, 16, t=k / 15), state) for k in range(60)]
    keys = {v.key for c in frames for v in c.voices}
    assert len(keys) == 1                                           # one id, one voice, all the way
    az = [c.voices[0].azimuth_deg for c in frames]
    assert az[0] < -20 and az[-1] > 20 and np.all(np.diff(az) > -1.0)
    assert len({(c.voices[0].freq_hz, c.voices[0].timbre) for c in frames}) == 1
    assert run_cli("render", path, "-o", tmp_path / "o.wav", "--preset", "sound-of-vision")[0] == 0
    x, sr = sf.read(str(tmp_path / "o.wav"), dtype="float64")
    half = [x[int(a * sr):int(b * sr)] for a, b in ((0.2, 1.0), (3.0, 3.8))]
    balance = [20 * np.log10(h[:, 0].std() / h[:, 1].std()) for h in half]
    assert balance[0] > 3 and balance[1] < -3                        # heard moving from left to right


def test_a_hole_is_an_earcon_not_a_voice():
    scene = Scene(camera=Camera(height_m=1.2, pitch_deg=20.0), holes=(Hole(x_m=0.0, y_m=2.5, width_m=1.0),))
    enc = ObjectsEncoder()
    cues = enc.encode(scene.grid(15, 16), enc.new_state())
    assert not cues.voices and [e.name for e in cues.events] == ["hole"]
