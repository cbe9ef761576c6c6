"""The offline chunked engine: the per-block AudioEngine's samples, its products batched over a chunk.

Why: offline, the per-block engine spends most of each block in NumPy call overhead (two or three
small matrix products, a dozen vector operations), not in arithmetic. :class:`ChunkedEngine` is an
:class:`~sonify.audio.engine.AudioEngine` whose :meth:`render` into a caller's buffer, for a plain
block (oscillators sounding, no binaural glide, no earcon playing, the output gain at rest), runs
only the engine's per-block *state* arithmetic (the glide's slope, the weights
``Im, Re(phasor · [cur | slope | tgt])``, the phasor advance: the same operations, in the same
order, as :meth:`AudioEngine._synth`) and defers the products. :meth:`flush` then synthesises each
run of deferred blocks of one shape (samples ``n``, glide length ``m``) lying one after another in
memory as one product per glide segment over the pitches those blocks use:
``E[:m] @ W_cur + F[:m] @ W_slope`` for the glides and ``E[m:n] @ W_tgt`` for what holds, ``W``
holding the weights of all those blocks side by side, :data:`TILE` samples at a time so that each
tile's result is still in cache when it is written into the blocks (one transposing copy per tile,
not a strided copy per block; the work arrays are reused, a fresh array of this size being a new
memory map whose pages fault in); then the limiter runs in order, exactly as the per-block engine
runs it, but a block it would return from untouched (gain at rest, peak within the ceiling: its
first test) is only counted, the peaks of a run found in one reduction.

Exactness: the state (phasors, gains, oscillators, limiter) follows the same arithmetic as the
per-block engine; only the summation order inside a product differs (BLAS over the pitches of a run
of blocks instead of a block's oscillators), so the samples equal the per-block engine's to float32
rounding (tests/audio/test_chunked.py: max difference <= 1e-6, the limiter's counts identical).
Anything else (a binaural glide, earcons, a fade, ``render`` into the internal buffer as a
crossfade does) flushes what is pending and renders through the per-block engine itself.

The caller's buffers must stay in place until :meth:`flush` (offline sinks flush before writing,
:mod:`sonify.render.walk`); the live path never uses this class.

Dependency direction: -> ``sonify.audio.engine`` (its state arrays, by design: this is the same
engine with the products deferred), numpy.
"""

from __future__ import annotations

import numpy as np

from sonify.audio.engine import AudioEngine, AudioParams

#: blocks deferred before the engine flushes by itself (memory: a few weight columns per block)
MAX_PENDING = 1024


class ChunkedEngine(AudioEngine):
    """An AudioEngine that batches the products of plain blocks (see the module docstring)."""

    def __init__(self, params: AudioParams | None = None, block: int = 4096) -> None:
        super().__init__(params, block)
        self._pending: list[tuple] = []        # (out, n, m, case, unions, weights (k, 2, 6))
        self._union: dict[int, int] = {}       # quantised pitch -> column pair in the union tables
        self._ue: list[np.ndarray] = []        # per union pitch: its E columns (block + 1, 2)
        self._uf: list[np.ndarray] = []        # ... and its F columns
        self._umap: dict[bytes, np.ndarray] = {}  # oscillator keys (bytes) -> their union indices
        self._scratch = _Scratch()             # flush's tables, weights and tiles, reused
        self.deferred_blocks = 0

    # --- deferral --------------------------------------------------------------------------------
    def render(self, n: int, out: np.ndarray | None = None) -> np.ndarray:
        k = self._k
        fader = self._fader
        if (out is None or not k or self._playing or (self._delayed and self._ramp_left > 0)
                or fader.gain != 1.0 or fader.step != 0.0 or not 0 < n <= self.block
                or out.dtype != np.float32 or not out.flags.c_contiguous):
            self.flush()
            return super().render(n, out)
        self._defer(n, k, out)
        if len(self._pending) >= MAX_PENDING:
            self.flush()
        return out

    def reset(self) -> None:
        self.flush()
        super().reset()

    def _unions(self, k: int) -> np.ndarray:
        """The union column of each of oscillators 0..k-1 (new pitches get their tables copied)."""
        qk = self._qkey[:k]
        b = qk.tobytes()
        u = self._umap.get(b)
        if u is None:
            u = np.empty(k, dtype=np.intp)
            for j in range(k):
                q = int(qk[j])
                c = self._union.get(q)
                if c is None:
                    c = self._union[q] = len(self._ue)
                    self._ue.append(self._e[:, 2 * j:2 * j + 2].copy())
                    self._uf.append(self._f[:, 2 * j:2 * j + 2].copy())
                u[j] = c
            if len(self._umap) >= 4096:
                self._umap.clear()
            self._umap[b] = u
        return u

    def _defer(self, n: int, k: int, out: np.ndarray) -> None:
        """:meth:`AudioEngine._synth` without its products: the same state step (the glide's
        slope, cur and the ramp advanced as :meth:`AudioEngine._gain_step` advances them, the
        phasors by :meth:`AudioEngine._advance_phases`), the block's phasors and gains
        ``[cur, slope, tgt]`` kept: :meth:`flush` makes the weights of a run of blocks in one
        multiply (the per-block step's ``phasor · gain``, elementwise the same)."""
        r = self._ramp_left
        m = (n if r >= n else r) if r > 0 else 0
        v = self._view_cache.get((k, n, m))
        if v is None:
            v = self._views(k, n, m)
        if r > 0:
            # glide then hold / a glide ending with the block / the glide goes on past the block
            case = (1 if m < n else 2) if m == r else 2
            cur, slope, tgt, step = v[3:7]
            sc = self._sc
            np.subtract(tgt, cur, out=slope)
            sc[...] = 1.0 / r
            np.multiply(slope, sc, out=slope)
        else:
            case = 0                           # holding
        gains = self._gst[:, :k].copy()        # (3, k, 2): cur, slope, tgt at the block's start
        self._pending.append((out, n, int(m), case, self._unions(k), (self._phase[:k].copy(), gains)))
        if r > 0:
            if m == r:
                np.copyto(cur, tgt)
                self._ramp_left = 0.0
            else:
                sc[...] = n
                np.multiply(slope, sc, out=step)
                np.add(cur, step, out=cur)
                self._ramp_left = r - n
        self._advance_phases(n, k, v[29])
        self.deferred_blocks += 1

    # --- synthesis of the pending blocks ---------------------------------------------------------
    def flush(self) -> None:
        """Synthesise every deferred block (per run of blocks of one shape lying one after another
        in memory, one product per glide segment and tile of samples, over the pitches those
        blocks use), then limit them in order. Called before anything that reads or changes what
        they depend on."""
        pending = self._pending
        if not pending:
            return
        self._pending = []
        # the union pitches these blocks use, and each one's row in this flush's tables
        used = np.unique(np.concatenate([item[4] for item in pending]))
        row = np.empty(len(self._ue), dtype=np.intp)
        row[used] = np.arange(len(used))
        s = len(used)
        sel = used.tolist()
        scratch = self._scratch
        e = np.concatenate([self._ue[c] for c in sel], axis=1,
                           out=scratch.get("e", (self.block + 1, 2 * s)))  # like engine._e, the used pitches
        f = None
        if any(item[3] for item in pending):
            f = np.concatenate([self._uf[c] for c in sel], axis=1, out=scratch.get("f", (self.block + 1, 2 * s)))
        ptrs = [item[0].__array_interface__["data"][0] for item in pending]
        for idx in _runs(pending, ptrs, lambda item: item[1:4]):
            _, n, m, case, _, _ = pending[idx[0]]
            b = len(idx)
            # W[term] (2s, 2b): rows Im, Re of each pitch, columns (block, channel); terms cur, slope, tgt
            w = scratch.get("w", (3, s, 2, b, 2))
            w.fill(0.0)
            rows = row[np.concatenate([pending[i][4] for i in idx])]
            cols = np.repeat(np.arange(b), [len(pending[i][4]) for i in idx])
            # phasor · [cur, slope, tgt] of every oscillator of every block, as (term, osc, channel)
            ph = np.concatenate([pending[i][5][0] for i in idx])
            pg = np.multiply(ph[None, :, None], np.concatenate([pending[i][5][1] for i in idx], axis=1))
            # its Im, Re parts as (osc, term, Im/Re, channel): W's rows 2j, 2j + 1 (float32 on assignment)
            w[:, rows, :, cols, :] = pg.view(np.float64).reshape(3, -1, 2, 2)[..., ::-1].transpose(1, 0, 3, 2)
            w_cur, w_slope, w_tgt = w.reshape(3, 2 * s, 2 * b)
            dst = _blocks_view(pending[idx[0]][0], b, n)
            if case == 0:
                segments = [(0, n, ((e, w_cur),))]
            elif case == 1:
                segments = [(0, m, ((e, w_cur), (f, w_slope))), (m, n, ((e, w_tgt),))]
            else:
                segments = [(0, m, ((e, w_cur), (f, w_slope)))]
            for lo, hi, terms in segments:
                _products(terms, lo, hi, b, dst, scratch)
        self._limit_all(pending, ptrs)
        if len(self._ue) > 4 * self.params.max_oscillators:  # a long render of ever new pitches
            self._union.clear()
            self._ue.clear()
            self._uf.clear()
            self._umap.clear()

    def _limit_all(self, pending: list, ptrs: list) -> None:
        """The limiter over the pending blocks in order, as the per-block engine runs it; a block
        it would leave untouched (gain at rest, peak within the ceiling: ``Limiter.process``'s
        early return) is only counted, its peak found with its run's in one reduction."""
        limiter, limit = self.limiter, self._limit
        ceiling = limiter.ceiling
        for idx in _runs(pending, ptrs, lambda item: item[1]):
            n = pending[idx[0]][1]
            flat = _blocks_view(pending[idx[0]][0], len(idx), n).view(np.float32)  # (blocks, 2n) samples
            peaks = np.maximum(flat.max(axis=1), -flat.min(axis=1)).tolist()   # NaN stays NaN: processed
            for i, peak in zip(idx, peaks):
                if limiter.gain >= 1.0 and peak <= ceiling:
                    limiter.count_untouched()
                else:
                    limit(pending[i][0])


#: samples per tile of a chunk's products (the tile's result stays in cache while it is copied out)
TILE = 1024


def _runs(pending: list, ptrs: list, shape) -> list[list[int]]:
    """The pending blocks split into runs, in order: blocks of one ``shape(item)`` each starting
    where the one before ended (``ptrs``: their addresses; every deferred block is a C-contiguous
    (n, 2) float32 array)."""
    runs: list[list[int]] = []
    last_key, end = None, -1
    for i, item in enumerate(pending):
        key = shape(item)
        if key == last_key and ptrs[i] == end:
            runs[-1].append(i)
        else:
            runs.append([i])
            last_key = key
        end = ptrs[i] + 8 * item[1]
    return runs


def _blocks_view(first: np.ndarray, b: int, n: int) -> np.ndarray:
    """``b`` blocks of ``n`` stereo float32 samples lying one after another from ``first`` on, as
    one (b, n) float64 view (a stereo sample pair per element)."""
    return np.lib.stride_tricks.as_strided(first.view(np.float64).reshape(n), shape=(b, n), strides=(8 * n, 8))


def _products(terms: tuple, lo: int, hi: int, b: int, dst: np.ndarray, scratch: "_Scratch") -> None:
    """Rows lo..hi of ``b`` blocks: Σ table[rows] @ weights over ``terms``, the (rows, 2b) result
    holding block j's (left, right) in columns 2j, 2j + 1; computed a tile of rows at a time (into
    reused buffers) and written into ``dst``, the blocks' (b, n) float64 view."""
    for t0 in range(lo, hi, TILE):
        t1 = min(hi, t0 + TILE)
        acc = scratch.get("acc", (t1 - t0, 2 * b))
        np.dot(terms[0][0][t0:t1], terms[0][1], out=acc)
        if len(terms) > 1:
            part = scratch.get("part", (t1 - t0, 2 * b))
            np.dot(terms[1][0][t0:t1], terms[1][1], out=part)
            acc += part
        dst[:, t0:t1] = acc.view(np.float64).T


class _Scratch:
    """Float32 work arrays reused from flush to flush (a fresh array of this size is a new memory
    map whose pages fault in on every flush): ``get`` hands out a C-contiguous view of a shape,
    growing the buffer behind a name when it is too small."""

    def __init__(self) -> None:
        self._bufs: dict[str, np.ndarray] = {}

    def get(self, name: str, shape: tuple[int, ...]) -> np.ndarray:
        size = int(np.prod(shape))
        buf = self._bufs.get(name)
        if buf is None or buf.size < size:
            buf = self._bufs[name] = np.empty(max(size, 2 * buf.size if buf is not None else 0), dtype=np.float32)
        return buf[:size].reshape(shape)
