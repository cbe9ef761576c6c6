"""The limiter's own measurement: blocks, limited fraction, max and p99 gain reduction."""

import math

import numpy as np
import pytest

from sonify.audio.limiter import GR_BIN_DB, Limiter, limiter_stats


def tone(n, amp, sr=48000, f=440.0, start=0):
    t = (np.arange(n) + start) / sr
    x = (amp * np.sin(2 * np.pi * f * t)).astype(np.float32)
    return np.stack([x, x], axis=1)


def test_quiet_blocks_are_counted_but_not_limited():
    lim = Limiter(-6.0, 24.0, 48000, 256)
    for k in range(100):
        lim.process(tone(256, 0.1, start=256 * k))
    assert lim.stats() == {"blocks": 100, "limited_blocks": 0, "limited_fraction": 0.0,
                           "max_gain_reduction_db": 0.0, "p99_gain_reduction_db": 0.0}


def test_gain_reduction_matches_the_overload():
    """A tone 6 dB over the ceiling for 10 of 200 blocks: about 6 dB of reduction at most, 5 %
    of blocks limited (plus the release's tail), p99 a real reduction since > 1 % were limited."""
    ceiling = 10 ** (-6 / 20)
    lim = Limiter(-6.0, 1000.0, 48000, 256)
    for k in range(200):
        amp = 2 * ceiling if 50 <= k < 60 else 0.05
        out = tone(256, amp, start=256 * k)
        lim.process(out)
        assert np.max(np.abs(out)) <= ceiling + 1e-6
    s = lim.stats()
    assert s["blocks"] == 200
    assert 10 <= s["limited_blocks"] <= 14 and s["limited_fraction"] == pytest.approx(s["limited_blocks"] / 200)
    assert 5.5 <= s["max_gain_reduction_db"] <= 6.2
    assert 0 < s["p99_gain_reduction_db"] <= s["max_gain_reduction_db"] + GR_BIN_DB


def test_p99_is_zero_when_at_most_one_percent_is_limited_and_several_limiters_add_up():
    loud, quiet = Limiter(-6.0, 1000.0, 48000, 256), Limiter(-6.0, 1000.0, 48000, 256)
    for k in range(200):
        loud.process(tone(256, 1.0 if k == 0 else 0.01, start=256 * k))
        quiet.process(tone(256, 0.01, start=256 * k))
    both = limiter_stats([loud, quiet])
    assert both["blocks"] == 400 and both["limited_blocks"] == loud.limited_blocks <= 4
    assert both["p99_gain_reduction_db"] == 0.0 and both["max_gain_reduction_db"] > 5.0


def test_counting_from_zero_restarts_the_measurement():
    lim = Limiter(-6.0, 24.0, 48000, 256)
    lim.process(tone(256, 1.0))
    assert lim.limited_blocks == 1 and lim.blocks == 1 and lim.max_gr_db > 0
    lim.limited_blocks = 0
    assert lim.blocks == 0 and lim.max_gr_db == 0.0 and int(lim.gr_hist.sum()) == 0
    assert math.isclose(lim.stats()["limited_fraction"], 0.0)
