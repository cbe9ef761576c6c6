"""freespace: the best navigable direction, as a beacon (after Sound of Vision's best free space).

From the grid's ground evidence, each column's *free depth* F (m, depth Z like the grid's
distances): how far the walker could go in that column's direction. It ends at the nearest thing
standing in the path (obstacles whose height span overlaps [``min_height_m``, ``head_height_m``],
hanging ones included; holes, the negative obstacles, always), and, on grids with ground evidence,
where the ground stops being seen clear (``columns["ground_clear_m"]``): free space is bounded by
visible ground. Unknown is never free: a column with an unresolved or blind cell, or (with
evidence) no ground seen, has F = 0. F is capped at the grid's range.

Radial slices: a run of adjacent columns all free to depth D (F >= D; F is compared in steps of
``depth_step_m`` so that ground-clear jitter does not split slices) is a *free slice* at D when
D >= ``min_depth_m`` and its opening is at least ``min_width_m`` wide (0.9 m, a standard door).
The opening is measured between the obstacles that bound the run on each side, where they stand:
the centre of the neighbouring column's ray at that column's free depth (a cell edge lies
anywhere in its cell, so the centre is its unbiased estimate, within half a cell), the Euclidean
distance between the two points in the camera's horizontal plane. At the edge of the view (or
beside an unknown column) the bound is the view edge's ray (or that column's ray) at the other
side's depth. Slices nest: a slice free to 3 m (up to a wall) holds the slice through a door in
the wall, free further. A slice that leads on into a deeper free slice is not a destination: the
candidates are the deepest free slices (free slices holding no free slice). Of these, the one
nearest straight ahead wins (Sound of Vision: "closest to the camera heading direction").

Beacon: one voice (``beacon_hz``, ``timbre``, at ``beacon_db``) placed at the chosen slice's
direction: straight ahead when a ``min_width_m`` passage around it fits in the opening, else the
direction within the opening nearest straight ahead that leaves half ``min_width_m`` to each
bound (the opening's centre when it is barely wide enough). It bleeps; its repetition rate tells
the slice's depth: ``rate_near_hz`` for a slice only ``min_depth_m`` deep, slowing linearly to
``rate_far_hz`` at ``far_m`` and beyond (a slow beacon = a long way free). No free slice ->
``no_free_path`` (three short 1 kHz beeps), on entering the condition and every
``no_free_path_repeat_s`` while it lasts. Holes also raise ``hole`` (its own earcon).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sonify.cues import Cues, Voice
from sonify.encoders._haptic import Alert, has_evidence, judge_cells
from sonify.encoders._pulses import Bleeper, HoleAlert, rate_for
from sonify.encoders.base import Encoder
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.params import param


@dataclass(frozen=True)
class FreeSpaceParams:
    min_width_m: float = param(0.9, gt=0, max=10, doc="narrowest opening that counts as free (0.9 m = a standard door), m")
    min_depth_m: float = param(1.0, gt=0, max=100, doc="a slice must be free at least this deep, m")
    depth_step_m: float = param(0.25, gt=0, max=5, doc="free depths are compared in steps of this, m")
    far_m: float = param(8.0, gt=0, max=100, doc="free this deep or deeper: the slowest beacon, m")
    rate_near_hz: float = param(6.0, gt=0, max=10, doc="beacon bleeps per second for a slice min_depth_m deep")
    rate_far_hz: float = param(1.0, gt=0, max=10, doc="beacon bleeps per second for a slice far_m deep")
    bleep_ms: float = param(80.0, min=10, max=1000, doc="each beacon bleep is held this long (at least one frame), ms")
    beacon_hz: float = param(880.0, min=100, max=8000, doc="pitch of the beacon, Hz")
    beacon_db: float = param(-10.0, min=-60, max=0, doc="level of the beacon, dB re the reference level")
    timbre: str = param("harmonic", choices=("sine", "harmonic", "square", "triangle"), doc="the beacon's waveform")
    min_height_m: float = param(0.1, min=0, max=3, doc="obstacles reaching no higher than this above the ground are stepped over, m")
    head_height_m: float = param(2.0, gt=0, max=5, doc="obstacles wholly above this pass overhead, m")
    blind_near_m: float = param(1.0, gt=0, max=100, doc="a column that cannot observe this near counts as blind, m")
    no_free_path_repeat_s: float = param(3.0, min=0, max=60, doc="repeat no_free_path while it lasts, s (0 = only on entering)")
    hole_repeat_s: float = param(2.0, gt=0, max=60, doc="repeat the hole event while a hole is seen, s")

    def validate(self) -> None:
        if self.far_m <= self.min_depth_m:
            raise ParameterError(f"far_m = {self.far_m} is not allowed: must be > min_depth_m = {self.min_depth_m}")
        if self.rate_far_hz > self.rate_near_hz:
            raise ParameterError(f"rate_far_hz = {self.rate_far_hz} is not allowed: must be <= rate_near_hz = {self.rate_near_hz}")
        if self.head_height_m <= self.min_height_m:
            raise ParameterError(f"head_height_m = {self.head_height_m} is not allowed: must be > min_height_m = {self.min_height_m}")


@dataclass(frozen=True)
class FreeSlice:
    """A free radial slice: columns ``first``..``last``, free to ``depth_m``, an opening
    ``width_m`` wide; ``azimuth_deg`` the beacon's direction (negative = left)."""

    first: int
    last: int
    depth_m: float
    width_m: float
    azimuth_deg: float

    def as_json(self) -> dict:
        return {"columns": [self.first, self.last], "depth_m": round(self.depth_m, 2),
                "width_m": round(self.width_m, 2), "azimuth_deg": round(self.azimuth_deg, 1)}


def free_depths(grid: DepthGrid, min_height_m: float, head_height_m: float, blind_near_m: float) -> np.ndarray:
    """Each column's free depth F (m, float64, 0 = not free at all; see the module docstring)."""
    cells = judge_cells(grid, min_height_m, head_height_m, blind_near_m)
    d = np.where(np.isfinite(cells.distance), cells.distance, np.inf)
    f = np.minimum(d.min(axis=0), grid.max_range_m)
    if has_evidence(grid):
        g = grid.columns["ground_clear_m"].astype(np.float64)
        f = np.minimum(f, np.nan_to_num(g, nan=0.0))
    f[(cells.unresolved | cells.blind).any(axis=0)] = 0.0
    return f


class FreeSpaceEncoder(Encoder):
    name = "freespace"
    description = "Best free space: a beacon toward the free slice >= 0.9 m wide nearest ahead, bleep rate = its depth"
    Params = FreeSpaceParams

    def new_state(self) -> dict:
        p = self.params
        return {"bleep": Bleeper(), "hole": HoleAlert(p.hole_repeat_s),
                "no_free_path": Alert("no_free_path", p.no_free_path_repeat_s), "slice": None}

    def slices(self, grid: DepthGrid) -> list[FreeSlice]:
        """The candidate slices (the deepest free ones), left to right."""
        p = self.params
        f = free_depths(grid, p.min_height_m, p.head_height_m, p.blind_near_m)
        fq = np.floor(f / p.depth_step_m + 1e-9) * p.depth_step_m
        cols = grid.cols
        tan_e = np.linspace(-1.0, 1.0, cols + 1) * math.tan(math.radians(grid.hfov_deg) / 2)
        tan_c = 0.5 * (tan_e[:-1] + tan_e[1:])
        out: list[FreeSlice] = []

        def bound(col: int, edge: float) -> tuple[float | None, float]:
            """(depth or None, tangent) of the bound beside a run: column ``col``'s centre ray at
            its free depth, or (unknown column, view edge) the ray of tangent ``edge``."""
            if 0 <= col < cols:
                return (float(f[col]) if f[col] > 0 else None), float(tan_c[col])
            return None, edge

        def visit(a: int, b: int) -> bool:
            depth_q = float(fq[a:b + 1].min())
            found = False
            inner = fq[a:b + 1] > depth_q
            if inner.any():
                edges = np.flatnonzero(np.diff(np.r_[0, inner.astype(np.int8), 0]))
                for s, e in zip(edges[::2], edges[1::2]):
                    found |= visit(a + int(s), a + int(e) - 1)
            if found or depth_q < p.min_depth_m - 1e-9:
                return found
            depth = float(f[a:b + 1].min())
            zl, tl = bound(a - 1, float(tan_e[a]))
            zr, tr = bound(b + 1, float(tan_e[b + 1]))
            zl = zl if zl is not None else (zr if zr is not None else depth)
            zr = zr if zr is not None else zl
            width = math.hypot(zr * tr - zl * tl, zr - zl)
            if width < p.min_width_m:
                return False
            az_l, az_r = math.degrees(math.atan(tl)), math.degrees(math.atan(tr))
            lo = az_l + math.degrees(math.atan2(0.5 * p.min_width_m, math.hypot(zl * tl, zl)))
            hi = az_r - math.degrees(math.atan2(0.5 * p.min_width_m, math.hypot(zr * tr, zr)))
            az = min(max(0.0, lo), hi) if lo <= hi else math.degrees(math.atan(
                0.5 * (zl * tl + zr * tr) / (0.5 * (zl + zr))))
            out.append(FreeSlice(a, b, depth, width, az))
            return True

        visit(0, cols - 1)
        return sorted(out, key=lambda s: s.first)

    def best(self, grid: DepthGrid) -> FreeSlice | None:
        """The free slice nearest straight ahead, or None."""
        found = self.slices(grid)
        return min(found, key=lambda s: (abs(s.azimuth_deg), -s.depth_m)) if found else None

    def encode(self, grid: DepthGrid, state: dict) -> Cues:
        p = self.params
        events: list = []
        best = self.best(grid)
        state["slice"] = best
        voices = []
        if best is None:
            state["bleep"].reset()
        else:
            rate = rate_for(best.depth_m, p.min_depth_m, p.far_m, p.rate_near_hz, p.rate_far_hz)
            if state["bleep"].on(grid.t, rate, p.bleep_ms / 1000.0):
                voices.append(Voice("beacon", p.beacon_hz, 10.0 ** (p.beacon_db / 20.0),
                                    max(-90.0, min(90.0, best.azimuth_deg)), 0.0, p.timbre))
        state["no_free_path"].update(best is None, grid.t, {}, events)
        state["hole"].update(grid, events)
        return Cues(grid.t, voices, None, events)
