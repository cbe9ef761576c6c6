"""Vectorised reduction of a per-pixel disparity image to a rows × cols grid.

Each pixel belongs to one cell (cell edges at round(k·W/cols), round(k·H/rows), so any image size
works). Disparities are quantised to 1/16 px (the matchers' own resolution) and counted per cell
with ``np.bincount`` over the obstacle pixels only (whole pixels, then sixteenths); the statistic
comes from the per-cell histogram:

- ``p90``: the 90th-percentile disparity of the cell's obstacle pixels (the nearest 10 %; default);
- ``mode``: the most frequent whole-pixel disparity (the Varde seed's statistic, kept for fidelity;
  it picks whichever surface covers more of a mixed cell);
- ``min``: the nearest pixel (largest disparity) — the least robust to a single outlier.

No per-cell Python loop, no nanpercentile.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from sonify.errors import ParameterError

STATISTICS = ("p90", "mode", "min")
SUBPIX = 16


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
           statistic: str = "p90") -> CellStats:
    """Reduce bin indices ``q`` (H, W) of the ``obstacle`` pixels to one bin per cell.

    ``valid`` (H, W) counts towards confidence; ``obstacle`` must be a subset of ``valid``. The
    returned ``value`` is in bins (divide by 16 and add the quantisation origin to get pixels).
    """
    if statistic not in STATISTICS:
        raise ParameterError(f"statistic = {statistic!r} is not allowed: must be one of {', '.join(STATISTICS)}")
    h, w = q.shape
    sel = np.flatnonzero(obstacle)                  # only the obstacle pixels (typically a minority)
    return _reduce_selected(q.ravel()[sel], sel, valid, h, w, rows, cols, nbins, statistic)


def reduce_disparity(d: np.ndarray, obstacle: np.ndarray, valid: np.ndarray, rows: int, cols: int, nbins: int,
                     statistic: str = "p90") -> CellStats:
    """:func:`reduce` of disparities ``d`` (px, >= 0) quantised to round(16·d) (clipped to the
    last bin) — quantised only at the obstacle pixels."""
    if statistic not in STATISTICS:
        raise ParameterError(f"statistic = {statistic!r} is not allowed: must be one of {', '.join(STATISTICS)}")
    h, w = d.shape
    sel = np.flatnonzero(obstacle)
    q = (d.ravel()[sel] * np.float32(SUBPIX) + np.float32(0.5)).astype(np.int32)
    np.minimum(q, nbins - 1, out=q)
    return _reduce_selected(q, sel, valid, h, w, rows, cols, nbins, statistic)


def _reduce_selected(qsel: np.ndarray, sel: np.ndarray, valid: np.ndarray, h: int, w: int, rows: int, cols: int,
                     nbins: int, statistic: str) -> CellStats:
    _, total = cell_index(h, w, rows, cols)
    ncell = rows * cols
    vcount = cell_any_fraction(valid, rows, cols).ravel()
    key = _scaled_index(h, w, rows, cols, nbins)[sel] + qsel
    counts = np.bincount(key, minlength=ncell * nbins).reshape(ncell, nbins)
    if statistic in ("p90", "min") and nbins % SUBPIX == 0:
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
                   statistic: str = "p90", d_max: float | None = None, d_min: float = 0.0) -> CellStats:
    """Like :func:`reduce` but on float disparities (px); ``value`` comes back in pixels."""
    if d_max is None:
        vals = d[obstacle]
        d_max = float(vals.max()) if vals.size else d_min + 1.0
    nbins = int(np.ceil((d_max - d_min) * SUBPIX)) + 2
    nbins = ((nbins + SUBPIX - 1) // SUBPIX) * SUBPIX
    stats = reduce(quantise(d, d_min, nbins), obstacle, valid, rows, cols, nbins, statistic)
    return CellStats(value=stats.value / SUBPIX + d_min, valid=stats.valid, obstacle=stats.obstacle,
                     total=stats.total)
