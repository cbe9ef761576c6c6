"""Offline sidecars count the pitches dropped at ``audio.max_oscillators`` (before, a render
over the limit said nothing of it), for a plain render and a scripted one."""

import json
from pathlib import Path

import mido

from sonify.remote.script import write_midi_script

ROOT = Path(__file__).resolve().parents[2]


def test_a_render_over_the_oscillator_limit_says_how_much_was_dropped(tmp_path, run_cli):
    scene = ROOT / "samples" / "scenes" / "street.toml"
    assert run_cli("render", scene, "--duration", "1", "-o", tmp_path / "full.wav")[0] == 0
    full = json.loads((tmp_path / "full.json").read_text())["oscillator_limit"]
    assert full["max_oscillators"] == 256 and full["frames_over_limit"] == 0 and full["dropped_pitches"] == 0
    code, _, err = run_cli("render", scene, "--duration", "1", "-o", tmp_path / "cut.wav", "--set", "audio.max_oscillators=16",
                           "--set", "encoder.timbre=harmonic")   # each cell's partials: ~48 pitches
    assert code == 0, err
    side = json.loads((tmp_path / "cut.json").read_text())
    cut = side["oscillator_limit"]
    assert cut["max_oscillators"] == 16
    assert 1 <= cut["frames_over_limit"] <= side["frames"] and cut["dropped_pitches"] >= cut["dropped_max"] > 0


def test_a_scripted_render_sums_its_presets(tmp_path, run_cli):
    scene = ROOT / "samples" / "scenes" / "street.toml"
    script = tmp_path / "s.mid"
    write_midi_script(script, [(0.5, mido.Message("program_change", program=2))])
    code, _, err = run_cli("render", scene, "--duration", "1", "-o", tmp_path / "o.wav", "--remote-script", script,
                           "--set", "audio.max_oscillators=16", "--set", "encoder.timbre=harmonic")
    assert code == 0, err
    cut = json.loads((tmp_path / "o.json").read_text())["oscillator_limit"]
    assert cut["max_oscillators"] == 16 and cut["dropped_pitches"] > 0
