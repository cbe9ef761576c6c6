"""Earcons: each event kind its own rhythm and pitch; level, pan and substituted waveforms."""

import numpy as np
import pytest

from sonify.audio.earcons import EarconBank, earcon_waveform
from sonify.audio.engine import AudioEngine, AudioParams
from sonify.cues import Cues, Event
from sonify.errors import ParameterError

from measure import dominant_freq, rms_db

SR = 48000


def render_event(event, blocks=20, block=1024):
    e = AudioEngine(AudioParams(), block=block)
    e.set_cues(Cues(0, (), events=[event]))
    return np.concatenate([e.render(block).copy() for _ in range(blocks)])


def test_earcons_sound_for_events_and_differ():
    x = render_event(Event("no_free_path", 0.0))
    y = render_event(Event("no_depth", 0.0))
    assert rms_db(x) > -40 and rms_db(y) > -40
    assert dominant_freq(x[:, 0], SR) == pytest.approx(1000, rel=0.02)
    assert dominant_freq(y[:, 0], SR) == pytest.approx(330, rel=0.02)


def test_rhythms_have_their_lengths():
    # no_depth: two 120 ms tones with 80 ms gaps after each = 400 ms; preset 3: three 80 ms beeps
    # and 120 ms gaps = 600 ms; the waveform peaks at 1
    assert len(earcon_waveform(Event("no_depth", 0.0), SR)) == round(0.4 * SR)
    p3 = earcon_waveform(Event("preset", 0.0, {"index": 3}), SR)
    assert len(p3) == round(0.6 * SR)
    assert np.abs(p3).max() == pytest.approx(1.0, abs=1e-3)


def test_bank_level_and_pan():
    # level 0.25 at azimuth +22.5 deg of a 45 deg equal-power span: L = 0.25·cos 67.5° = 0.095671,
    # R = 0.25·sin 67.5° = 0.230970 (peaks)
    bank = EarconBank(AudioParams(), SR, 0.25)
    w = bank.stereo(Event("hole", 0.0, {"azimuth_deg": 22.5}))
    assert w.dtype == np.float32 and w.shape[1] == 2
    assert np.abs(w[:, 0]).max() == pytest.approx(0.095671, rel=1e-3)
    assert np.abs(w[:, 1]).max() == pytest.approx(0.230970, rel=1e-3)
    assert bank.stereo(Event("hole", 0.0, {"azimuth_deg": 22.5})) is w  # cached


def test_substituted_waveform_replaces_the_builtin_one():
    bank = EarconBank(AudioParams(), SR, 0.5)
    before = bank.stereo(Event("preset", 0.0, {"index": 2}))
    bank.set_waveform("preset", 2, 3.0 * np.sin(np.arange(4800) * 0.1))
    after = bank.stereo(Event("preset", 0.0, {"index": 2}))
    assert len(after) == 4800 and len(before) != 4800
    # normalised to peak 1, then the level and the centre pan (1/√2): 0.5·0.707107 = 0.353553
    assert np.abs(after[:, 0]).max() == pytest.approx(0.353553, rel=1e-4)
    with pytest.raises(ParameterError, match="empty, silent or not finite"):
        bank.set_waveform("preset", 1, np.zeros(10))
