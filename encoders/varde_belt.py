"""The Varde obstacle-avoidance belt: left / centre / right path regions and a head-height band.

After the Varde belt (docs/architecture.md, Reference behaviours), with the seed's grey-level thresholds stated
in metres. The seed's three image regions were its stand-in for where to walk; here they are three
headings judged on the walkable-space model (:mod:`sonify.walkable`) by the corridor the walker's
body needs (``body_width_m``, obstacles whose height span overlaps [``min_height_m``,
``head_height_m``]):

- **straight**: the corridor straight ahead; its free distance is "the obstacle in the path";
- **left** / **right**: the freest lane parallel to it whose centre line lies ``side_lanes_m``
  (0.6-1.2 m) to that side, "veer left/right round it", each limited by how far it is seen clear
  (a lane hidden behind a wall is not free).

The freest heading decides where to go: left -> the left half of the motors, straight -> none,
right -> the right half; free distances beyond the table's last one (5.7 m, where the belt says
nothing) count as equally free. Ties and near-ties (within ``switch_margin_m``) keep the current
heading, then prefer straight, and otherwise go *away* from the nearer obstacle (the one that ends the
straight corridor: a pole on the left sends the walker right). The intensity follows the straight
corridor's free distance, from the preset's table (seed: <= 1.7 m 100 %, 1.7-3.7 m 75 %,
3.7-5.7 m 25 %, beyond 0 %). Every heading nearer than ``no_free_path_m`` (2.6 m) -> every motor
at ``no_free_path_duty`` and the Event ``no_free_path`` (an audio alert). An obstacle in the
straight corridor reaching into [``head_band_m``, ``head_height_m``] nearer than ``head_alert_m``
(3.0 m) -> ``head_height``, also from memory once it has left the top of the view, until it is
passed; an unknown there (nothing measured, ground seen clear only to it) -> ``head_unknown``.
Alerts fire after a short hold, repeat every ``alert_repeat_s`` while they last and re-arm only
after a clear spell (:class:`sonify.walkable.Alert`).

Unknown is never free; its three meanings (sky or out of view: free; ground seen clear only to G:
blocks at G; no evidence: blocks) and hidden cells (a modifier's ``masks["hidden"]``: unknown) are
the model's. ``statistic = "mode"`` (the seed's: the most common grey level of each image region)
and ``"p90"`` (nearest 10 %) keep the seed's image regions instead of corridors: the seed
reproduced, one ``--set`` away. Intensity and alerts become *more* urgent at once but relax only
after the distance has moved ``distance_hysteresis_m`` past the threshold.

Regions are [row_top, row_bottom, col_left, col_right] fractions of the grid (any grid size);
they may not overlap one another nor fall outside 0..1. Distances are the grid's depth along the
optical axis, as the seed's disparity measures them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sonify.encoders._haptic import (PathCells, check_region, check_table, judge_cells, region_slices,
                                     regions_overlap, relax, table_duty)
from sonify.encoders.base import Encoder
from sonify.cues import Cues, HapticFrame
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.params import param
from sonify.walkable import OBSTACLE, REMEMBERED, UNKNOWN, UNSEEN, Alert, Body, Memory, walkable

_T = 1.0 / 3.0
PATHS = ("left", "centre", "right")


@dataclass(frozen=True)
class VardeBeltParams:
    motors: int = param(4, min=2, max=16, doc="motors in a row, left to right; the left half means 'go left'")
    head_region: tuple[float, ...] = param((0.0, 0.25, _T, 2 * _T), min=0, max=1, length=4,
                                           doc="head-height band [row_top, row_bottom, col_left, col_right], grid fractions")
    left_region: tuple[float, ...] = param((0.25, 1.0, 0.0, _T), min=0, max=1, length=4, doc="left path region")
    centre_region: tuple[float, ...] = param((0.25, 1.0, _T, 2 * _T), min=0, max=1, length=4,
                                             doc="centre (current) path region")
    right_region: tuple[float, ...] = param((0.25, 1.0, 2 * _T, 1.0), min=0, max=1, length=4, doc="right path region")
    statistic: str = param("nearest", choices=("nearest", "mode", "p90"),
                           doc="nearest = headings judged by corridors on the walkable-space model; mode (the seed's "
                               "grey-level mode) or p90 (nearest 10 %) = the seed's image regions")
    body_width_m: float = param(0.6, min=0.2, max=3, doc="width of the corridor the walker's body needs, m")
    side_lanes_m: tuple[float, ...] = param((0.6, 1.2), min=0, max=5, length=2,
                                            doc="left/right: lanes whose centre lies this far to the side, [nearest, "
                                                "farthest], m")
    head_band_m: float = param(1.3, min=0, max=5, doc="an obstacle reaching above this height (m) is at head height")
    memory_s: float = param(3.0, min=0, max=10,
                            doc="remember an obstacle that left the view while approached for at most this long, s")
    alert_hold_s: float = param(0.1, min=0, max=5, doc="an alert fires once its condition has held this long, s")
    alert_rearm_s: float = param(0.5, min=0, max=10, doc="an alert re-arms after its condition was clear this long, s")
    min_height_m: float = param(0.15, min=0, max=3,
                                doc="lowest height above the ground that stands in the path, m (cells wholly lower are ground)")
    head_height_m: float = param(2.0, gt=0, max=5,
                                 doc="highest height above the ground that stands in the path, m (the head plus a margin)")
    blind_near_m: float = param(1.5, gt=0, max=100,
                                doc="a cell whose column cannot observe this near (m) counts as blind")
    mode_near_m: float = param(1.7, gt=0, max=100, doc="mode: grey 255 at and nearer than this (seed 1.7 m)")
    mode_far_m: float = param(7.0, gt=0, max=1000, doc="mode: grey 0 at and beyond this, and free (seed 7 m)")
    mode_levels: int = param(256, min=2, max=4096, doc="mode: grey levels between far and near (seed 256)")
    distances_m: tuple[float, ...] = param((1.7, 3.7, 5.7), gt=0, max=100,
                                           doc="intensity table: upper distance of each band")
    duties: tuple[float, ...] = param((1.0, 0.75, 0.25), min=0, max=1, doc="intensity table: duty of each band")
    no_free_path_m: float = param(2.6, gt=0, max=100, doc="every region nearer than this: no free path")
    no_free_path_duty: float = param(1.0, min=0, max=1, doc="duty of every motor when there is no free path")
    head_alert_m: float = param(3.0, gt=0, max=100, doc="head band nearer than this: head_height alert")
    unknown_block_fraction: float = param(0.3, min=0, lt=1,
                                          doc="a region more blind than this (or, on grids without ground evidence, "
                                              "more unknown) counts as blocked")
    head_unknown_alerts: bool = param(True, doc="an unknown head band raises head_unknown")
    switch_margin_m: float = param(0.3, min=0, max=10, doc="another region must be this much freer to switch")
    distance_hysteresis_m: float = param(0.15, min=0, max=5, doc="relax intensity/alerts only this far past a threshold")
    alert_repeat_s: float = param(2.0, min=0, max=60, doc="repeat an alert while it lasts (0 = only on entering)")

    def validate(self) -> None:
        if self.motors % 2:
            raise ParameterError(f"motors = {self.motors} is not allowed: must be even (a left half and a right half)")
        regions = {n: getattr(self, n) for n in ("head_region", "left_region", "centre_region", "right_region")}
        for n, r in regions.items():
            check_region(n, r)
        names = list(regions)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                if regions_overlap(regions[a], regions[b]):
                    raise ParameterError(f"{a} = {_r(regions[a])} overlaps {b} = {_r(regions[b])}: "
                                         "regions must not overlap")
        check_table(self.distances_m, self.duties)
        if self.head_height_m <= self.min_height_m:
            raise ParameterError(f"head_height_m = {self.head_height_m} is not allowed: must be > min_height_m = "
                                 f"{self.min_height_m}")
        if self.side_lanes_m[1] < self.side_lanes_m[0]:
            raise ParameterError(f"side_lanes_m = {list(self.side_lanes_m)} is not allowed: needs nearest <= farthest")
        if not self.min_height_m < self.head_band_m < self.head_height_m:
            raise ParameterError(f"head_band_m = {self.head_band_m} is not allowed: must lie between min_height_m = "
                                 f"{self.min_height_m} and head_height_m = {self.head_height_m}")
        if self.mode_far_m <= self.mode_near_m:
            raise ParameterError(f"mode_far_m = {self.mode_far_m} is not allowed: must be > mode_near_m = {self.mode_near_m}")


def region_distance(cells: np.ndarray, p: VardeBeltParams, *, evidence: bool = False,
                    blind: np.ndarray | None = None) -> tuple[float, float]:
    """(distance in m, unknown fraction) of one region's judged cells (:class:`PathCells`
    ``distance``: NaN = unresolved unknown); +inf = free, 0 = blocked by what cannot be seen."""
    d = cells.reshape(-1)
    unknown = np.isnan(d)
    frac = float(unknown.mean())
    if (evidence and frac > 0) or frac > p.unknown_block_fraction or frac == 1.0:
        return 0.0, frac
    if blind is not None and float(blind.mean()) > p.unknown_block_fraction:
        return 0.0, max(frac, float(blind.mean()))
    d = d[~unknown]
    if p.statistic == "nearest":
        return float(d.min()), frac
    if p.statistic == "p90":
        # the nearest 10 % of the known cells (the 90th-percentile disparity, docs/architecture.md): a sort, no nanpercentile
        k = int(math.ceil(0.1 * d.size)) - 1
        return float(np.partition(d, k)[k]), frac
    inv_near, inv_far = 1.0 / p.mode_near_m, 1.0 / p.mode_far_m
    top = p.mode_levels - 1
    with np.errstate(divide="ignore"):
        inv = 1.0 / d.astype(np.float64)  # free (+inf) -> 0 -> grey 0
    grey = np.rint((inv - inv_far) / (inv_near - inv_far) * top).clip(0, top).astype(np.int64)
    counts = np.bincount(grey, minlength=top + 1)
    g = int(top - np.argmax(counts[::-1]))  # ties: the nearer (higher) grey level
    if g == 0:
        return math.inf, frac
    return 1.0 / (inv_far + g / top * (inv_near - inv_far)), frac


def head_band(cells: PathCells, sl, p: VardeBeltParams) -> tuple[float, bool, float]:
    """(measured obstacle distance m, whether something unknown could be at head height within
    ``head_alert_m``, unknown fraction) of the head band. Without ground evidence: the earlier rule
    (more than ``unknown_block_fraction`` unknown -> unknown, distance 0)."""
    d, bounded = cells.distance[sl], cells.bounded[sl]
    if not cells.evidence:
        dist, frac = region_distance(d, p)
        return dist, dist == 0.0 and frac > 0, frac
    unresolved = np.isnan(d)
    dist, _ = region_distance(np.where(bounded | unresolved, np.inf, d), p)
    # something unknown could stand at head height within the alert distance: an unknown cell without
    # evidence, or one whose clear ground ends nearer than head_alert_m at something unseen (a blank
    # wall); not the sky above a measured obstacle
    could = bool(unresolved.any() or np.any(bounded & ~cells.explained[sl] & (d < p.head_alert_m)))
    return dist, could, float((unresolved | bounded).mean())


class VardeBeltEncoder(Encoder):
    name = "varde-belt"
    description = ("Varde belt: the freest of left/centre/right paths -> left or right motors, intensity by the "
                   "path obstacle's distance; no-free-path and head-height alerts")
    Params = VardeBeltParams
    event_names = {"head_unknown": "the head-height band has no depth where something could stand within the "
                                   "alert distance: it may hide an obstacle at head height"}

    def new_state(self) -> dict:
        p = self.params

        def alert(name):
            return Alert(name, p.alert_repeat_s, p.alert_hold_s, p.alert_rearm_s)

        return {"choice": "centre", "duty": None, "nfp": alert("no_free_path"), "head": alert("head_height"),
                "head_unknown": alert("head_unknown"), "memory": Memory(p.memory_s), "cache": {}}

    def _slices(self, shape):
        cached = getattr(self, "_cache", None)
        if cached is None or cached[0] != shape:
            p = self.params
            sl = {n: region_slices(f"{n}_region", getattr(p, f"{n}_region"), shape)
                  for n in ("head",) + PATHS}
            self._cache = (shape, sl)
        return self._cache[1]

    def _body(self) -> Body:
        p = self.params
        return Body(width_m=p.body_width_m, min_height_m=p.min_height_m, head_height_m=p.head_height_m,
                    blind_near_m=p.blind_near_m)

    def headings(self, grid: DepthGrid, state: dict) -> tuple[dict, dict, float | None, bool]:
        """(free distance m per heading, unknown flag per heading, lateral m of the obstacle that
        ends the straight corridor or None, whether something unknown could be at head height)
        from the walkable-space model (see the module docstring)."""
        p = self.params
        space = walkable(grid, self._body(), state["memory"], state["cache"])
        fp = space.fp
        side = np.round(np.arange(p.side_lanes_m[0], p.side_lanes_m[1] + 1e-9, 0.1), 3)
        free, who = space.lanes_free(np.concatenate([[0.0], -side, side]))
        n = side.size
        dist = {"centre": float(free[0]), "left": float(free[1:1 + n].max()), "right": float(free[1 + n:].max())}
        unk = {"centre": who[0] >= 0 and fp.kind[who[0]] in (UNSEEN, UNKNOWN),
               "left": bool(np.all([w >= 0 and fp.kind[w] in (UNSEEN, UNKNOWN) for w in who[1:1 + n]])),
               "right": bool(np.all([w >= 0 and fp.kind[w] in (UNSEEN, UNKNOWN) for w in who[1 + n:]]))}
        lateral = float(fp.lateral[who[0]]) if who[0] >= 0 else None
        # the head band of the straight corridor
        inside = space.in_corridor(0.0, reach_m=p.head_alert_m + p.distance_hysteresis_m)
        with np.errstate(invalid="ignore"):
            band = inside[~(fp.h_hi[inside] < p.head_band_m)]
        seen = band[np.isin(fp.kind[band], (OBSTACLE, REMEMBERED))]
        dist["head"] = float(fp.ahead[seen].min()) if seen.size else math.inf
        unseen = band[np.isin(fp.kind[band], (UNSEEN, UNKNOWN))]
        # unknown above a measured obstacle at the same distance is explained by it (the sky above a
        # box: the clear ground ends at the box's base); anything else unknown could hang there
        solid = inside[np.isin(fp.kind[inside], (OBSTACLE, REMEMBERED, UNSEEN))]
        solid = solid[fp.kind[solid] != UNSEEN]
        first = float(fp.ahead[solid].min()) if solid.size else math.inf
        near = float(fp.ahead[unseen].min()) if unseen.size else math.inf
        could = bool(near < p.head_alert_m and near < first - 0.3)
        return dist, unk, lateral, could

    def encode(self, grid: DepthGrid, state: dict) -> Cues:
        p = self.params
        h = p.distance_hysteresis_m
        events: list = []
        if p.statistic == "nearest":
            dist, unknown, lateral, head_unknown = self.headings(grid, state)
            unk = {n: 1.0 if unknown[n] else 0.0 for n in PATHS}
            unk["head"] = 1.0 if head_unknown else 0.0
        else:  # the seed's image regions
            sl = self._slices(grid.shape)
            cells = judge_cells(grid, p.min_height_m, p.head_height_m, p.blind_near_m)
            dist, unk = {}, {}
            for n in PATHS:
                dist[n], unk[n] = region_distance(cells.distance[sl[n]], p, evidence=cells.evidence,
                                                  blind=cells.blind[sl[n]])
            dist["head"], head_unknown, unk["head"] = head_band(cells, sl["head"], p)
            lateral = None

        cap = p.distances_m[-1] if p.statistic == "nearest" else math.inf  # the seed's regions: uncapped
        best = choose({n: min(dist[n], cap) for n in PATHS}, state["choice"], lateral, p.switch_margin_m,
                      p.no_free_path_m)
        state["choice"] = best

        # no free path: enter when every heading is nearer than the threshold; leave past the margin
        was = state["nfp"].active
        limit = p.no_free_path_m + (h if was else 0.0)
        nfp = all(dist[n] < limit for n in PATHS)
        state["nfp"].update(nfp, grid.t, {n + "_m": _json_m(dist[n]) for n in PATHS}
                            | {"unknown": [n for n in PATHS if dist[n] < limit and unk[n] > 0]}, events)

        # head height: a measured obstacle, or (distinct alert) something unknown that could be there
        limit = p.head_alert_m + (h if state["head"].active else 0.0)
        state["head"].update(0.0 < dist["head"] < limit, grid.t,
                             {"distance_m": _json_m(dist["head"])}, events)
        state["head_unknown"].update(head_unknown and p.head_unknown_alerts, grid.t,
                                     {"unknown_fraction": round(unk["head"], 3)}, events)

        duty = np.zeros(p.motors)
        half = p.motors // 2
        if nfp:
            duty[:] = p.no_free_path_duty
            state["duty"] = None
        else:
            level = relax(state["duty"], dist["centre"], h,
                          lambda d: table_duty(d, p.distances_m, p.duties))
            state["duty"] = level
            if best == "left":
                duty[:half] = level
            elif best == "right":
                duty[half:] = level
        state["distances"] = dict(dist)
        return Cues(grid.t, (), HapticFrame(tuple(duty), None, "linear"), events)


def choose(dist: dict, current: str, lateral: float | None, margin_m: float, blocked_m: float) -> str:
    """The heading to take (``left``, ``centre`` or ``right``) from each heading's free distance
    (m): every heading within ``margin_m`` of the freest is a candidate; the current one is kept
    while it is a candidate, then straight ahead, then the side away from the obstacle that ends
    the straight corridor (``lateral`` m, negative = on the left; None: the freer side, then the
    current side, then right). A heading nearer than ``blocked_m`` is never kept for a tie."""
    top = max(dist[n] for n in PATHS)
    cands = [n for n in PATHS if dist[n] >= top - margin_m and (dist[n] >= blocked_m or dist[n] >= top)]
    if current in cands:
        return current
    if "centre" in cands:
        return "centre"
    if len(cands) == 1:
        return cands[0]
    if lateral is not None and abs(lateral) > 1e-6:
        return "right" if lateral < 0 else "left"
    if dist["left"] != dist["right"]:
        return "left" if dist["left"] > dist["right"] else "right"
    return current if current in cands else "right"


def _r(region) -> list:
    return [round(v, 4) for v in region]


def _json_m(d: float):
    return None if math.isinf(d) else round(float(d), 3)
