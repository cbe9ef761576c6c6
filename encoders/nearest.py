"""nearest: only the nearest obstacle, as a bleeper (after the single-nearest-obstacle devices).

One voice, and only for the nearest thing that stands in the walker's way, decided on the
walkable-space model (:mod:`sonify.walkable`): the nearest point *by range* (straight-line distance
from the camera, not the optical-axis depth, which is the same all along a frontal wall) of the
footprints inside the walking corridor ``corridor_width_m`` wide straight ahead (obstacles whose
height span overlaps [``min_height_m``, ``head_height_m``], holes always, unknown by its three
meanings, remembered obstacles that left the view while approached):

- position -> pan: the voice sits at the nearest point's direction on the ground; while the
  nearest point stays on the same obstacle (a footprint within ``hold_m`` of the nearest range
  and of the last point's lateral position) the pan holds (no hopping along a barrier);
- height -> pitch: the height above the ground of that point (the centre of its height span, the
  top capped at ``head_height_m``), from 0 m (lowest step) to ``head_height_m`` (highest), on the
  tonal encoder's pitch ladder (``scale``, ``octave_low``..``octave_high``); without a pose, the
  cell's elevation across the view instead (bottom = lowest);
- distance -> bleep rate and loudness: ``rate_near_hz`` bleeps per second at ``min_distance_m``
  and nearer, slowing linearly to ``rate_far_hz`` at ``max_distance_m``; the level falls linearly
  in dB from ``level_near_db`` to ``level_far_db`` over the same span; silent beyond.

Bleeps are timed by the frames' clock (see ``sonify.encoders._pulses``): the mean rate is exact,
each onset within one frame of its time. Events: ``no_depth`` when the unresolved fraction of the
view reaches ``no_depth_fraction``; ``hole`` (its own earcon) when the grid flags a negative
obstacle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sonify.cues import Cues, Voice
from sonify.encoders._pulses import Bleeper, HoleAlert, ladder_pick, level_gain, rate_for
from sonify.encoders.base import Encoder
from sonify.encoders.tonal import NAMED_SCALES, TonalParams, pitch_ladder, check_ladder_and_law
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.params import param
from sonify.walkable import Alert, Body, Memory, walkable


@dataclass(frozen=True)
class NearestParams:
    min_distance_m: float = param(0.3, gt=0, max=100, doc="fastest and loudest at and nearer than this, m")
    max_distance_m: float = param(5.0, gt=0, max=100, doc="silent beyond this distance, m")
    rate_near_hz: float = param(6.0, gt=0, max=10, doc="bleeps per second at min_distance_m (at most half the frame rate is heard as separate bleeps)")
    rate_far_hz: float = param(1.0, gt=0, max=10, doc="bleeps per second at max_distance_m")
    bleep_ms: float = param(50.0, min=10, max=1000, doc="each bleep is held this long (at least one frame), ms")
    level_near_db: float = param(0.0, min=-60, max=0, doc="level at min_distance_m, dB re the reference level")
    level_far_db: float = param(-24.0, min=-90, max=0, doc="level at max_distance_m, dB re the reference level")
    scale: str = param("do-mi-sol", choices=tuple(NAMED_SCALES), doc="scale degrees of the height ladder")
    octave_low: int = param(3, min=1, max=9, doc="lowest octave of the height ladder (C4 = middle C)")
    octave_high: int = param(6, min=1, max=9, doc="highest octave of the height ladder")
    timbre: str = param("triangle", choices=("sine", "harmonic", "square", "triangle"), doc="the bleep's waveform")
    min_height_m: float = param(0.1, min=0, max=3, doc="obstacles reaching no higher than this above the ground are ignored, m")
    head_height_m: float = param(2.0, gt=0, max=5, doc="obstacles wholly above this pass overhead; the top of the pitch ladder, m")
    blind_near_m: float = param(1.0, gt=0, max=100, doc="a column that cannot observe this near counts as blind, m")
    no_depth_fraction: float = param(1.0, gt=0, max=1, doc="unresolved fraction of the view that raises no_depth")
    no_depth_repeat_s: float = param(2.0, min=0, max=60, doc="repeat no_depth while it lasts, s (0 = only on entering)")
    hole_repeat_s: float = param(2.0, gt=0, max=60, doc="repeat the hole event while a hole is seen, s")
    corridor_width_m: float = param(1.6, min=0.2, max=10,
                                    doc="the walking corridor straight ahead whose nearest point sounds, m wide")
    hold_m: float = param(0.15, min=0, max=2, doc="keep the pan on the same obstacle while it is within this of the nearest, m")
    memory_s: float = param(3.0, min=0, max=10,
                            doc="remember an obstacle that left the view while approached for at most this long, s")

    def validate(self) -> None:
        check_ladder_and_law(self)
        if self.rate_far_hz > self.rate_near_hz:
            raise ParameterError(f"rate_far_hz = {self.rate_far_hz} is not allowed: must be <= rate_near_hz = {self.rate_near_hz}")
        if self.head_height_m <= self.min_height_m:
            raise ParameterError(f"head_height_m = {self.head_height_m} is not allowed: must be > min_height_m = {self.min_height_m}")


class NearestEncoder(Encoder):
    name = "nearest"
    description = "Only the nearest obstacle: pan = direction, pitch = height, bleep rate and loudness = distance"
    Params = NearestParams

    def __init__(self, params: NearestParams | None = None) -> None:
        super().__init__(params)
        p = self.params
        self._ladder = pitch_ladder(TonalParams(scale=p.scale, octave_low=p.octave_low, octave_high=p.octave_high))

    def new_state(self) -> dict:
        p = self.params
        return {"bleep": Bleeper(), "hole": HoleAlert(p.hole_repeat_s),
                "no_depth": Alert("no_depth", p.no_depth_repeat_s), "memory": Memory(p.memory_s), "cache": {},
                "point": None}

    def nearest(self, grid: DepthGrid, state: dict | None = None) -> tuple[float, float, float, int] | None:
        """(range m, azimuth deg on the ground, height m or NaN, grid cell or -1) of the nearest
        point in the walking corridor, or None (see the module docstring)."""
        p = self.params
        body = Body(width_m=p.corridor_width_m, min_height_m=p.min_height_m, head_height_m=p.head_height_m,
                    blind_near_m=p.blind_near_m)
        space = walkable(grid, body, None if state is None else state["memory"],
                         None if state is None else state["cache"])
        fp = space.fp
        idx = space.in_corridor(0.0)
        if idx.size == 0:
            return None
        lo, hi, ahead = fp.lat_lo[idx], fp.lat_hi[idx], fp.ahead[idx]
        lat = np.clip(0.0, lo, hi)                                  # each segment's point nearest the axis
        h = grid.camera_height_m
        top = np.minimum(fp.h_hi[idx], p.head_height_m)
        with np.errstate(invalid="ignore"):
            dh = np.where(np.isfinite(fp.h_lo[idx]) & np.isfinite(h), np.clip(h, fp.h_lo[idx], top) - h, 0.0)
        rng = np.sqrt(lat ** 2 + np.maximum(ahead, 0.0) ** 2 + dh ** 2)
        k = int(np.argmin(rng))
        prev = None if state is None else state.get("point")
        if prev is not None:  # the same obstacle still nearest: keep the point nearest the last one
            same = (rng <= rng[k] + p.hold_m) & (np.abs(np.clip(prev, lo, hi) - prev) <= p.hold_m)
            if same.any():
                cand = np.flatnonzero(same)
                k = int(cand[np.argmin(np.abs(np.clip(prev, lo[cand], hi[cand]) - prev))])
                lat = lat.copy()
                lat[k] = float(np.clip(prev, lo[k], hi[k]))
        if state is not None:
            state["point"] = float(lat[k])
        height = 0.5 * (fp.h_lo[idx][k] + top[k])
        return float(rng[k]), math.degrees(math.atan2(lat[k], max(ahead[k], 1e-6))), float(height), int(fp.cell[idx][k])

    def pitch_hz(self, grid: DepthGrid, height_m: float, cell: int) -> float:
        """The ladder step for a point ``height_m`` above the ground (or, without a pose, for its
        cell's row across the view)."""
        p = self.params
        if math.isfinite(height_m):
            frac = height_m / p.head_height_m
        else:
            row = cell // grid.cols if cell >= 0 else grid.rows // 2
            frac = 1.0 - (row + 0.5) / grid.rows
        return ladder_pick(self._ladder, frac)

    def encode(self, grid: DepthGrid, state: dict) -> Cues:
        p = self.params
        events: list = []
        found = self.nearest(grid, state)
        voices = []
        if found is None or found[0] > p.max_distance_m:
            state["bleep"].reset()
            state["point"] = None
        else:
            z, az, height, cell = found
            rate = rate_for(z, p.min_distance_m, p.max_distance_m, p.rate_near_hz, p.rate_far_hz)
            if state["bleep"].on(grid.t, rate, p.bleep_ms / 1000.0):
                gain = level_gain(z, p.min_distance_m, p.max_distance_m, p.level_near_db, p.level_far_db)
                el = float(grid.elevations_deg()[cell // grid.cols]) if cell >= 0 else 0.0
                voices.append(Voice("nearest", self.pitch_hz(grid, height, cell), gain, max(-90.0, min(90.0, az)),
                                    el, p.timbre))
        frac = float(np.mean(grid.unknown))
        state["no_depth"].update(frac >= p.no_depth_fraction, grid.t, {"unknown_fraction": round(frac, 3)}, events)
        state["hole"].update(grid, events)
        return Cues(grid.t, voices, None, events)
