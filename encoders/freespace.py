"""freespace: the best navigable direction, as a beacon (after Sound of Vision's best free space).

Decided on the walkable-space model (:mod:`sonify.walkable`): for every heading across the view
(``heading_step_deg`` apart), how far a corridor ``min_width_m`` wide (0.9 m, a standard door) is
free along it (judged ``edge_tolerance_m`` narrower: an opening's edges are known to about half a
grid cell, and the 5 cm keeps a 1.0 m door offered and a 0.8 m one not) (obstacles whose height span overlaps [``min_height_m``, ``head_height_m``], holes
always, unknown by its three meanings, remembered obstacles too) and no farther than its centre
ray sees the ground clear. A corridor that is free is an opening whose lateral clearance,
measured *across the heading on the ground*, is at least ``min_width_m`` all along it: a 0.7 m
gap or a 45 cm slot never is, whatever lies beyond it (not the 3-D distance between two edge
points, which a jamb beside a far view makes metres wide).

Slices: each heading's free distance is taken as the depth it gains straight ahead (times the
cosine of the heading, so that a frontal wall is one depth across the view; free to the end of
range stays the range), compared in steps of ``depth_step_m`` so that jitter does not split
slices. A run of adjacent headings all free to at least ``min_depth_m`` is a way forward; within
it, the deepest headings are where it leads (a wall 3 m ahead with a door in it: the door), and
each run of them is a candidate *free slice*. Of these, the one nearest straight ahead wins
(Sound of Vision: "closest to the camera heading direction"), the deeper on a tie. Its ``width_m``
is the widest corridor (0.1 m steps from the judged width) free to its depth along the aim, plus
``edge_tolerance_m``.

Beacon: one voice (``beacon_hz``, ``timbre``, at ``beacon_db``) at the slice's aim: the middle of
its headings when they span at most 2·``aim_inset_deg`` (a door: its centre), else the heading in
it nearest straight ahead but at least ``aim_inset_deg`` inside its edges (passing a pole, the
corridor's half width plus that inset from it). It bleeps; its repetition rate tells the slice's
depth: ``rate_near_hz`` for a slice only ``min_depth_m`` deep, slowing linearly to ``rate_far_hz``
at ``far_m``. Silence means clear: when straight ahead itself is free at least ``clear_ahead_m``
(4 m, about 3 s of walking) the beacon is silent. No free slice -> ``no_free_path`` (three short 1 kHz
beeps), after a short hold, repeated every ``no_free_path_repeat_s`` while it lasts. Holes in the
way also raise ``hole`` (its own earcon).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sonify.cues import Cues, Voice
from sonify.encoders._pulses import Bleeper, HoleAlert, rate_for
from sonify.encoders.base import Encoder
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.params import param
from sonify.walkable import Alert, Body, Memory, Space, walkable
from sonify.walkable.space import corridor_hits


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
    heading_step_deg: float = param(0.5, min=0.25, max=10, doc="headings across the view are judged this far apart, degrees")
    edge_tolerance_m: float = param(0.05, min=0, max=0.5,
                                    doc="an opening's edges are known to about half a grid cell: the corridor judged is "
                                        "min_width_m less this, m")
    aim_inset_deg: float = param(4.0, min=0, max=20, doc="the beacon aims at least this far inside a slice's edges, degrees")
    clear_ahead_m: float = param(4.0, gt=0, max=100,
                                 doc="straight ahead itself free this far (about 3 s of walking): the way is clear, "
                                     "the beacon is silent, m")
    memory_s: float = param(3.0, min=0, max=10,
                            doc="remember an obstacle that left the view while approached for at most this long, s")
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
    """A free slice: headings ``first``..``last`` (indices into the heading fan), free to
    ``depth_m``, a corridor ``width_m`` wide fitting along the aim; ``azimuth_deg`` the beacon's
    direction on the ground (negative = left)."""

    first: int
    last: int
    depth_m: float
    width_m: float
    azimuth_deg: float

    def as_json(self) -> dict:
        return {"headings": [self.first, self.last], "depth_m": round(self.depth_m, 2),
                "width_m": round(self.width_m, 2), "azimuth_deg": round(self.azimuth_deg, 1)}


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of each run of True in ``mask``."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return [(int(s), int(e) - 1) for s, e in zip(edges[::2], edges[1::2])]


class FreeSpaceEncoder(Encoder):
    name = "freespace"
    description = "Best free space: a beacon toward the free slice >= 0.9 m wide nearest ahead, bleep rate = its depth"
    Params = FreeSpaceParams

    def new_state(self) -> dict:
        p = self.params
        return {"bleep": Bleeper(), "hole": HoleAlert(p.hole_repeat_s),
                "no_free_path": Alert("no_free_path", p.no_free_path_repeat_s), "slice": None,
                "memory": Memory(p.memory_s), "cache": {}}

    def space(self, grid: DepthGrid, state: dict | None = None) -> Space:
        """The walkable space of ``grid`` (with the stream's memory when ``state`` is given)."""
        p = self.params
        body = Body(width_m=max(0.1, p.min_width_m - p.edge_tolerance_m), min_height_m=p.min_height_m, head_height_m=p.head_height_m,
                    blind_near_m=p.blind_near_m)
        return walkable(grid, body, None if state is None else state["memory"],
                        None if state is None else state["cache"])

    def slices(self, grid: DepthGrid, state: dict | None = None) -> list[FreeSlice]:
        """The candidate slices (the deepest free ones), left to right."""
        p = self.params
        space = self.space(grid, state)
        hd = space.headings(p.heading_step_deg)
        f, _ = space.free_many(hd)
        # how far each heading takes the walker ahead (a frontal wall is one depth); free to the end of range stays so
        f = np.where(f >= space.max_range_m - 1e-6, space.max_range_m, f * np.cos(np.radians(hd)))
        if state is not None:  # how far straight ahead itself is free (the silence rule)
            state["straight_m"] = float(f[hd.size // 2])
        fq = np.floor(f / p.depth_step_m + 1e-9) * p.depth_step_m
        out: list[FreeSlice] = []
        for a, b in _runs(fq >= p.min_depth_m - 1e-9):
            top = fq[a:b + 1].max()
            for s, e in _runs(fq[a:b + 1] >= top - 1e-9):
                lo, hi = float(hd[a + s]), float(hd[a + e])
                if hi - lo <= 2 * p.aim_inset_deg:
                    az = 0.5 * (lo + hi)
                else:
                    az = min(max(0.0, lo + p.aim_inset_deg), hi - p.aim_inset_deg)
                depth = float(f[a + s:a + e + 1].min())
                out.append(FreeSlice(a + s, a + e, depth, self._width(space, az, depth) + p.edge_tolerance_m, az))
        return sorted(out, key=lambda s: s.first)

    def _width(self, space: Space, az: float, depth: float) -> float:
        """The widest corridor (0.1 m steps from the judged width, up to 5 m) free to ``depth`` along ``az``."""
        width = space.body.width_m
        widths = width + 0.1 * np.arange(0, int(max(0.0, 5.0 - width) / 0.1 + 1e-9) + 1)
        if len(space.fp) == 0:
            return float(widths[-1])
        a = corridor_hits(space.fp, az, widths).min(axis=1)
        reach = float(space.heading_reach([az])[0])
        ok = np.minimum(np.minimum(a, reach), space.max_range_m)
        ok = np.where(ok >= space.max_range_m - 1e-6, space.max_range_m, ok * math.cos(math.radians(az))) >= depth - 1e-6
        bad = np.flatnonzero(~ok)
        return float(widths[bad[0] - 1]) if bad.size and bad[0] > 0 else float(widths[0] if bad.size else widths[-1])

    def best(self, grid: DepthGrid, state: dict | None = None) -> FreeSlice | None:
        """The free slice nearest straight ahead, or None."""
        found = self.slices(grid, state)
        return min(found, key=lambda s: (abs(s.azimuth_deg), -s.depth_m)) if found else None

    def encode(self, grid: DepthGrid, state: dict) -> Cues:
        p = self.params
        events: list = []
        best = self.best(grid, state)
        state["slice"] = best
        voices = []
        clear_ahead = state.get("straight_m", 0.0) >= p.clear_ahead_m - 1e-9
        if best is None or clear_ahead:  # silence: no way, or the way is straight on and clear
            state["bleep"].reset()
        else:
            rate = rate_for(best.depth_m, p.min_depth_m, p.far_m, p.rate_near_hz, p.rate_far_hz)
            if state["bleep"].on(grid.t, rate, p.bleep_ms / 1000.0):
                voices.append(Voice("beacon", p.beacon_hz, 10.0 ** (p.beacon_db / 20.0),
                                    max(-90.0, min(90.0, best.azimuth_deg)), 0.0, p.timbre))
        state["no_free_path"].update(best is None, grid.t, {}, events)
        state["hole"].update(grid, events)
        return Cues(grid.t, voices, None, events)
