"""The Varde obstacle-avoidance belt: left / centre / right path regions and a head-height band.

After the Varde belt (docs/architecture.md, Reference behaviours), with the seed's grey-level thresholds stated
in metres: every frame, each region gets one distance, a statistic over what stands in the walker's
path there (:func:`sonify.encoders._haptic.judge_cells`: obstacles whose height span above the
ground overlaps [``min_height_m``, ``head_height_m``], at their distance). ``nearest`` (the
default) is the nearest such cell, so a pole or a narrow obstacle in a region is never outvoted;
``mode`` is the seed's statistic (the most common of its grey levels), which a narrow obstacle
loses to the ground around it; ``p90`` is the nearest 10 %. The freest region (the farthest
distance) decides where to go:

- left -> the left half of the motors, centre -> no vibration, right -> the right half;
- the intensity follows the distance of the obstacle in the current (centre) path, from the
  preset's table (seed: <= 1.7 m 100 %, 1.7-3.7 m 75 %, 3.7-5.7 m 25 %, beyond 0 %);
- every region nearer than ``no_free_path_m`` (2.6 m) -> every motor at ``no_free_path_duty`` and
  the Event ``no_free_path`` (an audio alert);
- a measured obstacle in the head band nearer than ``head_alert_m`` (3.0 m) -> ``head_height``.

Unknown is never free. A region is free where the ground is seen clear through it: an unknown cell
is cleared only by the grid's ground evidence (sky, or ground seen clear beyond it); with ground seen
clear only to G in front of it, it counts as an obstacle at G (a texture-less wall at 1.5 m blocks
at 1.5 m, so the belt steers round it); an unknown cell without evidence blocks its region (0 m).
Cells whose column cannot observe nearer than ``blind_near_m`` (the stereo view's left edge) are
like the edge of the field of view: a region more than ``unknown_block_fraction`` blind is blocked.
Grids without ground evidence (older files, other producers) keep the earlier rule: a region more
than ``unknown_block_fraction`` unknown is blocked. ``head_unknown`` (a distinct, softer alert,
off with ``head_unknown_alerts = false``) is raised only when something unknown could be at head
height within ``head_alert_m``: an unresolved cell in the head band, or one whose ground is seen
clear only to less than ``head_alert_m`` and ends there at nothing measured -- never for sky, nor
for the sky above an obstacle that is seen.

Hysteresis: the side changes only when another region is freer by ``switch_margin_m`` (or at once,
to any freer region, when the current one is nearer than ``no_free_path_m``); intensity
and alerts become *more* urgent at once but relax only after the distance has moved
``distance_hysteresis_m`` past the threshold. Alerts fire on entering the condition and every
``alert_repeat_s`` while it lasts.

Regions are [row_top, row_bottom, col_left, col_right] fractions of the grid (any grid size);
they may not overlap one another nor fall outside 0..1. Distances are the grid's depth along the
optical axis, as the seed's disparity measures them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sonify.encoders._haptic import (Alert, PathCells, check_region, check_table, judge_cells, region_slices,
                                     regions_overlap, relax, table_duty)
from sonify.encoders.base import Encoder
from sonify.cues import Cues, HapticFrame
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.params import param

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
                           doc="per-region distance: nearest path obstacle, mode of the seed's grey levels "
                               "(the seed's), or p90 = nearest 10 %")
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
        return {"choice": "centre", "duty": None, "nfp": Alert("no_free_path", self.params.alert_repeat_s),
                "head": Alert("head_height", self.params.alert_repeat_s),
                "head_unknown": Alert("head_unknown", self.params.alert_repeat_s)}

    def _slices(self, shape):
        cached = getattr(self, "_cache", None)
        if cached is None or cached[0] != shape:
            p = self.params
            sl = {n: region_slices(f"{n}_region", getattr(p, f"{n}_region"), shape)
                  for n in ("head",) + PATHS}
            self._cache = (shape, sl)
        return self._cache[1]

    def encode(self, grid: DepthGrid, state: dict) -> Cues:
        p = self.params
        sl = self._slices(grid.shape)
        cells = judge_cells(grid, p.min_height_m, p.head_height_m, p.blind_near_m)
        dist, unk = {}, {}
        for n in PATHS:
            dist[n], unk[n] = region_distance(cells.distance[sl[n]], p, evidence=cells.evidence,
                                              blind=cells.blind[sl[n]])
        dist["head"], head_unknown, unk["head"] = head_band(cells, sl["head"], p)
        h = p.distance_hysteresis_m
        events: list = []

        # the freest region, with a switching margin (centre wins ties, then the current side)
        cur = state["choice"]
        order = sorted(PATHS, key=lambda n: (-dist[n], n != "centre", n != cur, PATHS.index(n)))
        best = order[0]
        # (no margin when the current region is itself blocked: never stay on a blocked path)
        if best != cur and not (dist[best] > dist[cur] + p.switch_margin_m
                                or (dist[cur] < p.no_free_path_m and dist[best] > dist[cur])):
            best = cur
        state["choice"] = best

        # no free path: enter when every region is nearer than the threshold; leave past the margin
        was = state["nfp"].active
        limit = p.no_free_path_m + (h if was else 0.0)
        nfp = all(dist[n] < limit for n in PATHS)
        state["nfp"].update(nfp, grid.t, {n + "_m": _json_m(dist[n]) for n in PATHS}
                            | {"unknown": [n for n in PATHS if dist[n] == 0.0 and unk[n] > 0]}, events)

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


def _r(region) -> list:
    return [round(v, 4) for v in region]


def _json_m(d: float):
    return None if math.isinf(d) else round(float(d), 3)
