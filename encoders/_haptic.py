"""Helpers shared by the belt encoders (varde-belt, ring-belt, lechal): distance -> duty tables,
intensity hysteresis, repeating alerts and grid regions given as fractions.

Private to the encoders package; imports only the leaves.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from sonify.cues import Event
from sonify.errors import ParameterError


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


class Alert:
    """A condition that raises an Event on entering it and every ``repeat_s`` while it lasts."""

    def __init__(self, name: str, repeat_s: float) -> None:
        self.name, self.repeat_s = name, repeat_s
        self.active = False
        self.last_t: float | None = None

    def update(self, active: bool, t: float, data: dict, events: list) -> None:
        if active:
            if (not self.active or self.last_t is None
                    or (self.repeat_s > 0 and t - self.last_t >= self.repeat_s - 1e-9)):
                events.append(Event(self.name, t, data))
                self.last_t = t
        else:
            self.last_t = None
        self.active = active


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
