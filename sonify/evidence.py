"""Ground evidence shared by every producer of a DepthGrid (the stereo front end and
:meth:`sonify.scene.Scene.grid`): the walk up each column that finds how far the ground is seen
clear (``columns["ground_clear_m"]``) and the sky mask. The definitions are in
:mod:`sonify.grid`'s docstring; :mod:`sonify.grid` re-exports everything here.

A leaf: imports only numpy and the standard library.
"""

from __future__ import annotations

import math

import numpy as np

GROUND_FRACTION = 0.25        # masks["ground"]: fraction of a cell's pixels that are ground
SKY_CLEAR_FRACTION = 0.5      # masks["sky"]: ground seen clear to this fraction of max_range_m
CLEAR_BLOCK_FRACTION = 0.1    # ground_clear: obstacle fraction of a row (across the column) that blocks it
CLEAR_ROW_FRACTION = 0.5      # ground_clear: ground (or beyond-range) fraction that makes a row clear


def ground_clear(ground: np.ndarray, blocked: np.ndarray, beyond: np.ndarray, depth: np.ndarray,
                 max_range_m: float, gap_rows: int = 0, camera_height_m: float = math.nan,
                 hide_m: float = 0.0) -> np.ndarray:
    """``columns["ground_clear_m"]`` from per-row fractions across each grid column (R, cols),
    row 0 at the top: ``ground`` (ground pixels within range), ``blocked`` (obstacle or hole
    pixels), ``beyond`` (pixels measured beyond ``max_range_m`` where the ground itself lies
    beyond it: clear), and ``depth``, the ground plane's depth Z at each row (+inf above the
    horizon). Walking up from the bottom: a row is clear when ground + beyond >=
    ``CLEAR_ROW_FRACTION``, blocked when obstacles >= ``CLEAR_BLOCK_FRACTION``, else unseen. The
    walk starts at the first clear row (an obstacle before it: NaN), passes runs of at most
    ``gap_rows`` unseen rows, and stops at a blocked row or a longer unseen run. The result is the
    ground depth of the last clear row, capped at ``max_range_m`` (clear to the end), NaN when the
    walk saw no ground row. Vectorised over columns (cumulative sums, no per-column loop).

    A longer unseen run with clear ground above it is passed too when nothing that matters could
    hide in it (``hide_m`` > 0 and ``camera_height_m`` known): an obstacle standing at the run's
    near end (ground depth Zn of the clear row below) that the clear row above it (ground depth Zf)
    does not see over is at most ``camera_height_m``·(1 − Zn/Zf) tall; when that is below ``hide_m``
    (a texture-less patch of ground, not something to walk into) the walk goes on."""
    g = ground[::-1] >= CLEAR_ROW_FRACTION                     # bottom row first
    clear = (ground[::-1] + beyond[::-1]) >= CLEAR_ROW_FRACTION
    block = blocked[::-1] >= CLEAR_BLOCK_FRACTION
    clear &= ~block
    n, cols = clear.shape
    i = np.arange(n)[:, None]
    has = clear.any(axis=0)
    start = np.where(has, np.argmax(clear, axis=0), n)
    gap = ~clear & ~block
    cs = np.concatenate([np.zeros((1, cols), np.int64), np.cumsum(gap, axis=0)])
    L = gap_rows + 1
    long_gap = np.zeros_like(gap)
    if n >= L:
        long_gap[: n - L + 1] = (cs[L:] - cs[:-L]) == L
    long_gap[n - L + 1:] = False     # a gap running off the top of the view ends at the last clear row anyway
    stop_row = (block | long_gap) & (i >= start[None, :])
    stop = np.where(stop_row.any(axis=0), np.argmax(stop_row, axis=0), n)
    early = (block & (i < start[None, :])).any(axis=0)
    last = np.maximum.accumulate(np.where(clear, i, -1), axis=0)
    last_clear = last[np.clip(stop - 1, 0, n - 1), np.arange(cols)]
    gcs = np.concatenate([np.zeros((1, cols), np.int64), np.cumsum(g, axis=0)])
    saw_ground = gcs[stop, np.arange(cols)] - gcs[np.minimum(start, n), np.arange(cols)] > 0
    z = depth[::-1][np.clip(last_clear, 0, n - 1), np.arange(cols)].astype(np.float64)
    z = np.minimum(z, max_range_m)
    ok = has & ~early & saw_ground & (last_clear >= 0)
    if hide_m > 0 and math.isfinite(camera_height_m):
        dep = depth[::-1]
        for c in np.flatnonzero(ok & (stop < n) & ~block[np.minimum(stop, n - 1), np.arange(cols)]):
            lc = _walk_past_low_gaps(clear[:, c], block[:, c], dep[:, c], int(stop[c]), int(last_clear[c]),
                                     L, camera_height_m, hide_m)
            z[c] = min(float(dep[lc, c]), max_range_m)
    return np.where(ok, z, np.nan).astype(np.float32)


def _walk_past_low_gaps(clear: np.ndarray, block: np.ndarray, depth: np.ndarray, stop: int, last: int,
                        run: int, height_m: float, hide_m: float) -> int:
    """One column of :func:`ground_clear` (bottom row first) stopped at a long unseen run starting
    at row ``stop``: the last clear row reached when runs too low to hide ``hide_m`` are passed."""
    n = clear.size
    while stop < n and not block[stop]:
        above = np.flatnonzero(clear[stop:] | block[stop:])
        if above.size == 0 or block[stop + above[0]]:
            return last
        nxt = stop + int(above[0])                       # the first clear row above the run
        zn, zf = float(depth[last]), float(depth[nxt])
        if not (math.isfinite(zn) and zf > zn and height_m * (1.0 - zn / zf) < hide_m):
            return last
        # walk on from there, as the vectorised walk does: to the next block or long run
        i = nxt
        gap = 0
        while i < n:
            if block[i]:
                return last
            if clear[i]:
                last, gap = i, 0
            else:
                gap += 1
                if gap >= run:
                    break
            i += 1
        stop = i - gap + 1 if i < n else n
        if i >= n:
            return last
    return last


def sky_mask(distance: np.ndarray, ground_depth_cells: np.ndarray, clear_m: np.ndarray,
             max_range_m: float) -> np.ndarray:
    """``masks["sky"]``: not an obstacle, no ray of the cell meets the ground within range, and the
    ground seen clear below it to at least ``SKY_CLEAR_FRACTION``·``max_range_m``."""
    with np.errstate(invalid="ignore"):
        far_column = np.nan_to_num(clear_m, nan=0.0) >= SKY_CLEAR_FRACTION * max_range_m * 0.9999
        return (~np.isfinite(distance) & (np.nan_to_num(ground_depth_cells, nan=0.0) > max_range_m)
                & far_column[None, :])
