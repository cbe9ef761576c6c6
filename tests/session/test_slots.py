"""Slots: the session's presets in order, one sample rate, prompts loaded as the map says."""

import numpy as np
import pytest
import soundfile as sf

from sonify.errors import InputError, ParameterError
from sonify.remote.map import RemoteMap
from sonify.session.slots import build_slots, load_prompt, session_presets


def _map(presets, **extra):
    return RemoteMap.from_table({"remote": {"presets": presets, **extra}}, "test map")


def test_the_session_presets_are_the_maps_with_the_start_appended_when_missing():
    assert session_presets("default", _map(["visual-system", "default"])) == (["visual-system", "default"], 1)
    assert session_presets("lechal", _map(["visual-system", "quiet"])) == (["visual-system", "quiet", "lechal"], 2)
    assert session_presets("visual-system", None) == (["visual-system"], 0)


def test_slots_are_numbered_from_1_and_quiet_has_no_encoder():
    slots = build_slots(["visual-system", "quiet", "varde-belt"], ["audio.master_gain_db=-6"], 256)
    assert [(s.number, s.name, s.quiet) for s in slots] == [(1, "visual-system", False), (2, "quiet", True),
                                                            (3, "varde-belt", False)]
    assert slots[1].resolved is None and slots[1].state is None
    assert slots[0].resolved.audio.master_gain_db == -6  # the overrides reach every preset
    assert {s.engine.sr for s in slots} == {48000} and {s.engine.block for s in slots} == {256}
    for s in slots:  # every cue the mixer plays is made in advance
        assert set(s.waves) == {"preset", "sensor_lost", "sensor_resumed", "heartbeat"}
        assert all(w.ndim == 2 and w.shape[1] == 2 and np.abs(w).max() > 0 for w in s.waves.values())
    # the announcement is the slot's number: preset 3 beeps three times, preset 1 once
    beeps = lambda w: np.count_nonzero(np.diff((np.abs(w[:, 0]) > 0.3 * np.abs(w).max()).astype(int)) == 1)
    assert beeps(slots[0].waves["preset"]) < beeps(slots[2].waves["preset"])


def test_presets_of_different_sample_rates_cannot_share_a_session(tmp_path):
    slow = tmp_path / "slow.toml"
    slow.write_text('[preset]\nname = "slow"\nencoder = "tonal"\n[audio]\nsample_rate = 44100\n')
    with pytest.raises(ParameterError, match=r"differ in audio.sample_rate \(\[44100, 48000\]\)"):
        build_slots(["visual-system", str(slow)], [], 256)
    assert build_slots([str(slow), "quiet"], [], 256)[1].engine.sr == 44100  # quiet takes the session's rate
    with pytest.raises(ParameterError, match="at least one preset"):
        build_slots([], [], 256)


def test_a_prompt_is_read_as_mono_at_the_session_rate(tmp_path):
    t = np.arange(44100) / 44100
    tone = np.sin(2 * np.pi * 440 * t)
    sf.write(str(tmp_path / "p.wav"), np.stack([tone, 0.5 * tone], axis=1), 44100)
    mono = load_prompt(tmp_path / "p.wav", 48000)
    assert mono.ndim == 1 and len(mono) == 48000  # 1 s resampled to 48 kHz
    assert np.abs(mono[1000:-1000]).max() == pytest.approx(0.75, abs=0.01)  # the channels' mean
    spec = np.abs(np.fft.rfft(mono * np.hanning(len(mono))))
    assert np.argmax(spec) == pytest.approx(440, abs=1)  # still 440 Hz (1 Hz bins)


def test_a_silent_or_unreadable_prompt_is_a_one_line_input_error(tmp_path):
    sf.write(str(tmp_path / "s.wav"), np.zeros(4800), 48000)
    with pytest.raises(InputError, match="empty or silent"):
        load_prompt(tmp_path / "s.wav", 48000)
    (tmp_path / "x.wav").write_text("not a wav")
    with pytest.raises(InputError, match="not a readable WAV prompt") as e:
        load_prompt(tmp_path / "x.wav", 48000)
    assert "\n" not in str(e.value)


def test_announce_wav_plays_the_presets_prompt(tmp_path):
    sf.write(str(tmp_path / "vs.wav"), 0.5 * np.sin(2 * np.pi * 300 * np.arange(9600) / 48000), 48000)
    rmap = RemoteMap.from_table({"remote": {"presets": ["visual-system", "quiet"], "announce": "wav"},
                                 "prompts": {"visual-system": str(tmp_path / "vs.wav")}}, "m")
    slots = build_slots(["visual-system", "quiet"], [], 256, rmap)
    prompt = slots[0].waves["preset"]
    spec = np.abs(np.fft.rfft(prompt[:, 0]))
    assert abs(np.argmax(spec) * 48000 / len(prompt) - 300) < 10  # the recording, not a beep
    assert len(slots[1].waves["preset"]) != len(prompt)  # quiet has no prompt: its beeps
