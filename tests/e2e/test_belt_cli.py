"""sonify render with --belt/--belt-wav on scenes with known truth, measured on the written files."""

import json
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from sonify.haptics.schedule import BeltSchedule

from measure import dominant_freq

ROOT = Path(__file__).resolve().parents[2]


def render_belt(run_cli, tmp_path, scene, *extra):
    path = scene if isinstance(scene, Path) else f"samples/scenes/belt/{scene}.toml"
    code, out, err = run_cli("render", path, "-o", tmp_path / "a.wav",
                             "--preset", "varde-belt", "--belt", tmp_path / "b.csv", "--belt-wav", tmp_path / "b.wav",
                             *extra)
    assert code == 0, err
    return BeltSchedule.read_csv(tmp_path / "b.csv"), sf.read(str(tmp_path / "b.wav"))


# the seed's intensity table: the obstacle in the current (centre) path at 2 m -> 75 %
@pytest.mark.parametrize("scene, duty", [
    ("free-left", [0.75, 0.75, 0, 0]), ("free-right", [0, 0, 0.75, 0.75]), ("free-centre", [0, 0, 0, 0]),
    ("all-blocked", [1, 1, 1, 1])])
def test_the_freest_path_drives_the_right_motors(tmp_path, run_cli, scene, duty):
    sched, (wav, sr) = render_belt(run_cli, tmp_path, scene)
    assert sched.motors == 4 and wav.shape == (sr, 4)   # a whole second of a rendered 4-motor belt
    mid = sched.duty_at(0.5)
    assert np.allclose(mid, duty, atol=1e-6), f"{scene}: duties {mid}, expected {duty}"
    # the PWM channel's mean over the steady middle equals the scheduled duty
    seg = wav[int(0.2 * sr):int(0.8 * sr)]
    assert np.allclose(seg.mean(axis=0), duty, atol=0.01)


def test_a_freest_centre_that_is_not_free_still_drives_no_motor(tmp_path, run_cli):
    """Centre -> no vibration, even with an obstacle in the centre path that the intensity table
    rates at 25 % (5 m): the same obstacle drives the left motors at 25 % once the left is freer."""
    camera = (ROOT / "samples/scenes/belt/free-centre.toml").read_text().split("[[object]]")[0]

    def wall(name, x0, x1, y):
        return (f'[[object]]\nkind = "wall"\nname = "{name}"\nstart_m = [{x0}, {y}]\nend_m = [{x1}, {y}]\n'
                'thickness_m = 0.02\nheight_m = 3.0\n')

    both = tmp_path / "sides-2m-centre-5m.toml"
    both.write_text(camera + wall("left", -2.0, -0.41, 2.0) + wall("right", 0.41, 2.0, 2.0) + wall("far", -0.9, 0.9, 5.0))
    only_right = tmp_path / "right-2m-centre-5m.toml"
    only_right.write_text(camera + wall("right", 0.41, 2.0, 2.0) + wall("far", -0.9, 0.9, 5.0))
    sched, (wav, sr) = render_belt(run_cli, tmp_path, both)
    assert sched.motors == 4
    assert np.allclose(sched.duty_at(0.5), [0, 0, 0, 0]), sched.duty_at(0.5)
    assert np.abs(wav).max() == 0
    sched, _ = render_belt(run_cli, tmp_path, only_right)
    assert np.allclose(sched.duty_at(0.5), [0.25, 0.25, 0, 0]), sched.duty_at(0.5)


def test_all_blocked_raises_the_no_free_path_alert_in_the_audio(tmp_path, run_cli):
    render_belt(run_cli, tmp_path, "all-blocked")
    side = json.loads((tmp_path / "a.json").read_text())
    assert any(e["name"] == "no_free_path" for e in side["events"])
    audio, sr = sf.read(str(tmp_path / "a.wav"))
    assert dominant_freq(audio[:int(0.3 * sr), 0], sr) == pytest.approx(1000, rel=0.02)  # its earcon


def test_head_height_obstacle_alerts(tmp_path, run_cli):
    render_belt(run_cli, tmp_path, "head-height")
    side = json.loads((tmp_path / "a.json").read_text())
    assert any(e["name"] == "head_height" for e in side["events"])


def test_belt_json_beside_the_csv(tmp_path, run_cli):
    render_belt(run_cli, tmp_path, "free-left")
    meta = json.loads((tmp_path / "b.json").read_text())
    assert meta["motors"] == 4 and meta["preset"]["name"] == "varde-belt" and meta["audio_wav"] == "a.wav"


def test_a_preset_without_belt_refuses_belt_outputs_and_writes_nothing(tmp_path, run_cli):
    code, _, err = run_cli("render", "samples/scenes/belt/free-left.toml", "-o", tmp_path / "a.wav",
                           "--belt", tmp_path / "b.csv")
    assert code == 2 and "drives no belt" in err and list(tmp_path.iterdir()) == []


def test_demo_writes_belt_files(tmp_path, run_cli):
    assert run_cli("demo", "-o", tmp_path)[0] == 0
    sched = BeltSchedule.read_csv(tmp_path / "demo.belt.csv")
    wav, _ = sf.read(str(tmp_path / "demo.belt.wav"))
    assert sched.motors == 4 and wav.shape[1] == 4


def test_a_scripted_switch_to_a_belt_preset_starts_the_belt_at_the_scripted_time(tmp_path, run_cli):
    import mido

    from sonify.remote.script import write_midi_script

    (tmp_path / "map.toml").write_text('[remote]\npresets = ["visual-system", "varde-belt"]\n')
    write_midi_script(tmp_path / "s.mid", [(0.5, mido.Message("program_change", program=1))])
    code, _, err = run_cli("render", "samples/scenes/belt/all-blocked.toml", "-o", tmp_path / "a.wav",
                           "--remote-script", tmp_path / "s.mid", "--remote-map", tmp_path / "map.toml",
                           "--belt", tmp_path / "b.csv")
    assert code == 0, err
    sched = BeltSchedule.read_csv(tmp_path / "b.csv")
    assert list(sched.duty_at(0.3)) == [0, 0, 0, 0]  # the tonal preset drives no motors
    assert list(sched.duty_at(0.8)) == [1, 1, 1, 1]  # all blocked under the belt preset
    first_on = min(t for t, m, d in sched.rows() if d > 0)
    assert 0.5 <= first_on <= 0.5 + 2 / 15
