"""sonify render with --belt/--belt-wav on scenes with known truth, measured on the written files."""

import json

import numpy as np
import pytest
import soundfile as sf

from sonify.haptics.schedule import BeltSchedule

from measure import dominant_freq


def render_belt(run_cli, tmp_path, scene, *extra):
    code, out, err = run_cli("render", f"samples/scenes/belt/{scene}.toml", "-o", tmp_path / "a.wav",
                             "--preset", "varde-belt", "--belt", tmp_path / "b.csv", "--belt-wav", tmp_path / "b.wav",
                             *extra)
    assert code == 0, err
    return BeltSchedule.read_csv(tmp_path / "b.csv"), sf.read(str(tmp_path / "b.wav"))


@pytest.mark.parametrize("scene, motors_on, duty", [
    ("free-left", [0, 1], None), ("free-right", [2, 3], None), ("free-centre", [], 0.0), ("all-blocked", [0, 1, 2, 3], 1.0)])
def test_the_freest_path_drives_the_right_motors(tmp_path, run_cli, scene, motors_on, duty):
    sched, (wav, sr) = render_belt(run_cli, tmp_path, scene)
    mid = sched.duty_at(0.5)
    assert [m for m in range(4) if mid[m] > 0] == motors_on
    if duty is not None and motors_on:
        assert np.allclose(mid[motors_on], duty)
    # the PWM channel's mean over the steady middle equals the scheduled duty
    seg = wav[int(0.2 * sr):int(0.8 * sr)]
    assert np.allclose(seg.mean(axis=0), mid, atol=0.01)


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
