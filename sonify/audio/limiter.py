"""The output limiter: a linked-stereo peak limiter after which no sample exceeds the ceiling.

Instant attack, release in dB per second, then a hard clip at the ceiling. The gain is held over
chunks of :data:`LIMIT_CHUNK` samples (0.67 ms at 48 kHz; release steps of 0.02 dB, inaudible;
64-sample chunks put measurable sidebands on a limited tone) and glides linearly between chunks,
so it never steps.

It runs on every block the engine renders, live in the audio callback, so it allocates nothing
per block and counts calls: chunk peaks by pairwise halving, the gain ramps as one small matrix
product, and its array views kept per block size. Each of these gives the same samples, bit for
bit, as the plain computation (tests/audio/test_limiter.py writes that out).

It also measures itself, cheaply enough for the callback (a few scalar operations per block, no
array allocated): every block is counted, and each limited block's largest gain reduction (dB,
from the held gains; the final clip's share is not counted) goes into a fixed histogram of
:data:`GR_BIN_DB` bins. :func:`limiter_stats` turns one or several limiters' counts into the
numbers the sidecars and ``sonify live --stats`` report.
"""

from __future__ import annotations

import math

import numpy as np

from sonify.errors import ParameterError

#: Samples over which the limiter holds its gain (a power of two).
LIMIT_CHUNK = 32
_CHUNKS = tuple(2 ** i for i in range(LIMIT_CHUNK.bit_length()))
#: The clip ufunc itself: np.clip's Python wrapper costs more than the clip of a block.
_clip = getattr(getattr(np, "_core", None), "umath", None)
_clip = getattr(_clip, "clip", np.clip)
#: Width of a gain-reduction histogram bin, dB; the last of :data:`GR_BINS` bins holds all beyond.
GR_BIN_DB = 0.25
GR_BINS = 241
#: A block counts as limited when its gain reduction reaches this (dB). Below it the reduction is
#: inaudible, and float32 rounding can keep the released gain a hair under 1 for good (the samples
#: are not touched by this threshold: it only decides what is counted).
GR_FLOOR_DB = 0.01


class Limiter:
    """Limits stereo float32 blocks of up to ``block`` samples in place, one block after another
    (the gain carries over from block to block).

    ``ceiling_dbfs``: the peak nothing exceeds, dBFS. ``release_db_s``: how fast the gain recovers
    once the peaks fall, dB per second. Public state: ``gain`` (linear, after the last sample;
    1 = not limiting), ``limited_blocks`` (how many blocks the gain was reduced by at least :data:`GR_FLOOR_DB`; setting it
    to 0 restarts the whole measurement, for a caller counting per take), ``blocks`` (every block
    processed), ``gr_hist`` (limited blocks per ``GR_BIN_DB`` bin of their largest gain
    reduction), ``max_gr_db`` (the largest gain reduction so far, dB).
    """

    def __init__(self, ceiling_dbfs: float, release_db_s: float, sample_rate: int, block: int) -> None:
        if block < 1:
            raise ParameterError(f"Limiter block must be >= 1 sample, got {block}")
        if not (math.isfinite(release_db_s) and release_db_s > 0):
            raise ParameterError(f"limiter release = {release_db_s!r} dB/s is not allowed: must be > 0")
        self.ceiling_dbfs = float(ceiling_dbfs)
        self.release_db_s = float(release_db_s)
        self.sample_rate = int(sample_rate)
        self.block = int(block)
        #: linear peak ceiling
        self.ceiling = 10.0 ** (ceiling_dbfs / 20.0)
        #: release factor per sample (> 1)
        self.release_per_sample = beta = 10.0 ** (release_db_s / 20.0 / sample_rate)
        self._release_tables, self._chunk_ramp = _tables(self.release_db_s, self.sample_rate, self.block, beta)
        self.gain = 1.0
        self.blocks = 0
        self._limited = 0
        self.gr_hist = np.zeros(GR_BINS, dtype=np.int64)
        self.max_gr_db = 0.0
        self._gain2 = np.zeros((self.block, 2), dtype=np.float32)
        self._tmp = np.zeros(self.block, dtype=np.float32)
        self._steps = np.zeros((self.block + 1, 2), dtype=np.float32)
        self._mag = np.zeros((self.block, 2), dtype=np.float32)
        self._mag_flat = self._mag.reshape(-1)
        self._cache: dict[int, tuple] = {}  # block size -> the views (_views)

    @property
    def limited_blocks(self) -> int:
        return self._limited

    @limited_blocks.setter
    def limited_blocks(self, value: int) -> None:
        self._limited = int(value)
        if self._limited == 0:
            self.blocks = 0
            self.gr_hist[:] = 0
            self.max_gr_db = 0.0

    def stats(self) -> dict:
        """This limiter's measurement (:func:`limiter_stats`)."""
        return limiter_stats([self])

    def reset(self) -> None:
        """Back to rest (gain 1), as if nothing loud had ever passed. Allocation-free."""
        self.gain = 1.0

    def process(self, out: np.ndarray) -> None:
        """Limit ``out`` ((n, 2) float32, n <= ``block``) in place.

        Chunk j gets g(j) = min(carry·B^(j+1), min over i <= j of r(i)·B^(j-i)), r(i) the gain
        that puts chunk i's peak exactly at the ceiling (<= 1) and B > 1 the per-chunk release
        factor. As B^j · cummin(r(i)·B^-i) it is a handful of vector operations per block. A final
        clip makes the ceiling exact."""
        ceiling = self.ceiling
        n = out.shape[0]
        v = self._cache.get(n)
        if v is None:
            v = self._views(n)
        (_, mag, halving, env, down, up, up1, env_a, env_b, steps, h, h_inner, d, ramp, g, g_chunks) = v
        np.abs(out, out=mag)
        self.blocks += 1
        if self.gain >= 1.0 and float(mag.max()) <= ceiling:
            return  # nothing to do: the common case for a single voice
        # Chunk peaks by halving: the max of adjacent pairs, log2(2c) times, ping-ponging between
        # two buffers (chunks are aligned powers of two, so pairs never straddle two chunks).
        # Exact, and several times faster than a reduction over rows of 2c samples.
        mx = np.maximum
        for even, odd, into in halving:
            mx(even, odd, out=into)
        mx(env, ceiling, out=env)  # r = min(ceiling / peak, 1) in two operations
        np.divide(ceiling, env, out=env)
        env *= down
        gain = self.gain
        carry = gain * up1  # up1 is the table's own scalar: the same arithmetic as min(env[0], gain·up[1])
        if env[0] > carry:
            env[0] = carry
        np.minimum.accumulate(env, out=env)
        env *= up
        np.minimum(env, 1.0, out=env)
        # Smooth the held gains into ramps: chunk j glides from h(j-1) to h(j), h(j) =
        # min(g(j), g(j+1)), so every sample of chunk j has a gain <= g(j) (no overshoot) and the
        # gain never steps; only a drop at the very first chunk of a block can reach the clip.
        # Row j of `steps` is [h(j) - h(j-1), h(j-1)] (h(-1) = the carried gain), so the gains of
        # the block, for both channels side by side, are one small product steps @ [ramp; 1]:
        # gain(j, i) = (h(j) - h(j-1))·(i + 1)/c + h(j-1), i < c (far cheaper than broadcasting).
        h[0] = gain
        np.minimum(env_a, env_b, out=h_inner)
        last = env[-1]
        h[-1] = last
        self.gain = float(last)
        low = float(h.min())
        gr = -20.0 * math.log10(low) if low > 0.0 else 999.0
        if gr >= GR_FLOOR_DB:
            self._limited += 1
            if gr > self.max_gr_db:
                self.max_gr_db = gr
            self.gr_hist[min(int(gr / GR_BIN_DB), GR_BINS - 1)] += 1
        np.subtract(h[1:], h[:-1], out=d)
        np.matmul(steps, ramp, out=g_chunks)
        out *= g
        _clip(out, -ceiling, ceiling, out=out)

    def chunk(self, n: int) -> int:
        """Samples per held-gain chunk in blocks of ``n``: the largest power of two up to
        :data:`LIMIT_CHUNK` that tiles the block."""
        return math.gcd(n, LIMIT_CHUNK)

    def _views(self, n: int) -> tuple:
        """The slices for blocks of ``n`` samples (kept while n stays the same)."""
        if not 0 < n <= self.block:
            raise ParameterError(f"Limiter: a block of {n} samples is not allowed: must be 1..{self.block}")
        c = self.chunk(n)
        nc = n // c
        halving, bufs, size = [], (self._mag_flat, self._tmp), 2 * n
        while size > nc:
            src, dst = bufs[len(halving) % 2], bufs[(len(halving) + 1) % 2]
            half = size >> 1
            halving.append((src[0:size:2], src[1:size:2], dst[:half]))
            size = half
        env = bufs[len(halving) % 2][:nc]
        up, down = self._release_tables[c]
        steps = self._steps[: nc + 1]
        h = steps[:, 1]
        v = (n, self._mag[:n], tuple(halving), env, down[:nc], up[:nc], up[1], env[:-1], env[1:],
             steps[:nc], h, h[1:nc], steps[:nc, 0], self._chunk_ramp[c], self._gain2[:n],
             self._gain2[:n].reshape(nc, 2 * c))
        if len(self._cache) >= 8:
            self._cache.clear()
        self._cache[n] = v
        return v


_TABLES: dict[tuple, tuple[dict, dict]] = {}   # (release dB/s, rate, block) -> the tables below
_MAX_TABLES = 16


def _tables(release_db_s: float, sample_rate: int, block: int, beta: float) -> tuple[dict, dict]:
    """Per chunk size c: the release tables (beta^(c·i), beta^(-c·i), i = 0..block, float32) and
    [[ramp (i + 1)/c, each twice (left, right)], [ones]] (see process). Made once per (release,
    rate, block) and shared read-only: a stimulus batch builds a limiter per trial, and these
    took 0.6 ms of each."""
    key = (release_db_s, sample_rate, block)
    hit = _TABLES.get(key)
    if hit is None:
        steps = np.arange(block + 1, dtype=np.float64)
        release = {c: ((beta ** (c * steps)).astype(np.float32), (beta ** (-c * steps)).astype(np.float32))
                   for c in _CHUNKS}
        ramp = {c: np.stack([np.repeat(np.arange(1, c + 1, dtype=np.float32) / c, 2),
                             np.ones(2 * c, dtype=np.float32)]) for c in _CHUNKS}
        for a in [x for pair in release.values() for x in pair] + list(ramp.values()):
            a.setflags(write=False)
        if len(_TABLES) >= _MAX_TABLES:
            _TABLES.pop(next(iter(_TABLES)))
        hit = _TABLES[key] = (release, ramp)
    return hit


def limiter_stats(limiters) -> dict:
    """The gain reduction of one or several limiters (e.g. every engine of a session), summed:
    ``blocks``, ``limited_blocks``, ``limited_fraction`` (of all blocks), ``max_gain_reduction_db``
    and ``p99_gain_reduction_db`` (the 99th percentile over *all* blocks, unlimited ones counting
    as 0 dB, to :data:`GR_BIN_DB`: the upper edge of its bin; 0 when at most 1 % of blocks were
    limited). Plain numbers, JSON-ready."""
    limiters = list(limiters)
    blocks = sum(lim.blocks for lim in limiters)
    limited = sum(lim.limited_blocks for lim in limiters)
    worst = max((lim.max_gr_db for lim in limiters), default=0.0)
    hist = sum((lim.gr_hist for lim in limiters), np.zeros(GR_BINS, dtype=np.int64))
    p99 = 0.0
    rank = math.ceil(0.99 * blocks)
    free = blocks - int(hist.sum())
    if blocks and rank > free:
        k = int(np.searchsorted(np.cumsum(hist), rank - free))
        p99 = min((k + 1) * GR_BIN_DB, worst)
    return {"blocks": int(blocks), "limited_blocks": int(limited),
            "limited_fraction": round(limited / blocks, 6) if blocks else 0.0,
            "max_gain_reduction_db": round(float(worst), 3), "p99_gain_reduction_db": round(float(p99), 3)}
