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


#: up to this many chunks a block's running minimum is a scalar loop (allocation-free)
_SCAN_LOOP = 64


def _fold_plan(a: np.ndarray, scratch: np.ndarray) -> tuple:
    """How to fold 1-D ``a`` to its max (or min) by halves without a reduction: (steps, last two)
    with each step (x, y, into), into = op(x, y) of the two overlapping halves (an odd size shares
    its middle element, harmless for a max or a min), down to two elements (a ufunc over one
    element allocates) or one if ``a`` has one."""
    steps, src, size = [], a, a.shape[0]
    bufs = (scratch[: (size + 1) // 2 + 1], scratch[(size + 1) // 2 + 1:])
    while size > 2:
        half = size - size // 2
        dst = bufs[len(steps) % 2]
        steps.append((src[:half], src[size // 2:size], dst[:half]))
        src, size = dst, half
    return tuple(steps), src[:size], size


def _fold(op, plan: tuple, lower: bool = False) -> float:
    """The max (``lower``: min) of the array a :func:`_fold_plan` was made for."""
    steps, rest, size = plan
    i, n = 0, len(steps)
    while i < n:
        x, y, into = steps[i]
        op(x, y, out=into)
        i += 1
    a = rest.item(0)
    if size == 1:
        return a
    b = rest.item(1)
    if lower:
        return a if a <= b else b
    return a if a >= b or a != a else b   # a NaN wins, as in a max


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
        self._blocks = 0.0  # a float: counting allocates nothing (a Python int above 256 would)
        self._limited = 0.0  # floats: counting allocates nothing (a Python int above 256 would)
        self._hist = [0.0] * GR_BINS
        # 0-d operands: numpy casts a Python float to float32 against float32 arrays, so these are
        # the same values without a new array per call
        self._c32 = np.array(self.ceiling, dtype=np.float32)
        self._mc32 = np.array(-self.ceiling, dtype=np.float32)
        self._one32 = np.ones((), dtype=np.float32)
        self._carry = np.zeros(2, dtype=np.float32)
        self._fold = np.zeros(self.block + 4, dtype=np.float32)
        self.max_gr_db = 0.0
        self._gain2 = np.zeros((self.block, 2), dtype=np.float32)
        self._tmp = np.zeros(self.block, dtype=np.float32)
        self._steps = np.zeros((self.block + 1, 2), dtype=np.float32)
        self._mag = np.zeros((self.block, 2), dtype=np.float32)
        self._mag_flat = self._mag.reshape(-1)
        self._cache: dict[int, tuple] = {}  # block size -> the views (_views)

    @property
    def blocks(self) -> int:
        return int(self._blocks)

    @blocks.setter
    def blocks(self, value: int) -> None:
        self._blocks = float(int(value))

    @property
    def limited_blocks(self) -> int:
        return int(self._limited)

    @limited_blocks.setter
    def limited_blocks(self, value: int) -> None:
        self._limited = float(int(value))
        if self._limited == 0:
            self._blocks = 0.0
            self._hist[:] = [0.0] * GR_BINS
            self.max_gr_db = 0.0

    @property
    def gr_hist(self) -> np.ndarray:
        """Limited blocks per ``GR_BIN_DB`` bin of their largest gain reduction (a copy)."""
        return np.array(self._hist, dtype=np.int64)

    def stats(self) -> dict:
        """This limiter's measurement (:func:`limiter_stats`)."""
        return limiter_stats([self])

    def reset(self) -> None:
        """Back to rest (gain 1), as if nothing loud had ever passed. Allocation-free."""
        self.gain = 1.0

    def count_untouched(self) -> None:
        """Count a block that :meth:`process` would return from untouched (gain at rest, peak
        within the ceiling), found so by the caller: the offline chunked engine checks a whole
        chunk's peaks in one reduction (:mod:`sonify.audio.chunked`)."""
        self._blocks += 1.0

    def process(self, out: np.ndarray) -> None:
        """Limit ``out`` ((n, 2) float32, n <= ``block``) in place.

        Chunk j gets g(j) = min(carry·B^(j+1), min over i <= j of r(i)·B^(j-i)), r(i) the gain
        that puts chunk i's peak exactly at the ceiling (<= 1) and B > 1 the per-chunk release
        factor. As B^j · cummin(r(i)·B^-i) it is a handful of vector operations per block. A final
        clip makes the ceiling exact.

        Allocation-free (tracemalloc: 0 B per block of 64 samples or more, limiting or not): no
        reduction (numpy's allocate their iterator: peaks and minima fold by halves into
        scratch), no Python scalar operand (0-d float32 constants, as numpy would cast them), no
        numpy scalar (``item``), no for loop, float counters."""
        ceiling = self.ceiling
        n = out.shape[0]
        v = self._cache.get(n)
        if v is None:
            v = self._views(n)
        (peak_fold, mag, halving, env, down, up, up1, env_a, env_b, steps, h, h_inner, d, ramp, g,
         g_chunks, h_next, h_prev, low_fold, nc) = v
        np.abs(out, out=mag)
        self._blocks += 1.0
        # Chunk peaks by halving: the max of adjacent pairs, log2(2c) times, ping-ponging between
        # two buffers (chunks are aligned powers of two, so pairs never straddle two chunks).
        # Exact, and several times faster than a reduction over rows of 2c samples.
        mx = np.maximum
        i, nh = 0, len(halving)
        while i < nh:
            even, odd, into = halving[i]
            mx(even, odd, out=into)
            i += 1
        if self.gain >= 1.0 and _fold(mx, peak_fold) <= ceiling:
            return  # nothing to do: the common case for a single voice
        mx(env, self._c32, out=env)  # r = min(ceiling / peak, 1) in two operations
        np.divide(self._c32, env, out=env)
        env *= down
        gain = self.gain
        # carry = gain·up1 in float32 (both are float32 values, so their float64 product is exact
        # and storing it rounds once, as numpy's float32 multiply does), then the running minimum
        # from it: a scalar loop over the nc chunk gains (a few), exact like minimum.accumulate
        if nc <= _SCAN_LOOP:
            prev = env.item(0)
            carry = self._carry
            carry[0] = gain * up1
            c0 = carry.item(0)
            if prev > c0:
                env[0] = prev = c0
            j = 1
            while j < nc:
                x = env.item(j)
                if x > prev:
                    env[j] = prev
                else:
                    prev = x
                j += 1
        else:  # long blocks (offline): numpy's running minimum
            carry = np.float32(gain) * up1
            if env[0] > carry:
                env[0] = carry
            np.minimum.accumulate(env, out=env)
        env *= up
        np.minimum(env, self._one32, out=env)
        # Smooth the held gains into ramps: chunk j glides from h(j-1) to h(j), h(j) =
        # min(g(j), g(j+1)), so every sample of chunk j has a gain <= g(j) (no overshoot) and the
        # gain never steps; only a drop at the very first chunk of a block can reach the clip.
        # Row j of `steps` is [h(j) - h(j-1), h(j-1)] (h(-1) = the carried gain), so the gains of
        # the block, for both channels side by side, are one small product steps @ [ramp; 1]:
        # gain(j, i) = (h(j) - h(j-1))·(i + 1)/c + h(j-1), i < c (far cheaper than broadcasting).
        h[0] = gain
        np.minimum(env_a, env_b, out=h_inner)
        last = env.item(nc - 1)
        h[nc] = last
        self.gain = last
        low = _fold(np.minimum, low_fold, lower=True)
        gr = -20.0 * math.log10(low) if low > 0.0 else 999.0
        if gr >= GR_FLOOR_DB:
            self._limited += 1.0
            if gr > self.max_gr_db:
                self.max_gr_db = gr
            b = gr / GR_BIN_DB
            hist = self._hist
            j = int(b) if b < GR_BINS - 1 else GR_BINS - 1
            hist[j] += 1.0
        np.subtract(h_next, h_prev, out=d)
        np.dot(steps, ramp, out=g_chunks)  # (np.dot of contiguous operands: BLAS as matmul, no gufunc loop)
        out *= g
        _clip(out, self._mc32, self._c32, out=out)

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
        v = (_fold_plan(env, self._fold), self._mag[:n], tuple(halving), env, down[:nc], up[:nc],
             float(up[1]), env[:-1], env[1:], steps[:nc], h, h[1:nc], steps[:nc, 0], self._chunk_ramp[c],
             self._gain2[:n], self._gain2[:n].reshape(nc, 2 * c), h[1:], h[:-1], _fold_plan(h, self._fold), nc)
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
