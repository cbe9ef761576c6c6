"""A render driven by a remote script: presets switch at the scripted times, through the session's
slots, mixer and conductor, and everything the render makes follows the preset of the moment."""

import hashlib
from pathlib import Path

import mido
import numpy as np
import pytest

from sonify.inputs.open import open_input
from sonify.pipeline import resolve
from sonify.preset import load_preset
from sonify.remote.map import RemoteMap
from sonify.remote.script import MidiScript, write_midi_script
from sonify.render.scripted import render_offline_remote

FREE_LEFT = Path(__file__).resolve().parents[2] / "samples" / "scenes" / "belt" / "free-left.toml"


def _render(tmp_path, presets, at_s, program, snapshots=0):
    r = resolve(load_preset(presets[0]))
    rmap = RemoteMap.from_table({"remote": {"presets": presets}}, "test map")
    path = tmp_path / "s.mid"
    write_midi_script(path, [(at_s, mido.Message("program_change", program=program))])
    tl = open_input(str(FREE_LEFT), r, fps=15.0, duration_s=2.0)
    return render_offline_remote(tl, r, MidiScript(path), rmap, snapshots=snapshots, seed=1), path


def test_the_switch_takes_effect_at_the_first_frame_at_or_after_its_time_and_is_recorded(tmp_path):
    res, path = _render(tmp_path, ["varde-belt", "quiet"], 1.0, 1)
    sc = res.sidecar
    switch = [e for e in sc["events"] if e["name"] == "preset"]
    assert [(e["index"], e["preset"]) for e in switch] == [(2, "quiet")]
    assert 1.0 <= switch[0]["t"] <= 1.0 + 1 / 15 + 1e-6
    assert sc["remote"]["switches"] == 1 and sc["remote"]["messages"]["actions"] == 1
    assert sc["remote"]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert sc["remote"]["presets"] == [{"index": 1, "name": "varde-belt"}, {"index": 2, "name": "quiet"}]
    assert res.rendered.audio.shape == (2 * 48000, 2)


def test_the_belt_follows_the_preset_of_the_moment(tmp_path):
    """varde-belt says "go left" on the left motors until the switch to quiet, then nothing."""
    res, _ = _render(tmp_path, ["varde-belt", "quiet"], 1.0, 1)
    s = res.schedule
    assert s.motors == 4
    before, after = s.duty_at(0.9), s.duty_at(1.2)
    assert before[0] > 0.5 and before[1] > 0.5 and before[2] == 0 and before[3] == 0
    assert not np.any(after)


def test_a_scene_is_gridded_with_the_current_presets_grid(tmp_path):
    """visual-system grids 15 rows, varde-belt 12: the snapshots after the switch have 12."""
    res, _ = _render(tmp_path, ["visual-system", "varde-belt"], 1.0, 1, snapshots=4)
    assert [g.rows for g, _ in res.snapshots] == [15, 15, 12, 12]
    assert res.snapshots[0][1].voices and not res.snapshots[-1][1].voices  # tonal voices, then a belt's none


def test_the_same_script_renders_the_same_samples(tmp_path):
    a, _ = _render(tmp_path, ["visual-system", "quiet"], 0.5, 1)
    b, _ = _render(tmp_path, ["visual-system", "quiet"], 0.5, 1)
    assert np.array_equal(a.rendered.audio, b.rendered.audio)
    assert np.abs(a.rendered.audio[:20000]).max() > 0.01
    with pytest.raises(AssertionError):  # and a different time renders different samples
        np.testing.assert_array_equal(a.rendered.audio, _render(tmp_path, ["visual-system", "quiet"], 1.0, 1)[0].rendered.audio)


def test_a_switch_applies_the_target_presets_belt_table_its_kick_and_update_limit(tmp_path):
    """varde-belt -> quiet at 0.5 s -> "kicky" (varde-belt with a 100 ms kick below 0.9 and a 4 Hz
    update limit) at 1.0 s: the left motors restart from rest with kicky's kick, as live would."""
    text = (Path(__file__).resolve().parents[2] / "presets" / "varde-belt.toml").read_text()
    for a, b in (('name = "varde-belt"', 'name = "kicky"'), ("kick_ms = 20.0", "kick_ms = 100.0"),
                 ("kick_below = 0.5", "kick_below = 0.9"), ("max_update_hz = 0.0", "max_update_hz = 4.0")):
        assert a in text
        text = text.replace(a, b)
    kicky = tmp_path / "kicky.toml"
    kicky.write_text(text)
    r = resolve(load_preset("varde-belt"))
    rmap = RemoteMap.from_table({"remote": {"presets": ["varde-belt", "quiet", str(kicky)]}}, "test map")
    path = tmp_path / "s.mid"
    write_midi_script(path, [(0.5, mido.Message("program_change", program=1)),
                             (1.0, mido.Message("program_change", program=2))])
    res = render_offline_remote(open_input(str(FREE_LEFT), r, fps=15.0, duration_s=2.0), r, MidiScript(path), rmap)
    s = res.schedule
    assert s.duty_at(0.4)[0] == 0.75  # varde-belt: 0.75 >= its kick_below, no kick
    assert not np.any(s.duty_at(0.9))
    t_on = float(s.motor_rows(0)[0][s.motor_rows(0)[0] > 0.95][0])
    assert 1.0 <= t_on <= 1.0 + 1 / 15 + 1e-6
    assert s.duty_at(t_on + 0.05)[0] == 1.0  # kicky's kick
    times, duties = s.motor_rows(0)
    after = times[times >= t_on]
    assert np.all(np.diff(np.unique(after)) >= 0.25 - 1e-9)  # kicky's 4 Hz update limit
    assert duties[times > t_on][0] == 0.75
    assert res.sidecar["remote"]["belt_tables"][-1]["preset"] == "kicky"
