"""LeChal navigational shoe: a shoe-height camera, obstacles in the walking corridor, one motor (or a pair).

After the LeChal shoe (docs/architecture.md, Reference behaviours): the camera sits on the shoe (~0.1 m up), looks
3-5 m ahead, and only obstacles taller than a threshold (15 cm) count. The height threshold is
applied twice. Per pixel, before the encoder, where the ground is known: the preset's
``[grid] min_height_m = 0.15`` (the scene's ground for scene input, the front end's ground plane
for stereo), so the grid already treats anything lower as ground. Per cell, here
(:func:`sonify.encoders._haptic.judge_cells`): a cell counts only when its height span above the
ground at its distance overlaps [``min_height_m``, ``head_height_m``], so a grid from another
producer that kept a 10 cm kerb still does not buzz for it (the grid's pose gives the heights).

The encoder looks at the walking corridor: cells whose lateral offset (depth × tan azimuth, at the
cell's edge nearest the axis) lies within ``corridor_half_width_m`` and nearer than
``max_distance_m`` (the detection range, 5 m). Nearer obstacles count too (``min_distance_m = 0``):
an obstacle does not become safe by being close; set ``min_distance_m = 3`` to reproduce the seed's
3-5 m band literally. The nearest one sets the duty through the preset's table. With
``motors = 2`` (a left/right pair, linear layout 0 = left) each motor takes its half of the corridor;
cells straddling the axis drive both.

Unknown is never free, but the grid's ground evidence clears what is seen to be nothing (sky,
ground seen clear beyond it): an unknown cell in front of which the ground is seen clear only to G
counts as an obstacle at G. When the corridor holds an unknown cell without evidence (on grids
without ground evidence: when its unknown fraction reaches ``unknown_fraction``) the motor(s)
pulse at ``unknown_pulse_hz`` with ``unknown_duty`` (unless a measured obstacle is nearer than
``unknown_distance_m``), and ``no_depth`` is raised when the whole grid is that unknown.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sonify.encoders._haptic import Alert, check_table, judge_cells, relax, table_duty
from sonify.encoders.base import Encoder
from sonify.cues import Cues, HapticFrame
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.params import param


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
    unknown_fraction: float = param(0.5, gt=0, max=1, doc="corridor this unknown: the unknown cue")
    unknown_distance_m: float = param(1.5, gt=0, max=100, doc="a measured obstacle nearer than this overrides it")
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
        return {"no_depth": Alert("no_depth", self.params.no_depth_repeat_s)}

    def encode(self, grid: DepthGrid, state: dict) -> Cues:
        p = self.params
        cols = grid.cols
        edges = (np.arange(cols + 1) / cols * 2.0 - 1.0) * np.tan(np.radians(grid.hfov_deg) / 2)
        lo, hi = edges[:-1], edges[1:]
        inner = np.where((lo < 0) & (hi > 0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))  # |tan az| nearest the axis
        cells = judge_cells(grid, p.min_height_m, p.head_height_m, p.blind_near_m)
        d = cells.distance
        unknown, blind = cells.unresolved, cells.blind
        with np.errstate(invalid="ignore"):
            in_corr = (d * inner[None, :] <= p.corridor_half_width_m) & (d < p.max_distance_m) & (d >= p.min_distance_m)
        sides = [np.ones(cols, bool)] if p.motors == 1 else [lo < 0, hi > 0]
        duty, pulse = [], []
        prev = state.get("duty") or [None] * len(sides)
        duty_of = lambda x: table_duty(x, p.distances_m, p.duties, p.curve)  # noqa: E731
        for k, side in enumerate(sides):
            hit = in_corr & side[None, :]
            near = float(np.min(d[hit])) if np.any(hit) else np.inf
            # unknown cells that could hide a corridor obstacle: those whose corridor reach is open
            reach = side & (inner * p.unknown_distance_m <= p.corridor_half_width_m)
            frac = float(unknown[:, reach].mean()) if np.any(reach) else 0.0
            blind_frac = float(blind[:, reach].mean()) if np.any(reach) else 0.0
            unseen = (frac > 0 if cells.evidence else frac >= p.unknown_fraction) or blind_frac >= p.unknown_fraction
            level = relax(prev[k], near, p.hysteresis_m, duty_of)
            if unseen and not near < p.unknown_distance_m:
                duty.append(max(p.unknown_duty, level))
                pulse.append(p.unknown_pulse_hz)
            else:
                duty.append(level)
                pulse.append(0.0)
        state["duty"] = list(duty)
        events: list = []
        frac = float(np.mean(cells.unresolved))
        state["no_depth"].update(frac >= p.no_depth_fraction, grid.t, {"unknown_fraction": round(frac, 3)}, events)
        haptic = HapticFrame(tuple(duty), tuple(pulse) if any(pulse) else None, "linear")
        return Cues(grid.t, (), haptic, events)
