"""``sonify live`` and ``sonify render --remote-script`` end to end, measured on the WAVs.

The live runs go through real PortAudio into a paced JACK dummy server (the jack_server fixture);
one run uses an ALSA null device (unpaced). Nothing here asserts zero underruns or a wall time."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import mido
import numpy as np
import pytest
import soundfile as sf

from sonify.remote.script import write_midi_script

from livetools import alsa_null_home, band_envelope, expected_voices, onset, tone_levels_db, write_scene

ROOT = Path(__file__).resolve().parents[2]


def env_for(**extra):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.update(extra)
    return env


@pytest.mark.live
def test_live_and_offline_render_carry_the_same_voices(tmp_path, run_cli, jack_server):
    scene = write_scene(tmp_path / "scene.toml", duration=3.0)
    code, out, err = run_cli("live", "--source", f"scene:{scene}", "--device", "JACK", "--fps", "15",
                             "--record", tmp_path / "live.wav", "--stats", tmp_path / "stats.json")
    assert code == 0, err
    assert "wrote" in out and (tmp_path / "live.json").is_file()
    assert run_cli("render", scene, "-o", tmp_path / "off.wav", "--fps", "15")[0] == 0
    a, sr = sf.read(str(tmp_path / "live.wav"), dtype="float64")
    b, _ = sf.read(str(tmp_path / "off.wav"), dtype="float64")
    seg = slice(int(0.5 * sr), int(2.5 * sr))
    voices = expected_voices(scene)
    la, lb = tone_levels_db(a[seg], sr, voices), tone_levels_db(b[seg], sr, voices)
    top = max(max(v) for v in lb.values())
    checked = 0
    for f in voices:
        if max(lb[f]) < top - 30:
            continue
        checked += 1
        assert np.all(np.abs(la[f] - lb[f]) <= 1.0), (f, la[f], lb[f])                    # level, each ear
        assert (la[f][0] - la[f][1]) == pytest.approx(lb[f][0] - lb[f][1], abs=0.5), f     # pan
    assert checked >= 5
    side = json.loads((tmp_path / "live.json").read_text())
    assert side["input"]["kind"] == "scene" and side["live"]["presets"][0]["name"] == "visual-system"
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert {"underruns", "callback_load", "latency_s"} <= set(stats)


def test_offline_render_switches_presets_at_the_scripted_time(tmp_path, run_cli):
    scene = write_scene(tmp_path / "scene.toml", duration=3.0)
    script = tmp_path / "s.mid"
    write_midi_script(script, [(1.0, mido.Message("program_change", program=2))])
    code, out, err = run_cli("render", scene, "-o", tmp_path / "o.wav", "--remote-script", script)
    assert code == 0, err
    x, sr = sf.read(str(tmp_path / "o.wav"), dtype="float64")
    side = json.loads((tmp_path / "o.json").read_text())
    ev = [e for e in side["events"] if e["name"] == "preset"]
    assert [(e["index"], e["preset"]) for e in ev] == [(3, "quiet")]
    assert abs(ev[0]["t"] - 1.0) <= 1 / 15 + 1e-6
    assert side["remote"]["switches"] == 1 and side["remote"]["messages"]["actions"] == 1
    t8, d8 = band_envelope(x, sr, 880.0, win=1024)
    start = onset(t8, d8, d8.max() - 6, after=0.2)
    assert start == pytest.approx(ev[0]["t"] + 0.05, abs=0.03)  # after the 50 ms crossfade
    assert np.count_nonzero(np.diff((d8 > d8.max() - 10).astype(int)) == 1) == 3  # "3": three beeps
    # the quiet preset: voices gone, a heartbeat tick every 2 s
    f = max(expected_voices(scene).items(), key=lambda kv: max(kv[1]))[0]
    tv, dv = band_envelope(x, sr, f)
    assert dv[(tv > 0.3) & (tv < 0.9)].mean() - dv[(tv > 1.8) & (tv < 2.8)].max() > 40
    # and the same file renders the same samples again (not bytes: libsndfile's PEAK chunk in a
    # FLOAT WAV carries the time of writing)
    assert run_cli("render", scene, "-o", tmp_path / "p.wav", "--remote-script", script)[0] == 0
    assert np.array_equal(sf.read(str(tmp_path / "p.wav"), dtype="float32")[0], x.astype(np.float32))


def test_offline_render_without_a_script_is_unchanged(tmp_path, run_cli):
    scene = write_scene(tmp_path / "scene.toml", duration=1.0)
    run_cli("render", scene, "-o", tmp_path / "a.wav")
    side = json.loads((tmp_path / "a.json").read_text())
    assert "remote" not in side and side["events"] == []


@pytest.mark.live
def test_ctrl_c_fades_out_and_writes_the_recording(tmp_path, jack_server):
    scene = write_scene(tmp_path / "scene.toml", duration=30.0)
    p = subprocess.Popen([sys.executable, "-m", "sonify", "live", "--source", f"scene:{scene}", "--device", "JACK",
                          "--record", str(tmp_path / "r.wav"), "--stats", str(tmp_path / "st.json")],
                         env=env_for(JACK_DEFAULT_SERVER=jack_server), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    try:
        deadline = time.monotonic() + 20
        while "Ctrl-C stops" not in (line := p.stdout.readline()):
            assert line and time.monotonic() < deadline, p.stderr.read()
        time.sleep(1.5)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=20)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err
    assert "Traceback" not in err
    x, sr = sf.read(str(tmp_path / "r.wav"))
    assert len(x) > sr
    assert np.abs(x[-256:]).max() < 1e-4 < np.abs(x[sr // 2: sr]).max()  # faded, not cut
    stats = json.loads((tmp_path / "st.json").read_text())
    assert stats["interrupted"] is True
    assert json.loads((tmp_path / "r.json").read_text())["live"]["stats"]["interrupted"] is True


@pytest.mark.live
def test_list_devices_shows_the_jack_output(run_cli, jack_server):
    code, out, _ = run_cli("live", "--list-devices")
    assert code == 0 and "JACK" in out


def test_alsa_null_device_runs_unpaced(tmp_path):
    home = alsa_null_home(tmp_path)      # skips without PortAudio
    scene = write_scene(tmp_path / "scene.toml", duration=1.0)
    r = subprocess.run([sys.executable, "-m", "sonify", "live", "--source", f"scene:{scene}", "--device", "default", "--allow-unpaced",
                        "--duration", "0.5", "--stats", str(tmp_path / "st.json")],
                       env=env_for(HOME=str(home), JACK_NO_START_SERVER="1"), capture_output=True, text=True,
                       timeout=60)
    if r.returncode == 2 and "audio device" in r.stderr:
        pytest.skip(f"no ALSA null device here: {r.stderr.strip()}")
    assert r.returncode == 0, r.stderr
    stats = json.loads((tmp_path / "st.json").read_text())
    assert "ALSA" in stats["device"] and stats["callbacks"] > 0
    assert stats["audio_s"] > stats["wall_s"]  # unpaced: more audio than wall time


@pytest.mark.parametrize("args, message", [
    (["--source", "webcam:0"], "--source 'webcam:0'"),
    (["--source", "scene:/no/such.toml"], "no such scene file"),
    (["--source", "recording:x.txt"], "grid file (.npz)"),
    (["--source", "scene:samples/scenes/street.toml", "--record", "x.mp3"], "must end in .wav"),
    (["--source", "scene:samples/scenes/street.toml", "--block", "3"], "--block 3"),
    (["--source", "scene:samples/scenes/street.toml", "--remote-map", "samples/remote/nope.toml"], "nope.toml"),
    (["--source", "scene:samples/scenes/street.toml", "--device", "no-such-device-xyz"], "no-such-device-xyz"),
    ([], "needs --source"),
])
def test_live_user_errors_are_one_line(run_cli, args, message):
    code, out, err = run_cli("live", *args)
    if "install libportaudio2" in err:
        pytest.skip("no PortAudio library")
    assert code == 2 and len(err.strip().splitlines()) == 1 and message in err, err


@pytest.mark.parametrize("source, message", [
    ("camera:7", "camera"), ("video:walk.mp4", "walk.mp4"), ("pairs:no-such-dir", "no-such-dir")])
def test_stereo_sources_that_cannot_open_fail_in_one_line(run_cli, source, message):
    code, _, err = run_cli("live", "--source", source, "--duration", "1",
                           "--calib", "samples/stereo/street_calib.json")
    assert code == 2 and len(err.strip().splitlines()) == 1 and message in err and "Traceback" not in err, err


def test_pairs_source_without_calibration_is_refused(run_cli, tmp_path):
    frames = stereo_pairs(tmp_path / "frames", 2)
    code, _, err = run_cli("live", "--source", f"pairs:{frames}", "--duration", "1")
    assert code == 2 and "--calib" in err


def stereo_pairs(folder, n):
    """n copies of the shipped synthetic street pair as a directory of pairs (stems 000, 001, ...)."""
    import shutil

    folder.mkdir()
    for i in range(n):
        for side in ("left", "right"):
            shutil.copy(f"samples/stereo/street_{side}.png", folder / f"{i:03d}_{side}.png")
    return folder


def test_live_stereo_pairs_run_the_front_end_and_sound_like_the_offline_render(tmp_path, run_cli, jack_server):
    frames = stereo_pairs(tmp_path / "frames", 6)
    code, _, err = run_cli("live", "--source", f"pairs:{frames}", "--calib", "samples/stereo/street_calib.json",
                           "--device", "JACK", "--fps", "4", "--record", tmp_path / "live.wav")
    assert code == 0, err
    assert run_cli("render", frames, "--calib", "samples/stereo/street_calib.json", "--fps", "4",
                   "-o", tmp_path / "off.wav")[0] == 0
    a, sr = sf.read(str(tmp_path / "live.wav"), dtype="float64")
    b, _ = sf.read(str(tmp_path / "off.wav"), dtype="float64")
    seg_a, seg_b = a[int(0.3 * sr):int(1.2 * sr)], b[int(0.3 * sr):int(1.2 * sr)]
    spec_a = np.abs(np.fft.rfft(seg_a.sum(axis=1)))
    spec_b = np.abs(np.fft.rfft(seg_b.sum(axis=1)))
    strongest = np.argsort(spec_b)[-5:]  # the offline render's five strongest bins sound live too
    assert np.all(spec_a[strongest] > 0.5 * spec_b[strongest])
    side = json.loads((tmp_path / "live.json").read_text())
    assert side["input"]["kind"] == "stereo"


def test_list_midi_is_one_line_either_way(run_cli):
    code, out, err = run_cli("live", "--list-midi")
    assert code in (0, 2)
    if code == 2:
        assert len(err.strip().splitlines()) == 1 and "MIDI" in err


def _tone_wav(path, freq, sr=22050, seconds=0.3):
    t = np.arange(int(sr * seconds)) / sr
    sf.write(str(path), 0.5 * np.sin(2 * np.pi * freq * t), sr)
    return path


def render_switch_to_quiet(tmp_path, run_cli, duration, map_extra=""):
    """Render a scene with a scripted Program Change to the quiet preset at 0.5 s; returns the
    audio, its rate and the time the switch took effect (the frame at or after 0.5 s)."""
    scene = write_scene(tmp_path / "scene.toml", duration=duration)
    (tmp_path / "map.toml").write_text('[remote]\npresets = ["visual-system", "quiet"]\n' + map_extra)
    script = tmp_path / "s.mid"
    write_midi_script(script, [(0.5, mido.Message("program_change", program=1))])
    code, _, err = run_cli("render", scene, "-o", tmp_path / "o.wav", "--remote-script", script,
                           "--remote-map", tmp_path / "map.toml")
    assert code == 0, err
    x, sr = sf.read(str(tmp_path / "o.wav"), dtype="float64")
    return x, sr, json.loads((tmp_path / "o.json").read_text())["events"][0]["t"]


def test_a_wav_prompt_announces_the_preset(tmp_path, run_cli):
    _tone_wav(tmp_path / "quiet.wav", 3000.0)
    x, sr, t_switch = render_switch_to_quiet(tmp_path, run_cli, 2.0,
                                             'announce = "wav"\n[prompts]\nquiet = "quiet.wav"\n')
    t3, d3 = band_envelope(x, sr, 3000.0, win=1024, window=np.blackman)
    t8, d8 = band_envelope(x, sr, 880.0, win=1024, window=np.blackman)
    # the switch is the frame at 8/15 s; the prompt is resampled to 48 kHz
    assert onset(t3, d3, d3.max() - 6, after=0.3) == pytest.approx(t_switch + 0.05, abs=0.03)
    assert d8.max() < d3.max() - 30  # no beeps


def test_spoken_announcements_use_espeak_ng_when_installed(tmp_path, run_cli, monkeypatch):
    """A stand-in espeak-ng on PATH (writes a 2500 Hz WAV where the real one writes speech)."""
    fake = tmp_path / "bin" / "espeak-ng"
    fake.parent.mkdir()
    fake.write_text(f"#!{sys.executable}\nimport sys, numpy as np, soundfile as sf\n"
                    "out = sys.argv[sys.argv.index('-w') + 1]\n"
                    "t = np.arange(6615) / 22050\nsf.write(out, 0.5 * np.sin(2 * np.pi * 2500 * t), 22050)\n")
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{fake.parent}{os.pathsep}{os.environ['PATH']}")
    x, sr, t_switch = render_switch_to_quiet(tmp_path, run_cli, 1.5, 'announce = "speech"\n')
    t5, d5 = band_envelope(x, sr, 2500.0, win=1024, window=np.blackman)
    assert onset(t5, d5, d5.max() - 6, after=0.3) == pytest.approx(t_switch + 0.05, abs=0.03)


@pytest.mark.live
def test_a_recording_plays_at_its_timestamps_and_a_gap_is_a_lost_sensor(tmp_path, run_cli, jack_server):
    from sonify.grid import DepthGrid, save_grids

    d = np.full((15, 16), np.inf, np.float32)
    d[7, 8] = 1.0
    times = [k / 30 for k in range(30)] + [2.0 + k / 30 for k in range(15)]  # nothing 1.0 .. 2.0 s
    save_grids(tmp_path / "walk.npz", [DepthGrid(d, np.ones((15, 16)), 60.0, 45.0, t=10.0 + t) for t in times])
    code, out, err = run_cli("live", "--source", f"recording:{tmp_path / 'walk.npz'}", "--device", "JACK",
                             "--record", tmp_path / "r.wav")
    assert code == 0, err
    side = json.loads((tmp_path / "r.json").read_text())
    names = [(e["name"], e["t"]) for e in side["events"]]
    assert [n for n, _ in names] == ["sensor_lost", "sensor_resumed"]
    assert names[0][1] == pytest.approx(29 / 30 + 0.5, abs=0.06)
    assert names[1][1] == pytest.approx(2.0, abs=0.06)
    assert side["frames"] == 45 and side["input"]["kind"] == "recording"
    assert 2.5 <= side["duration_s"] <= 3.5  # it ends with the recording
