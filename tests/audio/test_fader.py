"""The output gain: glides, fades to silence, and the limiter's ceiling above any gain."""

import numpy as np
import pytest

from sonify.audio.engine import AudioEngine, AudioParams
from sonify.audio.fader import Fader
from sonify.cues import Cues, Voice
from sonify.errors import ParameterError


def test_output_gain_fades_smoothly_and_the_ceiling_still_caps():
    e = AudioEngine(AudioParams(), block=480)
    e.set_cues(Cues(0, [Voice("a", 500.0, 1.0, -90)]))
    for _ in range(10):
        e.render(480)
    e.set_output_gain(0.0, ramp_ms=100.0)
    x = np.concatenate([e.render(480).copy() for _ in range(12)])[:, 0]
    env = np.abs(x).reshape(-1, 96).max(axis=1)
    assert np.all(np.diff(env) <= 1e-6) and env[-1] == 0.0
    assert np.abs(x[4800:]).max() == 0.0  # silent after 100 ms
    e.set_output_gain(16.0, ramp_ms=10.0)
    y = np.concatenate([e.render(480).copy() for _ in range(10)])
    assert np.abs(y).max() <= 10 ** (-6 / 20) + 1e-7


def test_glide_is_linear_and_stops_on_target():
    f = Fader(48000, 256)
    f.set(0.5, ramp_ms=10.0)  # 480 samples: −0.5/480 per sample
    x = np.ones((256, 2), dtype=np.float32)
    f.process(x)
    assert x[0, 0] == pytest.approx(1 - 0.5 / 480, rel=1e-6)
    assert x[255, 1] == pytest.approx(1 - 256 * 0.5 / 480, rel=1e-6)
    y = np.ones((256, 2), dtype=np.float32)
    f.process(y)
    assert y[-1, 0] == pytest.approx(0.5) and f.gain == 0.5 and f.step == 0.0
    z = np.ones((4, 2), dtype=np.float32)
    f.process(z)  # holding: a plain scale
    assert np.all(z == 0.5)


def test_reset_jumps_to_the_target_and_bad_gains_are_refused():
    f = Fader(48000, 64)
    f.set(0.0, ramp_ms=1000.0)
    f.reset()
    assert f.gain == 0.0 and f.step == 0.0
    for bad in (-0.1, 16.5, float("nan")):
        with pytest.raises(ParameterError, match="0..16"):
            f.set(bad)
