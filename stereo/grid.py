"""Vectorised reduction of a per-pixel disparity image to a rows × cols grid.

Each pixel belongs to one cell (cell edges at round(k·W/cols), round(k·H/rows), so any image size
works). Disparities are quantised to 1/16 px (the matchers' own resolution) and counted per cell
with ``np.bincount`` over the obstacle pixels only (whole pixels, then sixteenths); the statistic
comes from the per-cell histogram:

- ``nearest`` (default): the nearest surface with real support in the cell, located by its centre
  (see :func:`nearest_cluster`): unbiased where ``p90`` is biased toward the camera by about one
  noise sigma (0.5–0.7 px at half resolution: 12–18 % at 3–7 m on a 63 mm baseline), and a thin
  pole holding a few percent of the cell still wins it;
- ``p90``: the 90th-percentile disparity of the cell's obstacle pixels (the nearest 10 %);
- ``mode``: the most frequent whole-pixel disparity (the Varde seed's statistic, kept for fidelity;
  it picks whichever surface covers more of a mixed cell);
- ``min``: the nearest pixel (largest disparity) — the least robust to a single outlier.

No per-cell Python loop, no nanpercentile.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import cv2
import numpy as np

from sonify.errors import ParameterError

STATISTICS = ("nearest", "p90", "mode", "min")
SUBPIX = 16
NEAREST_STEP = 4           # the nearest-cluster search works on 1/4 px bins (4 sixteenths)


@dataclass(frozen=True)
class NearestSettings:
    """How :func:`nearest_cluster` decides that a cluster of disparities is a real surface.

    ``support``: the fraction of the cell's valid pixels the cluster must hold within
    ±``window_px`` of a disparity, and at least ``min_pixels`` of them (so a few mismatched or
    noisy-tail pixels never make a surface); ``centre_px``: half-width of the window whose mean
    locates the cluster (a flat-kernel mean shift, ``iterations`` steps from the near edge).
    Windows are in matching pixels: the matcher's noise (≈ 0.5 px) is in pixels at any depth.
    ``window_frac``: the support window is at least ±this fraction of the bin's disparity (d +
    doffs): a slanted surface spreads its disparities over a fixed *fraction* of d at any matching
    resolution, so a fixed ±0.5 px window holds ever less of it as the resolution grows (Aloe at
    full resolution: the nearest surfaces of 15 of 173 cells held 0.1-3 % of their cell's pixels
    within ±0.5 px, under the 5 % support, and the cells reported the surface behind; ±1 % of d:
    2 cells). Below 0.5 px / window_frac of disparity (50 px at 1 %) the pixel window rules, unchanged.

    ``size_per_disparity`` (px of image per px of disparity: the smallest surface worth a cell's
    answer, m, over the baseline, m) and ``doffs`` (px): a surface at disparity d must also hold
    ((d + doffs)·size_per_disparity)² pixels, the area a square of that size covers at its depth,
    so a blob of a few mismatched pixels near the top of the search range (0.4 m away, where a
    1 cm square covers 50 px) is no surface; far away the floor of ``min_pixels`` rules. 0: off."""

    support: float = 0.05
    min_pixels: int = 8
    window_px: float = 0.5
    window_frac: float = 0.0
    centre_px: float = 0.75
    iterations: int = 5
    size_per_disparity: float = 0.0
    doffs: float = 0.0


@lru_cache(maxsize=16)
def cell_index(height: int, width: int, rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """(flat cell index per pixel (H·W,) int32, pixel count per cell (rows·cols,) int64)."""
    if rows < 1 or cols < 1 or rows > height or cols > width:
        raise ParameterError(f"grid {rows}x{cols} (rows x cols) does not fit a {width}x{height} image")
    r = (np.arange(height) * rows // height).astype(np.int32)
    c = (np.arange(width) * cols // width).astype(np.int32)
    idx = (r[:, None] * cols + c[None, :]).ravel()
    idx.setflags(write=False)
    counts = np.bincount(idx, minlength=rows * cols)
    counts.setflags(write=False)
    return idx, counts


@dataclass(frozen=True)
class CellStats:
    """Per-cell results, all (rows, cols)."""

    value: np.ndarray          # the statistic's disparity (NaN where the cell has no obstacle pixel)
    valid: np.ndarray          # valid pixel count
    obstacle: np.ndarray       # obstacle pixel count
    total: np.ndarray          # pixel count

    @property
    def confidence(self) -> np.ndarray:
        return (self.valid / np.maximum(self.total, 1)).astype(np.float32)


def quantise(d: np.ndarray, lo: float, nbins: int) -> np.ndarray:
    """Bin index of disparities d (px) at 1/16 px from ``lo``, clipped to [0, nbins)."""
    q = np.rint((np.asarray(d, dtype=np.float32) - np.float32(lo)) * SUBPIX)
    return np.clip(np.nan_to_num(q, nan=0.0), 0, nbins - 1).astype(np.int32)


def histogram_quantile(counts: np.ndarray, quantile: float) -> np.ndarray:
    """Per row of ``counts`` (ncell, nbins): the bin holding the ``quantile`` sample (NaN if empty)."""
    cum = np.cumsum(counts, axis=1)
    n = cum[:, -1]
    target = np.maximum(np.ceil(quantile * n), 1)
    b = np.argmax(cum >= target[:, None], axis=1).astype(np.float64)
    b[n == 0] = np.nan
    return b


def _quantile_coarse_fine(counts: np.ndarray, quantile: float, coarse: np.ndarray | None = None) -> np.ndarray:
    """histogram_quantile in two steps (whole pixels, then sixteenths): ~3x less work per cell.
    ``coarse`` (ncell, nbins/16) may be given when already counted."""
    ncell, nbins = counts.shape
    if nbins % SUBPIX:
        return histogram_quantile(counts, quantile)
    c3 = counts.reshape(ncell, nbins // SUBPIX, SUBPIX)
    if coarse is None:
        coarse = c3.sum(axis=2)
    cum = np.cumsum(coarse, axis=1)
    n = cum[:, -1]
    target = np.maximum(np.ceil(quantile * n), 1)
    cb = np.argmax(cum >= target[:, None], axis=1)
    rows = np.arange(ncell)
    before = np.where(cb > 0, cum[rows, cb - 1], 0)
    fine = np.cumsum(c3[rows, cb], axis=1)
    fb = np.argmax(fine >= (target - before)[:, None], axis=1)
    b = (cb * SUBPIX + fb).astype(np.float64)
    b[n == 0] = np.nan
    return b


def reduce(q: np.ndarray, obstacle: np.ndarray, valid: np.ndarray, rows: int, cols: int, nbins: int,
           statistic: str = "nearest", nearest: NearestSettings | None = None) -> CellStats:
    """Reduce bin indices ``q`` (H, W) of the ``obstacle`` pixels to one bin per cell.

    ``valid`` (H, W) counts towards confidence; ``obstacle`` must be a subset of ``valid``. The
    returned ``value`` is in bins (divide by 16 and add the quantisation origin to get pixels).
    """
    _check_statistic(statistic)
    h, w = q.shape
    sel = np.flatnonzero(obstacle)                  # only the obstacle pixels (typically a minority)
    return _reduce_selected(q.ravel()[sel], sel, valid, h, w, rows, cols, nbins, statistic, nearest)


def reduce_disparity(d: np.ndarray, obstacle: np.ndarray, valid: np.ndarray, rows: int, cols: int, nbins: int,
                     statistic: str = "nearest", nearest: NearestSettings | None = None,
                     wanted: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None) -> CellStats:
    """:func:`reduce` of disparities ``d`` (px, >= 0) quantised to round(16·d) (clipped to the
    last bin) — quantised only at the obstacle pixels. ``wanted`` (nearest only): from the flat
    per-cell (valid, obstacle) pixel counts, the cells whose value the caller will use; the others
    get NaN without the cluster search (a cell already decided free or unknown by its counts)."""
    _check_statistic(statistic)
    h, w = d.shape
    sel = np.flatnonzero(obstacle)
    q = (d.ravel().take(sel) * np.float32(SUBPIX) + np.float32(0.5)).astype(np.int32)
    np.minimum(q, nbins - 1, out=q)
    return _reduce_selected(q, sel, valid, h, w, rows, cols, nbins, statistic, nearest, wanted=wanted)


def reduce_selected(q: np.ndarray, sel: np.ndarray, valid: np.ndarray, rows: int, cols: int, nbins: int,
                    statistic: str = "nearest", nearest: NearestSettings | None = None,
                    valid_count: np.ndarray | None = None) -> CellStats:
    """:func:`reduce` of already selected pixels: ``sel`` = their flat indices in ``valid``'s
    (H, W) image, ``q`` = their bin indices (sixteenths, in [0, nbins)). ``valid_count``: the
    caller's :func:`cell_any_fraction` of ``valid`` when it has one (not counted twice)."""
    _check_statistic(statistic)
    h, w = valid.shape
    return _reduce_selected(q, sel, valid, h, w, rows, cols, nbins, statistic, nearest, valid_count)


def _check_statistic(statistic: str) -> None:
    if statistic not in STATISTICS:
        raise ParameterError(f"statistic = {statistic!r} is not allowed: must be one of {', '.join(STATISTICS)}")


def nearest_cluster(counts: np.ndarray, valid: np.ndarray, settings: NearestSettings, step: float = 1.0,
                    origin: float = 0.0, cells: np.ndarray | None = None) -> np.ndarray:
    """Per row of ``counts`` (ncell, nbins; bin b is the disparity origin + b·step px): the centre
    of the nearest supported cluster of disparities, in px (NaN where the row is empty).

    1. The window mass S[b] = pixels within ±``window_px`` of bin b (two gathers of a cumulative
       sum). The threshold is max(``min_pixels``, ``support``·valid, the area of the smallest
       surface at bin b's depth) — capped at the row's largest window mass, so a cell whose
       obstacle pixels are all spread out still gets its densest part.
    2. From the near end (largest disparity) the first bin whose window reaches the threshold: the
       near edge of the nearest real surface (a handful of noisy-tail or mismatched pixels never
       reach it).
    3. A flat-kernel mean shift from there (``iterations`` steps of "the mean of the pixels within
       ±``centre_px``", the first step within ±max(``centre_px``, ``window_px``) so that it always
       reaches the pixels that made the support): it walks into the cluster and stops at its
       centre, which is unbiased where the near edge (and any fixed quantile) is biased toward the
       camera by the noise.

    All cells at once: cumulative sums and gathers, no per-cell loop. ``cells`` (ncell bool): only
    these rows are searched (the others come back NaN); each row's answer depends on its own counts
    only, so the searched rows are exactly as without it.
    """
    ncell, nb = counts.shape
    out = np.full(ncell, np.nan)
    any_ = counts.any(axis=1) if cells is None else counts.any(axis=1) & cells
    filled = np.flatnonzero(any_) if ncell else np.zeros(0, np.int64)
    if nb == 0 or filled.size == 0:
        return out
    cnt = counts[filled] if filled.size < ncell else counts
    n = cnt.shape[0]
    # the support half-width per bin: ±window_px, widened to ±window_frac of the bin's disparity
    kb = np.full(nb, max(0, int(round(settings.window_px / step))), np.int64)
    if settings.window_frac > 0:
        rel = settings.window_frac * np.maximum(origin + np.arange(nb) * step + settings.doffs, 0.0) / step
        np.maximum(kb, np.rint(rel).astype(np.int64), out=kb)
    k = int(kb.max())
    kc = max(1, int(round(settings.centre_px / step)))
    pad = max(k, kc) + 1
    # cumulative counts and moments with `pad` empty bins either side: window sums are slices
    cum = np.zeros((n, nb + 2 * pad + 1), np.int64)
    np.cumsum(cnt, axis=1, out=cum[:, pad + 1: pad + 1 + nb])
    cum[:, pad + 1 + nb:] = cum[:, pad + nb: pad + 1 + nb]
    mom = np.zeros_like(cum)
    np.cumsum(cnt * np.arange(nb), axis=1, out=mom[:, pad + 1: pad + 1 + nb])
    mom[:, pad + 1 + nb:] = mom[:, pad + nb: pad + 1 + nb]
    if settings.window_frac > 0:                                                 # pixels within ±kb of each bin
        b = np.arange(nb)
        S = cum[:, pad + 1 + b + kb] - cum[:, pad + b - kb]
    else:
        S = cum[:, pad + 1 + k: pad + 1 + k + nb] - cum[:, pad - k: pad - k + nb]
    need = np.maximum(float(settings.min_pixels), settings.support * np.asarray(valid, np.float64).ravel()[
        filled if filled.size < ncell else slice(None)])
    top = S.max(axis=1)
    need = np.minimum(need, top)[:, None]
    if settings.size_per_disparity > 0:  # the area the smallest surface covers at each bin's depth
        disp = np.maximum(origin + np.arange(nb) * step + settings.doffs, 0.0)
        need = np.minimum(np.maximum(need, (disp * settings.size_per_disparity) ** 2), top[:, None])
    start = nb - 1 - np.argmax((S >= need)[:, ::-1], axis=1)
    c = start.astype(np.float64)
    # flat gathers (row offset + bin) instead of 2-D fancy indexing: the same values, fewer passes
    stride = cum.shape[1]
    base = np.arange(n) * stride + pad
    cumf, momf = cum.ravel(), mom.ravel()
    for i in range(max(0, settings.iterations)):
        # the first step spans at least the support window: the start bin can lie up to window_px
        # beyond the cluster's near edge, where a narrower centre window would hold no pixel
        ci = np.rint(c).astype(np.int64)
        np.clip(ci, 0, nb - 1, out=ci)
        kk = (np.maximum(kc, kb[ci]) if settings.window_frac > 0 else max(kc, k)) if i == 0 else kc
        ci += base
        hi, lo = ci + (kk + 1), ci - kk
        m = cumf.take(hi) - cumf.take(lo)
        c = np.where(m > 0, (momf.take(hi) - momf.take(lo)) / np.maximum(m, 1), c)
    out[filled] = origin + c * step
    return out


def _reduce_selected(qsel: np.ndarray, sel: np.ndarray, valid: np.ndarray, h: int, w: int, rows: int, cols: int,
                     nbins: int, statistic: str, nearest: NearestSettings | None = None,
                     valid_count: np.ndarray | None = None,
                     wanted: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None) -> CellStats:
    _, total = cell_index(h, w, rows, cols)
    ncell = rows * cols
    vcount = (cell_any_fraction(valid, rows, cols) if valid_count is None else valid_count).ravel()
    if statistic == "nearest" and nbins % NEAREST_STEP == 0:
        # 1/4 px bins (q in [4b, 4b + 3] sixteenths: the bin's centre is 4b + 1.5), over only the
        # range of bins the obstacle pixels use
        qb = qsel >> 2
        lo = int(qb.min()) if qb.size else 0
        nq = (int(qb.max()) - lo + 1) if qb.size else 1
        cell = cell_index(h, w, rows, cols)[0].take(sel)
        counts = np.bincount(cell * nq + (qb - lo), minlength=ncell * nq).reshape(ncell, nq)
        ocount = counts.sum(axis=1)
        value = nearest_cluster(counts, vcount, nearest or NearestSettings(), step=NEAREST_STEP / SUBPIX,
                                origin=(lo * NEAREST_STEP + 1.5) / SUBPIX,
                                cells=None if wanted is None else wanted(vcount, ocount)) * SUBPIX
        return CellStats(value=value.reshape(rows, cols), valid=vcount.reshape(rows, cols),
                         obstacle=ocount.reshape(rows, cols), total=total.reshape(rows, cols))
    key = _scaled_index(h, w, rows, cols, nbins).take(sel) + qsel
    counts = np.bincount(key, minlength=ncell * nbins).reshape(ncell, nbins)
    if statistic == "nearest":
        ocount = counts.sum(axis=1)
        value = nearest_cluster(counts, vcount, nearest or NearestSettings(), step=1.0 / SUBPIX) * SUBPIX
    elif statistic in ("p90", "min") and nbins % SUBPIX == 0:
        coarse = np.bincount(key >> 4, minlength=ncell * nbins // SUBPIX).reshape(ncell, nbins // SUBPIX)
        ocount = coarse.sum(axis=1)
        value = _quantile_coarse_fine(counts, 0.9 if statistic == "p90" else 1.0, coarse)
    elif statistic in ("p90", "min"):
        ocount = counts.sum(axis=1)
        value = histogram_quantile(counts, 0.9 if statistic == "p90" else 1.0)
    else:  # mode over whole-pixel bins, reported at the bin's mean sub-pixel position
        ocount = counts.sum(axis=1)
        whole = nbins // SUBPIX
        c16 = counts[:, : whole * SUBPIX].reshape(ncell, whole, SUBPIX)
        tot = c16.sum(axis=2)
        best = np.argmax(tot, axis=1)
        sub = c16[np.arange(ncell), best]
        with np.errstate(invalid="ignore", divide="ignore"):
            mean_sub = (sub * np.arange(SUBPIX)).sum(axis=1) / sub.sum(axis=1)
        value = best * SUBPIX + mean_sub
        value[ocount == 0] = np.nan
    return CellStats(value=value.reshape(rows, cols), valid=vcount.reshape(rows, cols),
                     obstacle=ocount.reshape(rows, cols), total=total.reshape(rows, cols))


@lru_cache(maxsize=16)
def _scaled_index(height: int, width: int, rows: int, cols: int, nbins: int) -> np.ndarray:
    idx, _ = cell_index(height, width, rows, cols)
    out = idx.astype(np.int64 if rows * cols * nbins >= 2**31 else np.int32) * nbins
    out.setflags(write=False)
    return out


def cell_edges(height: int, width: int, rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """(row edges (rows + 1,), column edges (cols + 1,)): each cell's first pixel and one past its last."""
    return _edges(height, width, rows, cols)


@lru_cache(maxsize=16)
def _edges(height: int, width: int, rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """First pixel row/column of each cell and one past the last (the cells of :func:`cell_index`)."""
    r = -(-np.arange(rows + 1) * height // rows)          # ceil(k·H/rows)
    c = -(-np.arange(cols + 1) * width // cols)
    return r, c


def cell_any_fraction(mask: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """Per cell: count of True pixels in ``mask`` (rows, cols) int64, from one integral image."""
    h, w = mask.shape
    r, c = _edges(h, w, rows, cols)
    ii = cv2.integral(mask.view(np.uint8) if mask.dtype == np.bool_ else mask.astype(np.uint8))
    sub = ii[r][:, c].astype(np.int64)
    return sub[1:, 1:] - sub[:-1, 1:] - sub[1:, :-1] + sub[:-1, :-1]


def disparity_grid(d: np.ndarray, obstacle: np.ndarray, valid: np.ndarray, rows: int, cols: int,
                   statistic: str = "nearest", d_max: float | None = None, d_min: float = 0.0,
                   nearest: NearestSettings | None = None) -> CellStats:
    """Like :func:`reduce` but on float disparities (px); ``value`` comes back in pixels."""
    if d_max is None:
        vals = d[obstacle]
        d_max = float(vals.max()) if vals.size else d_min + 1.0
    nbins = int(np.ceil((d_max - d_min) * SUBPIX)) + 2
    nbins = ((nbins + SUBPIX - 1) // SUBPIX) * SUBPIX
    stats = reduce(quantise(d, d_min, nbins), obstacle, valid, rows, cols, nbins, statistic, nearest)
    return CellStats(value=stats.value / SUBPIX + d_min, valid=stats.valid, obstacle=stats.obstacle,
                     total=stats.total)
