"""LeChal navigational shoe: a shoe-height camera, obstacles in the walking corridor, one motor (or a pair).

After the LeChal shoe (docs/architecture.md, Reference behaviours): the camera sits on the shoe (~0.1 m up), looks
3-5 m ahead, and only obstacles taller than a threshold (15 cm) count. The height threshold is
applied twice. Per pixel, before the encoder, where the ground is known: the preset's
``[grid] min_height_m = 0.15`` (the scene's ground for scene input, the front end's ground plane
for stereo), so the grid already treats anything lower as ground. Per cell, here
(the walkable-space model's footprints): a cell counts only when its height span above the
ground at its distance overlaps [``min_height_m``, ``head_height_m``], so a grid from another
producer that kept a 10 cm kerb still does not buzz for it (the grid's pose gives the heights).

The encoder looks at the walking corridor on the walkable-space model (:mod:`sonify.walkable`):
footprints whose lateral span on the ground overlaps ±``corridor_half_width_m`` straight ahead and
that lie nearer than ``max_distance_m`` ahead (the detection range, 5 m). Nearer obstacles count
too (``min_distance_m = 0``): an obstacle does not become safe by being close; set
``min_distance_m = 3`` to reproduce the seed's 3-5 m band literally. The nearest one sets the duty
through the preset's table. With ``motors = 2`` (a left/right pair, linear layout 0 = left) each
motor takes its half of the corridor; footprints straddling the axis drive both. Obstacles that
left the view while being approached are remembered until passed.

Unknown is never free and keeps the model's three meanings: sky, out of view and the stereo
view's blind edge are nothing there (an open floor is silent); unknown with the ground seen clear
only to G is an obstacle at G; unknown without any evidence is an obstacle where it could first
stand unseen, no farther than ``unknown_distance_m``. When the nearest thing in a motor's half is
such an unknown (unless a measured obstacle is nearer than ``unknown_distance_m``) the motor
pulses at ``unknown_pulse_hz`` with at least ``unknown_duty``; ``no_depth`` is raised when the
whole grid is that unknown.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sonify.encoders._haptic import check_table, relax, table_duty
from sonify.encoders.base import Encoder
from sonify.cues import Cues, HapticFrame
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.params import param
from sonify.walkable import UNKNOWN, UNSEEN, Alert, Body, Memory, walkable


@dataclass(frozen=True)
class LeChalParams:
    motors: int = param(1, choices=(1, 2), doc="one motor, or a left/right pair")
    max_distance_m: float = param(5.0, gt=0, max=100, doc="detection range: obstacles nearer than this count")
    min_distance_m: float = param(0.0, min=0, max=100,
                                  doc="ignore obstacles nearer than this (seed: 3-5 m look-ahead; 0 = nearer ones count, safe)")
    corridor_half_width_m: float = param(0.4, gt=0, max=10, doc="half width of the walking corridor")
    distances_m: tuple[float, ...] = param((1.0, 3.0, 5.0), gt=0, max=100, doc="intensity table: distances")
    duties: tuple[float, ...] = param((1.0, 0.6, 0.3), min=0, max=1, doc="intensity table: duty per band")
    curve: str = param("steps", choices=("steps", "linear"), doc="steps (<= each distance) or linear interpolation")
    unknown_distance_m: float = param(1.5, gt=0, max=100,
                                      doc="an unknown without evidence counts no farther than this; a measured "
                                          "obstacle nearer than this overrides the unknown cue, m")
    unknown_duty: float = param(0.6, gt=0, max=1, doc="duty of the unknown cue")
    unknown_pulse_hz: float = param(2.0, min=0, max=16, doc="pulse rate of the unknown cue (0 = steady)")
    hysteresis_m: float = param(0.1, min=0, max=5, doc="intensity relaxes only this far past a table step")
    min_height_m: float = param(0.15, min=0, max=3,
                                doc="only obstacles reaching this height above the ground count, m (seed: 15 cm)")
    head_height_m: float = param(2.0, gt=0, max=5, doc="obstacles wholly higher than this (m) pass overhead")
    blind_near_m: float = param(1.0, gt=0, max=100,
                                doc="a cell whose column cannot observe this near (m) counts as blind")
    no_depth_fraction: float = param(1.0, gt=0, max=1, doc="unknown fraction of the whole grid that raises no_depth")
    no_depth_repeat_s: float = param(2.0, min=0, max=60, doc="repeat no_depth while it lasts, s (0 = only on entering)")
    memory_s: float = param(3.0, min=0, max=10,
                            doc="remember an obstacle that left the view while approached for at most this long, s")

    def validate(self) -> None:
        check_table(self.distances_m, self.duties)
        if self.head_height_m <= self.min_height_m:
            raise ParameterError(f"head_height_m = {self.head_height_m} is not allowed: must be > min_height_m = "
                                 f"{self.min_height_m}")
        if self.min_distance_m >= self.max_distance_m:
            raise ParameterError(f"min_distance_m = {self.min_distance_m} is not allowed: must be < max_distance_m = {self.max_distance_m}")
        if self.distances_m[-1] > self.max_distance_m:
            raise ParameterError(f"distances_m = {list(self.distances_m)} is not allowed: must end at or before "
                                 f"max_distance_m = {self.max_distance_m}")


class LeChalEncoder(Encoder):
    name = "lechal"
    description = "LeChal shoe: nearest obstacle taller than the grid's min height in the walking corridor -> vibration"
    Params = LeChalParams

    def new_state(self) -> dict:
        p = self.params
        return {"no_depth": Alert("no_depth", p.no_depth_repeat_s), "memory": Memory(p.memory_s), "cache": {}}

    def encode(self, grid: DepthGrid, state: dict) -> Cues:
        p = self.params
        w = p.corridor_half_width_m
        body = Body(width_m=2 * w, min_height_m=p.min_height_m, head_height_m=p.head_height_m,
                    blind_near_m=p.blind_near_m, unknown_near_m=p.unknown_distance_m)
        fp = walkable(grid, body, state["memory"], state["cache"]).fp
        with np.errstate(invalid="ignore"):
            ahead = fp.ahead
            in_range = (ahead > 0) & (ahead < p.max_distance_m) & (ahead >= p.min_distance_m)
        halves = [(-w, w)] if p.motors == 1 else [(-w, 0.0), (0.0, w)]
        unknown = np.isin(fp.kind, (UNSEEN, UNKNOWN))
        duty, pulse = [], []
        prev = state.get("duty") or [None] * len(halves)
        duty_of = lambda x: table_duty(x, p.distances_m, p.duties, p.curve)  # noqa: E731
        for k, (a, b) in enumerate(halves):
            hit = in_range & (fp.lat_hi >= a) & (fp.lat_lo <= b)
            measured = hit & ~unknown
            near = float(ahead[measured].min()) if measured.any() else np.inf
            unseen = hit & unknown
            near_unknown = float(ahead[unseen].min()) if unseen.any() else np.inf
            level = relax(prev[k], min(near, near_unknown), p.hysteresis_m, duty_of)
            if near_unknown < near and not near < p.unknown_distance_m:
                duty.append(max(p.unknown_duty, level))
                pulse.append(p.unknown_pulse_hz)
            else:
                duty.append(level)
                pulse.append(0.0)
        state["duty"] = list(duty)
        events: list = []
        frac = float(np.mean(np.isnan(grid.distance) & ~grid.mask("sky")))
        state["no_depth"].update(frac >= p.no_depth_fraction, grid.t, {"unknown_fraction": round(frac, 3)}, events)
        haptic = HapticFrame(tuple(duty), tuple(pulse) if any(pulse) else None, "linear")
        return Cues(grid.t, (), haptic, events)
