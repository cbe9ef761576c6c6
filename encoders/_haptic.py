"""Helpers shared by the belt encoders (varde-belt, ring-belt, lechal): what stands in the walker's
path (:func:`judge_cells`), distance -> duty tables, intensity hysteresis, repeating alerts and grid
regions given as fractions.

Private to the encoders package; imports only the leaves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from sonify.cues import Event
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.walkable import Alert


def check_table(distances: Sequence[float], duties: Sequence[float], dname: str = "distances_m",
                uname: str = "duties") -> None:
    """A distance -> duty table: same lengths, at least one row, distances strictly increasing."""
    if len(distances) < 1:
        raise ParameterError(f"{dname} = [] is not allowed: needs at least one distance")
    if len(distances) != len(duties):
        raise ParameterError(f"{dname} has {len(distances)} items but {uname} has {len(duties)}: "
                             "they must pair up (one duty per distance)")
    if any(b <= a for a, b in zip(distances, distances[1:])):
        raise ParameterError(f"{dname} = {list(distances)} is not allowed: must increase strictly")


def table_duty(distance_m, distances: Sequence[float], duties: Sequence[float],
               curve: str = "steps") -> np.ndarray:
    """Duty for each distance (array or scalar); 0 beyond the last distance, for free (+inf) and NaN.

    ``steps``: distance <= distances[0] -> duties[0]; distances[i-1] < d <= distances[i] -> duties[i].
    ``linear``: duties[0] at and below distances[0], linear between the points, 0 beyond the last.
    """
    d = np.asarray(distance_m, dtype=np.float64)
    edges = np.asarray(distances, dtype=np.float64)
    vals = np.asarray(duties, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        inside = np.isfinite(d) & (d <= edges[-1])
    dd = np.where(inside, d, edges[-1])
    if curve == "linear":
        out = np.interp(dd, edges, vals)
    else:
        out = vals[np.searchsorted(edges, dd, side="left").clip(0, len(vals) - 1)]
    return np.where(inside, out, 0.0)


def relax(prev: float | None, distance_m: float, hysteresis_m: float, duty_of) -> float:
    """Intensity with asymmetric hysteresis: more urgent at once, less urgent only when the distance
    has moved ``hysteresis_m`` beyond the boundary (so a distance on a table edge does not flicker)."""
    raw = float(duty_of(distance_m))
    if prev is None or raw >= prev or hysteresis_m <= 0:
        return raw
    near = float(duty_of(max(distance_m - hysteresis_m, 1e-6))) if math.isfinite(distance_m) else raw
    return near if near < prev else prev


def relax_array(prev: np.ndarray | None, distance_m: np.ndarray, hysteresis_m: float, duty_of) -> np.ndarray:
    """:func:`relax` for many motors at once (``prev`` None on the first frame)."""
    d = np.asarray(distance_m, dtype=np.float64)
    raw = np.asarray(duty_of(d), dtype=np.float64)
    if prev is None or hysteresis_m <= 0:
        return raw
    with np.errstate(invalid="ignore"):
        near = np.where(np.isfinite(d), duty_of(np.maximum(d - hysteresis_m, 1e-6)), raw)
    return np.where(raw >= prev, raw, np.where(near < prev, near, prev))


def entering_alert(name: str, repeat_s: float) -> Alert:
    """The sound presets' alert timing (``no_depth``, ``hole`` in tonal, objects and scan): an
    Event on the first frame of the condition and every ``repeat_s`` while it lasts, and again at
    once when it comes back: :class:`sonify.walkable.Alert` with no hold and no re-arm time (the
    guidance encoders hold 0.1 s and re-arm after 0.5 s clear). One implementation of "repeat an
    event while it lasts" for every encoder."""
    return Alert(name, repeat_s, hold_s=0.0, rearm_s=0.0)


def check_region(name: str, r: Sequence[float]) -> None:
    """A region [row_top, row_bottom, col_left, col_right] as fractions 0..1 of the grid."""
    if len(r) != 4:
        raise ParameterError(f"{name} = {list(r)} is not allowed: must be [row_top, row_bottom, col_left, col_right]")
    if not (r[0] < r[1] and r[2] < r[3]):
        raise ParameterError(f"{name} = {list(r)} is not allowed: needs row_top < row_bottom and col_left < col_right")


def regions_overlap(a: Sequence[float], b: Sequence[float]) -> bool:
    """Whether two fraction rectangles share an area (touching edges do not overlap)."""
    eps = 1e-9
    return a[0] < b[1] - eps and b[0] < a[1] - eps and a[2] < b[3] - eps and b[2] < a[3] - eps


def region_slices(name: str, r: Sequence[float], shape: tuple[int, int]) -> tuple[slice, slice]:
    """The cells of a fraction region on a grid of ``shape`` (edges rounded to the nearest cell)."""
    rows, cols = shape
    r0, r1 = int(round(r[0] * rows)), int(round(r[1] * rows))
    c0, c1 = int(round(r[2] * cols)), int(round(r[3] * cols))
    if r1 <= r0 or c1 <= c0:
        raise ParameterError(f"{name} = {list(r)} covers no cell of a {rows}x{cols} grid: use a finer grid "
                             "or a larger region")
    return slice(r0, r1), slice(c0, c1)


@dataclass(frozen=True)
class PathCells:
    """What each grid cell means for the walker's path (see :func:`judge_cells`), all (rows, cols).

    ``distance`` (m, float64): finite = something that may stand in the path at that depth (a
    measured obstacle, a hole, or an unknown cell's lower bound from the ground seen clear in front
    of it); +inf = nothing in the path; NaN = unknown without evidence (``unresolved``).
    ``bounded``: unknown cells whose distance is that lower bound; ``explained``: those of them
    whose column's clear ground ends at a measured obstacle (the thing that stops it is seen, e.g.
    the sky above a box), not at something unseen. ``blind``: cells whose column
    cannot observe nearer than ``blind_near_m``. ``evidence``: the grid carried ground evidence.
    """

    distance: np.ndarray
    unresolved: np.ndarray
    bounded: np.ndarray
    explained: np.ndarray
    blind: np.ndarray
    evidence: bool


def has_evidence(grid: DepthGrid) -> bool:
    """Whether ``grid`` carries the ground evidence and pose that resolve unknown cells."""
    return ("ground_clear_m" in grid.columns and "ground" in grid.masks
            and math.isfinite(grid.camera_height_m) and math.isfinite(grid.camera_pitch_deg))


def judge_cells(grid: DepthGrid, min_height_m: float, head_height_m: float, blind_near_m: float) -> PathCells:
    """Each cell judged by what could stand in the walker's path between ``min_height_m`` and
    ``head_height_m`` above the ground (metres).

    - A measured obstacle counts at its distance when its cell's height span there overlaps
      [min_height_m, head_height_m] (a sign above the head or a patch lower than a kerb does not);
      a hole always counts. Without a pose (NaN) every obstacle counts.
    - A free cell (+inf) is free.
    - An unknown cell is free only with evidence of "nothing there": ``masks["sky"]``, or ground
      seen in its column at or below it (``masks["ground"]``) and clear out to
      ``columns["ground_clear_m"]`` = G with its rays at depth G wholly below ``min_height_m`` or
      above ``head_height_m`` (whatever stands at G or beyond in it is lower or higher still), or G
      at the end of range. With ground seen clear to a nearer G otherwise, nothing standing on the
      ground can be nearer than G: the cell counts at G (``bounded``; a texture-less wall at 1.5 m
      counts at its base). Any other unknown cell is ``unresolved`` (NaN): it could be anything.
      It cannot exclude an overhang nearer than G.
    - Grids without evidence (no ``ground_clear_m``/``ground``, or no pose: old files, other
      producers): every unknown cell is unresolved, as before.
    - ``blind``: cells whose column cannot observe nearer than ``blind_near_m``
      (``columns["observable_m"]``, else the whole column of ``masks["blind"]``); their
      measurement stands for what lies beyond, and the caller decides how much of a region may be
      blind (the edge of the stereo view is like the edge of the field of view).
    """
    d = grid.distance.astype(np.float64)
    unknown = np.isnan(d)
    posed = math.isfinite(grid.camera_height_m) and math.isfinite(grid.camera_pitch_deg)
    if posed and not math.isfinite(grid.camera_roll_deg):
        grid = grid.replace(camera_roll_deg=0.0)
    out = d.copy()
    hole = grid.mask("hole")
    if posed:
        lo, hi = grid.height_span_m()
        with np.errstate(invalid="ignore"):
            outside = (hi < min_height_m) | (lo > head_height_m)
        out[np.isfinite(d) & outside & ~hole] = np.inf
    bounded = np.zeros(d.shape, bool)
    explained = bounded
    evidence = has_evidence(grid)
    if evidence and unknown.any():
        gc = grid.columns["ground_clear_m"].astype(np.float64)
        seen = np.flip(np.logical_or.accumulate(np.flip(grid.mask("ground"), axis=0), axis=0), axis=0)
        g = np.broadcast_to(gc[None, :], d.shape)
        ok = unknown & seen & np.isfinite(g)
        lo, hi = grid.height_span_m(np.where(ok, g, np.nan))
        with np.errstate(invalid="ignore"):
            clear = (hi < min_height_m) | (lo > head_height_m) | (g >= grid.max_range_m * 0.999)
        out[unknown & grid.mask("sky")] = np.inf
        out[ok & clear] = np.inf
        bounded = ok & ~clear & ~grid.mask("sky")
        out[bounded] = g[bounded]
        seen_near = np.where(np.isfinite(d), d, np.inf).min(axis=0)      # nearest measured obstacle per column
        explained = bounded & (seen_near[None, :] <= g * 1.1 + 0.1)
    obs = grid.columns.get("observable_m")
    if obs is not None:
        blind_cols = ~(np.asarray(obs, np.float64) <= blind_near_m)
        blind = grid.mask("blind") & blind_cols[None, :]
    else:
        blind = grid.mask("blind")
    return PathCells(distance=out, unresolved=np.isnan(out), bounded=bounded, explained=explained,
                     blind=blind, evidence=evidence)
