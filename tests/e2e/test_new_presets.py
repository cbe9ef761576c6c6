"""The presets sound-of-vision, flashlight, scan, nearest and freespace end to end: each passes
`sonify presets check`, renders the shipped stereo pair, is reached by the remote (a scripted
Program Change per preset, heard in the sidecar's preset events), renders from a trial table, and
plays live on the ALSA null device. The flashlight cone is measured on WAVs."""

import json
import subprocess
import sys
from pathlib import Path

import mido
import numpy as np
import pytest
import soundfile as sf

from sonify.remote.script import write_midi_script
from livetools import alsa_null_home

ROOT = Path(__file__).resolve().parents[2]
NEW = ["sound-of-vision", "flashlight", "scan", "nearest", "freespace"]
STEREO = ["--left", ROOT / "samples/stereo/street_left.png", "--right", ROOT / "samples/stereo/street_right.png",
          "--calib", ROOT / "samples/stereo/street_calib.json"]


@pytest.mark.parametrize("preset", NEW)
def test_preset_checks_and_renders_the_stereo_pair(tmp_path, run_cli, preset):
    code, out, err = run_cli("presets", "check", preset)
    assert code == 0 and out.startswith(f"ok: {preset}"), err
    code, _, err = run_cli("render", *STEREO, "-o", tmp_path / "o.wav", "--preset", preset, "--duration", "2")
    assert code == 0, err
    x, sr = sf.read(str(tmp_path / "o.wav"), dtype="float64")
    assert len(x) == 2 * sr and 20 * np.log10(x.std() + 1e-12) > -50       # something heard
    side = json.loads((tmp_path / "o.json").read_text())
    assert side["preset"]["name"] == preset and side["input"]["kind"] != "scene"


def test_the_remote_switches_to_each_new_preset(tmp_path, run_cli):
    (tmp_path / "map.toml").write_text("[remote]\npresets = [" + ", ".join(f'"{p}"' for p in NEW) + "]\n")
    script = tmp_path / "s.mid"
    write_midi_script(script, [(0.5 + i, mido.Message("program_change", program=k)) for i, k in enumerate((1, 2, 3, 4, 0))])
    code, _, err = run_cli("render", ROOT / "samples/scenes/street.toml", "-o", tmp_path / "o.wav", "--duration", "6",
                           "--remote-script", script, "--remote-map", tmp_path / "map.toml")
    assert code == 0, err
    side = json.loads((tmp_path / "o.json").read_text())
    ev = [e["preset"] for e in side["events"] if e["name"] == "preset"]
    assert ev == NEW[1:] + NEW[:1]


def test_a_trial_table_renders_every_new_preset(tmp_path, run_cli):
    rows = ["trial_id,preset,azimuth_deg,distance_m,duration_s"]
    rows += [f"t-{p},{p},-10,1.5,1.0" for p in NEW]  # within the flashlight's 30 degree cone
    (tmp_path / "t.csv").write_text("\n".join(rows) + "\n")
    code, out, err = run_cli("trials", "check", tmp_path / "t.csv")
    assert code == 0, err
    code, out, err = run_cli("stimuli", tmp_path / "t.csv", "-o", tmp_path / "out", "--progress", "none")
    assert code == 0, err
    for p in NEW:
        wavs = list((tmp_path / "out").rglob(f"t-{p}*.wav"))
        assert wavs, p
        x, _ = sf.read(str(wavs[0]), dtype="float64")
        assert 20 * np.log10(x.std() + 1e-12) > -60, p


def test_flashlight_silences_obstacles_outside_its_cone(tmp_path, run_cli):
    levels = {}
    for name, x_m in (("inside", 0.2), ("outside", -1.6)):
        path = tmp_path / f"{name}.toml"
        path.write_text(f'[scene]\nduration_s = 1.0\n[camera]\nheight_m = 1.2\npitch_deg = 10.0\n'
                        f'[[object]]\nkind = "pole"\nx_m = {x_m}\ny_m = 2.5\nheight_m = 2.0\n')
        assert run_cli("render", path, "-o", tmp_path / f"{name}.wav", "--preset", "flashlight")[0] == 0
        x, _ = sf.read(str(tmp_path / f"{name}.wav"), dtype="float64")
        levels[name] = 20 * np.log10(x[4800:].std() + 1e-12)
    assert levels["inside"] > -45 and levels["outside"] < -100      # atan(1.6 / 2.5) = 33 deg: outside the 30 deg cone


@pytest.mark.parametrize("preset", NEW)
def test_each_new_preset_plays_live_on_the_alsa_null_device(tmp_path, preset):
    home = alsa_null_home(tmp_path)      # skips without PortAudio
    import os
    env = dict(os.environ, HOME=str(home), JACK_NO_START_SERVER="1",
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-m", "sonify", "live", "--source", f"scene:{ROOT / 'samples/scenes/street.toml'}",
                        "--preset", preset, "--device", "default", "--allow-unpaced", "--duration", "0.5",
                        "--stats", str(tmp_path / "st.json")], env=env, capture_output=True, text=True, timeout=90)
    if r.returncode == 2 and "audio device" in r.stderr:
        pytest.skip(f"no ALSA null device here: {r.stderr.strip()}")
    assert r.returncode == 0, r.stderr
    stats = json.loads((tmp_path / "st.json").read_text())
    assert stats["callbacks"] > 0 and stats.get("encode_errors", 0) == 0


def test_the_flashlight_aims_along_the_walking_heading_not_the_tilted_axis(tmp_path, run_cli):
    """A chest camera pitched 10 degrees down: a sign hanging 1.6-1.8 m high 3 m ahead lies
    atan((1.7 - 1.2) / 3) = 9.5 degrees above the heading, 19.5 degrees off the optical axis
    (outside a 30 degree cone around it): it is heard; a pole 40 degrees off the heading is not."""
    levels = {}
    objs = {"sign": '[[object]]\nkind = "box"\nx_m = 0.0\ny_m = 3.0\nwidth_m = 0.6\nlength_m = 0.05\n'
                    'height_m = 0.2\nbase_m = 1.6\n',
            "aside": '[[object]]\nkind = "pole"\nx_m = -2.5\ny_m = 3.0\nradius_m = 0.1\nheight_m = 2.0\n'}
    for name, obj in objs.items():
        path = tmp_path / f"{name}.toml"
        path.write_text(f'[scene]\nduration_s = 1.0\n[camera]\nheight_m = 1.2\npitch_deg = 10.0\n{obj}')
        assert run_cli("render", path, "-o", tmp_path / f"{name}.wav", "--preset", "flashlight")[0] == 0
        x, _ = sf.read(str(tmp_path / f"{name}.wav"), dtype="float64")
        levels[name] = 20 * np.log10(x[4800:].std() + 1e-12)
    assert levels["sign"] > -50 and levels["aside"] < -100, levels
