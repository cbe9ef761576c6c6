"""The per-block state step of :class:`sonify.audio.engine.AudioEngine` (its ``_views``,
``_gain_step`` and ``_advance_phases``; ``self`` is the engine), kept apart so the engine stays
readable, and shared with the offline :class:`~sonify.audio.chunked.ChunkedEngine`, which runs the
same step and defers the products.

Allocation-free in the steady state, which is why it is written as it is: every array view a block
needs is built once per (oscillators, samples, ramp) and cached; the ufuncs are contiguous (numpy
builds an iterator, and allocates, for a strided or broadcast N-d operand, and for a 1-element
one); scalars are 0-d arrays (a Python scalar argument is converted to a new array per call).
The arithmetic is the plain broadcast form's, bit for bit (tests/audio/test_engine_delayed.py).
"""

from __future__ import annotations

import numpy as np


def block_views(self, k: int, n: int, m) -> tuple:
    """The slices of the state arrays a block of ``n`` samples with ``k`` oscillators and a
    ramp over its first ``m`` samples works on; kept while (k, n, m) stay the same, so the
    steady state builds no views (each one is a Python object tracemalloc counts)."""
    v = self._view_cache.get((k, n, m))
    if v is not None:
        return v
    mi = int(m)
    ph = self._phase[:k]
    pg = self._pg[:, :k]
    w = self._w[:, : 2 * k]
    # W_x viewed (k, 2, 2) as [oscillator, Im/Re, channel] is the float view of phasor·gain,
    # (k, channel, Re/Im), with the last axis reversed and swapped: one assignment, no ufunc
    pgf = pg.view(np.float64).reshape(3, k, 2, 2)[:, :, :, ::-1].transpose(0, 1, 3, 2)
    wk = w.reshape(3, k, 2, 2)
    yc, ys, yt = self._yb
    v = (ph, self._ph2[:k], ph[:, None], self._cur[:k], self._delta[:k], self._tgt[:k], self._step[:k],
         pg[0], pg[1], pg[2], wk[0], wk[1], wk[2], pgf[0], pgf[1], pgf[2], w[0], w[1], w[2],
         self._e[:, : 2 * k], self._f[:, : 2 * k], yc, ys, yt,
         yc[:mi], ys[:mi], yc[mi:n], yt[mi:n], yc[:n],
         (ph, self._advance[:k], self._absbuf[:k], ph.real, ph.imag))
    if len(self._view_cache) >= 16:
        self._view_cache.clear()
    self._view_cache[(k, n, m)] = v
    return v

def gain_step(self, v: tuple, r, n: int, m) -> None:
    """A block's gain state: the weights W (cur; during a ramp also its slope, and when the ramp
    ends inside the block the target), then cur and the ramp advanced by n samples. Shared by
    :meth:`AudioEngine._synth` and the offline :class:`~sonify.audio.chunked.ChunkedEngine` (the same
    arithmetic, so both render the same samples). Contiguous ufuncs and assignments only."""
    (_, ph2, phase_col, cur, slope, tgt, step, pg_c, pg_s, pg_t, wk_c, wk_s, wk_t,
     pgf_c, pgf_s, pgf_t) = v[:16]
    copyto, multiply = np.copyto, np.multiply
    copyto(ph2, phase_col)
    multiply(ph2, cur, out=pg_c)
    copyto(wk_c, pgf_c, casting="unsafe")
    if r > 0:  # gains glide from cur by `slope` per sample: g(i) = cur + slope·(i + 1), i < r
        sc = self._sc
        np.subtract(tgt, cur, out=slope)
        sc[...] = 1.0 / r
        multiply(slope, sc, out=slope)
        multiply(ph2, slope, out=pg_s)
        copyto(wk_s, pgf_s, casting="unsafe")
        if m == r:
            if m < n:  # the rest of the block holds the target
                multiply(ph2, tgt, out=pg_t)
                copyto(wk_t, pgf_t, casting="unsafe")
            copyto(cur, tgt)
            self._ramp_left = 0.0
        else:
            sc[...] = n
            multiply(slope, sc, out=step)
            np.add(cur, step, out=cur)
            self._ramp_left = r - n

def advance_phases(self, n: int, k: int, pv: tuple) -> None:
    """Every phasor on by n samples, renormalised (1-D ufuncs: no allocation). ``pv``: the
    views (phasors, their advance per block, |phasor| scratch, real and imaginary parts)."""
    ph, advance, absbuf, ph_re, ph_im = pv
    if n == self.block:
        ph *= advance
    else:  # a partial block (offline frame ends): the advance is row n of E
        row = self._row[:k]
        row.real = self._e[n, 0: 2 * k:2]
        row.imag = self._e[n, 1: 2 * k:2]
        ph *= row
    # ph / |ph| as numpy divides a complex by a real (times the reciprocal), per part
    np.abs(ph, out=absbuf)
    np.divide(self._one, absbuf, out=absbuf)
    np.multiply(ph_re, absbuf, out=ph_re)
    np.multiply(ph_im, absbuf, out=ph_im)
