"""nearest: only the nearest obstacle, as a bleeper (after the single-nearest-obstacle devices).

One voice, and only for the nearest thing that stands in the walker's path:

- position -> pan: the voice sits at the nearest cell's azimuth;
- height -> pitch: the height above the ground of the nearest point (the centre of its cell's
  height span at its distance, from the grid's pose), from 0 m (lowest step) to ``head_height_m``
  (highest), on the tonal encoder's pitch ladder (``scale``, ``octave_low``..``octave_high``);
  without a pose, the cell's elevation across the view instead (bottom = lowest);
- distance -> bleep rate and loudness: ``rate_near_hz`` bleeps per second at ``min_distance_m``
  and nearer, slowing linearly to ``rate_far_hz`` at ``max_distance_m``; the level falls linearly
  in dB from ``level_near_db`` to ``level_far_db`` over the same span; silent beyond.

"What stands in the path" is judged as the belts judge it (obstacles whose height span overlaps
[``min_height_m``, ``head_height_m``], holes always; unknown cells counted at the ground seen clear
in front of them, never as free). Bleeps are timed by the frames' clock (see
``sonify.encoders._pulses``): the mean rate is exact, each onset within one frame of its time.
Events: ``no_depth`` when the unresolved fraction of the view reaches ``no_depth_fraction``;
``hole`` (its own earcon) when the grid flags a negative obstacle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sonify.cues import Cues, Voice
from sonify.encoders._haptic import Alert, judge_cells
from sonify.encoders._pulses import Bleeper, HoleAlert, ladder_pick, level_gain, rate_for
from sonify.encoders.base import Encoder
from sonify.encoders.tonal import NAMED_SCALES, TonalParams, pitch_ladder, check_ladder_and_law
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.params import param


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
                "no_depth": Alert("no_depth", p.no_depth_repeat_s)}

    def nearest(self, grid: DepthGrid) -> tuple[float, int, int] | None:
        """(distance m, row, col) of the nearest cell standing in the path, or None."""
        cells = judge_cells(grid, self.params.min_height_m, self.params.head_height_m, self.params.blind_near_m)
        d = np.where(np.isfinite(cells.distance), cells.distance, np.inf)
        k = int(np.argmin(d))
        if not math.isfinite(d.flat[k]):
            return None
        r, c = divmod(k, grid.cols)
        return float(d.flat[k]), r, c

    def pitch_hz(self, grid: DepthGrid, distance_m: float, row: int, col: int) -> float:
        """The ladder step for the height of the point at (row, col), ``distance_m`` deep."""
        p = self.params
        if math.isfinite(grid.camera_height_m) and math.isfinite(grid.camera_pitch_deg):
            g = grid if math.isfinite(grid.camera_roll_deg) else grid.replace(camera_roll_deg=0.0)
            lo, hi = g.height_span_m(distance_m)
            frac = 0.5 * (lo[row, col] + hi[row, col]) / p.head_height_m
        else:
            frac = 1.0 - (row + 0.5) / grid.rows
        return ladder_pick(self._ladder, frac)

    def encode(self, grid: DepthGrid, state: dict) -> Cues:
        p = self.params
        events: list = []
        found = self.nearest(grid)
        voices = []
        if found is None or found[0] > p.max_distance_m:
            state["bleep"].reset()
        else:
            z, r, c = found
            rate = rate_for(z, p.min_distance_m, p.max_distance_m, p.rate_near_hz, p.rate_far_hz)
            if state["bleep"].on(grid.t, rate, p.bleep_ms / 1000.0):
                gain = level_gain(z, p.min_distance_m, p.max_distance_m, p.level_near_db, p.level_far_db)
                voices.append(Voice("nearest", self.pitch_hz(grid, z, r, c), gain,
                                    float(grid.azimuths_deg()[c]), float(grid.elevations_deg()[r]), p.timbre))
        frac = float(np.mean(grid.unknown))
        state["no_depth"].update(frac >= p.no_depth_fraction, grid.t, {"unknown_fraction": round(frac, 3)}, events)
        state["hole"].update(grid, events)
        return Cues(grid.t, voices, None, events)
