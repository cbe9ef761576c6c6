"""The ``itd_ild`` glide of :class:`sonify.audio.engine.AudioEngine` (its ``_synth_delayed``), kept
apart from the engine so each stays readable: the engine's state, rendered without allocating.

Each ear's gains glide from where they were to the new targets starting that ear's delay later
(fractional samples, linear interpolation), so onsets and level changes reach the far ear late by
the same Woodworth delay as its fine structure. Units: samples (delays, positions), linear gains.
"""

from __future__ import annotations

import numpy as np


def synth_delayed(e, n: int, k: int, out: np.ndarray) -> None:
    """A block during an ``itd_ild`` glide: ear c of oscillator j has the gain
    g(i) = start + (tgt - start)·clip((i + 1 - d_jc) / R, 0, 1) at sample i of the glide (R its
    length, d_jc that ear's delay in samples), i.e. the glide of the near ear delayed by d_jc,
    linearly interpolated between samples. Per-sample weights (k·n multiplies per ear): only
    while gliding; once every ear has arrived the plain ``_synth`` takes over.

    In real arithmetic, ear c is Σ_j E_j(i)·[Im, Re](p_j·start_jc) + frac_jc(i)·E_j(i)·[Im, Re](p_j·Δ_jc)
    (E_j its cos and sin columns, p_j its phasor): one product G @ WD, G = [frac_L⊙E | frac_R⊙E | E],
    the fractions themselves an outer product clipped in place. Contiguous preallocated buffers,
    cached views and 1-D ufuncs only, so numpy allocates nothing (no temporaries, no iterator)."""
    v = e._dviews.get((k, n))
    if v is None:
        v = delayed_views(e, k, n)
    (gt_frac, gt_l, gt_r, gt_e, g, e_t, wd, ears, bt, bt_r, at0, yd_n, ph, d, d_im, d_re,
     phases, cur_tgt) = v
    rs = e._sr
    rs[...] = -1.0 / e._rspan
    ear0, ear1 = ears                                # (a for loop would make an iterator)
    _ear_weights(e, ear0, d, ph, d_im, d_re, rs)
    _ear_weights(e, ear1, d, ph, d_im, d_re, rs)
    rs[...] = 1.0 / e._rspan                         # (a ufunc of 0-d operands allocates)
    np.copyto(bt_r, rs, casting="unsafe")               # column 0: 1/R
    rs32 = e._sr32
    rs32[...] = e._rpos                              # an integer: exact in float32, as i + 1 is
    np.add(e._ibase, rs32, out=at0)                  # i + 1 + rpos
    np.dot(bt, e._at, out=gt_frac)                  # (i + 1 + rpos - d) / R
    np.minimum(gt_frac, e._s1, out=gt_frac)
    np.maximum(gt_frac, e._s0, out=gt_frac)
    np.multiply(gt_l, e_t, out=gt_l)
    np.multiply(gt_r, e_t, out=gt_r)
    np.copyto(gt_e, e_t)
    np.dot(g, wd, out=e._yd)
    np.copyto(out, yd_n)
    e._rpos += n
    left = e._ramp_left - n
    kv, kvc, kvc2, cur, tgt, start, dly = cur_tgt
    if left <= 0:
        e._ramp_left = 0.0
        np.copyto(cur, tgt)
    else:  # where each ear's glide has got to: cur = start + Δ·clip((rpos - d) / R, 0, 1)
        e._ramp_left = left
        rs[...] = e._rpos
        np.subtract(rs, dly, out=kv)
        rs[...] = 1.0 / e._rspan
        np.multiply(kv, rs, out=kv)
        np.maximum(kv, e._z0, out=kv)                # np.clip's order: the lower bound first
        np.minimum(kv, e._one, out=kv)
        np.copyto(kvc2, kv)                          # as a complex operand (real part), so the
        np.subtract(tgt, start, out=kvc)             # products are contiguous complex ufuncs
        np.multiply(kvc, kvc2, out=kvc)
        np.add(start, kvc, out=cur)
    e._advance_phases(n, k, phases)


def _ear_weights(e, ear, d, ph, d_im, d_re, rs) -> None:
    """Ear c's rows of WD (its start and glide weights; none in the other ear's glide rows) and
    its delays over -R in BT's second column."""
    tgt_c, start_c, dly_c, w_d, w_s, b_d, w_0, kd = ear
    np.copyto(w_0, e._s0)
    np.subtract(tgt_c, start_c, out=d)
    np.multiply(d, ph, out=d)
    np.copyto(w_d[0], d_im, casting="unsafe")
    np.copyto(w_d[1], d_re, casting="unsafe")
    np.multiply(start_c, ph, out=d)
    np.copyto(w_s[0], d_im, casting="unsafe")
    np.copyto(w_s[1], d_re, casting="unsafe")
    np.multiply(dly_c, rs, out=kd)                   # in float64, then cast: a mixed-type ufunc
                                                     # would buffer its operands
    np.copyto(b_d[0], kd, casting="unsafe")
    np.copyto(b_d[1], kd, casting="unsafe")


def delayed_views(e, k: int, n: int) -> tuple:
    """The views :func:`synth_delayed` works on for ``k`` oscillators and ``n`` samples, cached."""
    rows = e.block + 1
    gt = e._gt[: 6 * k * rows].reshape(6 * k, rows)
    wd, bt = e._wd[: 6 * k], e._bt[: 4 * k]
    d = e._kc[:k, 0]
    ph = e._phase[:k]
    ears = tuple((e._tgt[:k, c], e._start[:k, c], e._dly[:k, c],
                  (wd[2 * k * c: 2 * k * (c + 1): 2, c], wd[2 * k * c + 1: 2 * k * (c + 1): 2, c]),
                  (wd[4 * k::2, c], wd[4 * k + 1::2, c]),
                  (bt[2 * k * c: 2 * k * (c + 1): 2, 1], bt[2 * k * c + 1: 2 * k * (c + 1): 2, 1]),
                  wd[2 * k * (1 - c): 2 * k * (2 - c), c], e._kd[:k])
                 for c in (0, 1))
    v = (gt[: 4 * k], gt[: 2 * k], gt[2 * k: 4 * k], gt[4 * k:], gt.T, e._e[:, : 2 * k].T, wd, ears,
         bt, bt[:, 0], e._at[0], e._yd[:n], ph, d, d.imag, d.real,
         (ph, e._advance[:k], e._absbuf[:k], ph.real, ph.imag),
         (e._kv[:k], e._kc[:k], e._kc2[:k], e._cur[:k], e._tgt[:k], e._start[:k], e._dly[:k]))
    if len(e._dviews) >= 16:
        e._dviews.clear()
    e._dviews[(k, n)] = v
    return v
