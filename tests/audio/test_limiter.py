"""The output limiter on its own: against its plain definition, the ceiling as a hard cap, the
release speed, cached views, and bad settings."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sonify.audio.limiter import LIMIT_CHUNK, Limiter
from sonify.errors import ParameterError

SR = 48000


def make(ceiling_dbfs=-6.0, release_db_s=24.0, block=4096):
    return Limiter(ceiling_dbfs, release_db_s, SR, block)


def reference_limit(lim: Limiter, gain: float, x: np.ndarray):
    """The limiter written plainly (per-chunk peaks by reduction, broadcast gain ramps): what
    Limiter.process computes with fewer, cheaper operations. Returns (y, carried gain)."""
    n = len(x)
    c = math.gcd(n, LIMIT_CHUNK)
    nc = n // c
    ceiling = np.float32(10 ** (lim.ceiling_dbfs / 20))
    beta = 10.0 ** (lim.release_db_s / 20.0 / lim.sample_rate)
    steps = np.arange(nc + 1, dtype=np.float64)
    up, down = (beta ** (c * steps)).astype(np.float32), (beta ** (-c * steps)).astype(np.float32)
    if gain >= 1.0 and np.abs(x).max() <= 10 ** (lim.ceiling_dbfs / 20):
        return x.copy(), gain
    env = np.abs(x).reshape(nc, 2 * c).max(axis=1)
    env = np.minimum(ceiling / np.maximum(env, np.float32(1e-30)), np.float32(1.0)) * down[:nc]
    env[0] = min(env[0], gain * up[1])
    env = np.minimum(np.minimum.accumulate(env) * up[:nc], np.float32(1.0))
    h = np.concatenate([[np.float32(gain)], np.minimum(env[:-1], env[1:]), env[-1:]]).astype(np.float32)
    ramp = np.arange(1, c + 1, dtype=np.float32) / np.float32(c)
    g = (h[:-1, None] + (h[1:] - h[:-1])[:, None] * ramp[None, :]).reshape(-1)
    return np.clip(x * g[:, None], -ceiling, ceiling), float(env[-1])


@pytest.mark.parametrize("n", [3200, 256, 96, 1000, 37])
def test_limiter_matches_its_plain_definition(n):
    rng = np.random.default_rng(n)
    lim = make()
    gain = 1.0
    for level in (0.3, 2.0, 1.0, 0.6, 0.45, 3.0, 0.2, 0.2):
        x = (rng.standard_normal((n, 2)) * level / 3).astype(np.float32)
        ref, gain = reference_limit(lim, gain, x)
        y = x.copy()
        lim.process(y)
        np.testing.assert_allclose(y, ref, rtol=0, atol=2e-7)
        assert lim.gain == pytest.approx(gain, rel=1e-6)
        gain = lim.gain
    assert lim.limited_blocks > 0


def test_quiet_blocks_pass_untouched_and_are_not_counted():
    lim = make(ceiling_dbfs=-6.0)
    x = np.full((512, 2), 0.49, dtype=np.float32)  # −6.2 dBFS: under the −6.02 dBFS ceiling
    y = x.copy()
    lim.process(y)
    assert y.tobytes() == x.tobytes()
    assert lim.limited_blocks == 0 and lim.gain == 1.0


@settings(max_examples=40, deadline=None)
@given(st.sampled_from([-20.0, -6.0, -1.0]), st.floats(0.01, 20.0), st.sampled_from([1, 37, 256, 1024]),
       st.integers(0, 2 ** 31))
def test_no_sample_ever_exceeds_the_ceiling(ceiling_dbfs, level, n, seed):
    rng = np.random.default_rng(seed)
    lim = make(ceiling_dbfs=ceiling_dbfs, block=1024)
    for _ in range(4):
        y = (rng.standard_normal((n, 2)) * level).astype(np.float32)
        lim.process(y)
        assert np.abs(y).max() <= np.float32(10 ** (ceiling_dbfs / 20))


def test_gain_recovers_at_the_release_speed():
    # A loud burst pulls the gain to 1/4 (−12.04 dB); then silence: the gain rises 24 dB/s, so
    # 0.25 s later it is 6 dB higher: −6.04 dB (±0.05 dB: chunk granularity, float32 tables).
    ceiling = 10 ** (-6 / 20)
    lim = make(ceiling_dbfs=-6.0, release_db_s=24.0, block=480)
    lim.process(np.full((480, 2), 4 * ceiling, dtype=np.float32))
    start_db = 20 * np.log10(lim.gain)
    assert start_db == pytest.approx(-12.04, abs=0.05)
    for _ in range(25):  # 25 blocks of 10 ms
        lim.process(np.zeros((480, 2), dtype=np.float32))
    assert 20 * np.log10(lim.gain) - start_db == pytest.approx(6.0, abs=0.05)
    lim.reset()
    assert lim.gain == 1.0


def test_cached_views_limit_what_a_fresh_limiter_does():
    # Blocks of many sizes (more than the view cache keeps), loud and quiet: one long-lived
    # limiter gives the samples that a new limiter per block, carrying the gain over, gives.
    rng = np.random.default_rng(7)
    sizes = [int(s) for s in rng.integers(1, 700, size=60)] + [700] * 5
    kept = make(block=700)
    gain = 1.0
    for i, n in enumerate(sizes):
        x = (rng.standard_normal((n, 2)) * (0.1 if i % 3 == 0 else 1.5)).astype(np.float32)
        fresh = make(block=700)
        fresh.gain = gain
        a, b = x.copy(), x.copy()
        kept.process(a)
        fresh.process(b)
        assert a.tobytes() == b.tobytes()
        assert kept.gain == fresh.gain
        gain = kept.gain
    assert kept.limited_blocks > 0


def test_chunk_is_the_largest_power_of_two_tiling_the_block():
    lim = make()
    assert [lim.chunk(n) for n in (3200, 256, 96, 1000, 37)] == [32, 32, 32, 8, 1]


def test_bad_settings_and_blocks():
    with pytest.raises(ParameterError):
        Limiter(-6.0, 24.0, SR, 0)
    with pytest.raises(ParameterError):
        Limiter(-6.0, 0.0, SR, 256)
    with pytest.raises(ParameterError, match="1..256"):
        make(block=256).process(np.zeros((257, 2), dtype=np.float32))
