"""Ring belt (feelSpace / Sound of Vision style): N motors around the waist, one per azimuth sector.

Motor numbering (docs/architecture.md): 0 straight ahead, numbers growing clockwise seen from above (to the
right); motor k is centred on azimuth k·360/N and covers ±180/N around it. Each grid column goes to
the sector holding its centre ray; motors behind the camera's field of view simply stay off.

Per sector, the nearest obstacle (over the rows of ``rows``) sets the motor's intensity through the
preset's curve (``distances_m`` / ``duties``, ``steps`` or ``linear``); only the ``max_on`` nearest
sectors vibrate (ties: the motor already on, then the lower number). A motor's intensity becomes
more urgent at once but relaxes only ``hysteresis_m`` past a curve step (no flicker on an edge). ``mode = "pulse"`` keeps the
duty at ``pulse_duty`` and encodes distance as pulse rate instead (the curve's value 1 ->
``pulse_max_hz``, towards 0 -> ``pulse_min_hz``; beyond the curve: off).

Distance is ``range`` (along the cell's centre ray: what "how far in that direction" means on a belt)
or ``depth`` (the grid's value, along the optical axis; never larger than the range).

Only what stands in the walker's path counts (:func:`sonify.encoders._haptic.judge_cells`): an
obstacle whose cell's height span above the ground overlaps [``min_height_m``, ``head_height_m``]
(a sign overhead or a patch lower than a kerb does not), at its distance.

Unknown is never free, but the grid's ground evidence clears what is seen to be nothing (sky,
ground seen clear beyond it), so an open street is silent. An unknown cell in front of which the
ground is seen clear only to G counts as an obstacle at G and pulses at ``unknown_pulse_hz``
(0 = steady) so it feels different from a measured one. A sector holding an unknown cell without
evidence (or, on grids without ground evidence, whose unknown fraction reaches
``unknown_fraction``; or blind columns, :func:`judge_cells`, reaching it) is treated as an obstacle
at ``unknown_distance_m`` (unless a nearer one is measured there) and pulses too. When the fraction
of the whole grid that is unknown without evidence reaches ``no_depth_fraction`` the Event
``no_depth`` is raised (on entering and every ``no_depth_repeat_s``), as the tonal encoder does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sonify.encoders._haptic import Alert, check_table, judge_cells, relax_array, table_duty
from sonify.encoders.base import Encoder
from sonify.cues import Cues, HapticFrame
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.params import param


@dataclass(frozen=True)
class RingBeltParams:
    motors: int = param(8, min=1, max=64, doc="motors around the waist (feelSpace naviBelt: 16)")
    max_on: int = param(3, min=1, max=64, doc="at most this many motors on at once, nearest first")
    distances_m: tuple[float, ...] = param((1.0, 2.0, 3.0, 4.0), gt=0, max=100, doc="intensity curve: distances")
    duties: tuple[float, ...] = param((1.0, 0.75, 0.5, 0.25), min=0, max=1, doc="intensity curve: duty at each distance")
    curve: str = param("steps", choices=("steps", "linear"), doc="steps (<= each distance) or linear interpolation")
    mode: str = param("intensity", choices=("intensity", "pulse"), doc="distance as intensity, or as pulse rate")
    pulse_duty: float = param(1.0, gt=0, max=1, doc="pulse mode: duty while a pulse is on")
    pulse_max_hz: float = param(8.0, gt=0, max=16, doc="pulse mode: rate at curve value 1 (<= 16 Hz: pulses >= 30 ms)")
    pulse_min_hz: float = param(1.0, gt=0, max=16, doc="pulse mode: rate as the curve value tends to 0")
    distance: str = param("range", choices=("range", "depth"), doc="range along the ray, or depth along the axis")
    rows: tuple[float, ...] = param((0.0, 1.0), min=0, max=1, length=2, doc="row band [top, bottom] as grid fractions")
    min_height_m: float = param(0.15, min=0, max=3,
                                doc="lowest height above the ground that stands in the path, m (cells wholly lower are ground)")
    head_height_m: float = param(2.0, gt=0, max=5,
                                 doc="highest height above the ground that stands in the path, m (the head plus a margin)")
    blind_near_m: float = param(1.5, gt=0, max=100,
                                doc="a cell whose column cannot observe this near (m) counts as blind")
    unknown_fraction: float = param(0.5, gt=0, max=1, doc="a sector this unknown counts as an obstacle")
    unknown_distance_m: float = param(1.5, gt=0, max=100, doc="where an unknown sector's obstacle is assumed")
    unknown_pulse_hz: float = param(2.0, min=0, max=16, doc="unknown sectors pulse at this rate (0 = steady)")
    hysteresis_m: float = param(0.1, min=0, max=5, doc="a motor's intensity relaxes only this far past a curve step")
    no_depth_fraction: float = param(1.0, gt=0, max=1, doc="unknown fraction of the grid that raises no_depth")
    no_depth_repeat_s: float = param(2.0, min=0, max=60, doc="repeat no_depth while it lasts (0 = only on entering)")

    def validate(self) -> None:
        if self.max_on > self.motors:
            raise ParameterError(f"max_on = {self.max_on} is not allowed: must be <= motors = {self.motors}")
        check_table(self.distances_m, self.duties)
        if self.rows[1] <= self.rows[0]:
            raise ParameterError(f"rows = {list(self.rows)} is not allowed: needs top < bottom")
        if self.head_height_m <= self.min_height_m:
            raise ParameterError(f"head_height_m = {self.head_height_m} is not allowed: must be > min_height_m = "
                                 f"{self.min_height_m}")
        if self.pulse_min_hz > self.pulse_max_hz:
            raise ParameterError(f"pulse_min_hz = {self.pulse_min_hz} is not allowed: must be <= pulse_max_hz = {self.pulse_max_hz}")


def sector_of_azimuth(azimuth_deg, motors: int) -> np.ndarray:
    """Ring motor index whose sector holds each azimuth (degrees, negative = left)."""
    width = 360.0 / motors
    return (np.floor(np.asarray(azimuth_deg, dtype=np.float64) / width + 0.5).astype(np.int64)) % motors


class RingBeltEncoder(Encoder):
    name = "ring-belt"
    description = "Ring belt: N motors around the waist, nearest obstacle per azimuth sector, at most M on"
    Params = RingBeltParams

    def new_state(self) -> dict:
        return {"on": set(), "no_depth": Alert("no_depth", self.params.no_depth_repeat_s)}

    def _layout(self, grid: DepthGrid):
        key = (grid.shape, grid.hfov_deg, grid.vfov_deg)
        cached = getattr(self, "_cache", None)
        if cached is None or cached[0] != key:
            p = self.params
            rows, cols = grid.shape
            r0 = int(round(p.rows[0] * rows))
            r1 = max(int(round(p.rows[1] * rows)), r0 + 1)
            sector = sector_of_azimuth(grid.azimuths_deg(), p.motors)
            tx = np.tan(np.radians(grid.azimuths_deg()))
            ty = np.tan(np.radians(grid.elevations_deg()[r0:r1]))
            scale = np.sqrt(1.0 + tx[None, :] ** 2 + ty[:, None] ** 2)  # depth -> range along the centre ray
            # one-hot (cols, motors) for per-sector reductions
            onehot = np.zeros((cols, p.motors), dtype=bool)
            onehot[np.arange(cols), sector] = True
            self._cache = (key, slice(r0, r1), scale, onehot)
        return self._cache[1:]

    def encode(self, grid: DepthGrid, state: dict) -> Cues:
        p = self.params
        rsl, scale, onehot = self._layout(grid)
        cells = judge_cells(grid, p.min_height_m, p.head_height_m, p.blind_near_m)
        d = cells.distance[rsl]
        if p.distance == "range":
            d = d * scale
        unknown = np.isnan(d)
        bounded = cells.bounded[rsl]
        nrows = d.shape[0]

        def per_motor_min(x):       # nearest per column, then per motor
            return np.where(onehot, x.min(axis=0)[:, None], np.inf).min(axis=0)

        def per_motor_frac(m):
            cnt = onehot.sum(axis=0) * nrows
            return np.where(cnt > 0, (onehot * m.sum(axis=0)[:, None]).sum(axis=0) / np.maximum(cnt, 1), 0.0)

        measured = per_motor_min(np.where(unknown | bounded, np.inf, d))
        bound = per_motor_min(np.where(bounded, d, np.inf))
        near = np.minimum(measured, bound)
        cells_per = onehot.sum(axis=0) * nrows
        unk_frac = per_motor_frac(unknown)
        blind_frac = per_motor_frac(cells.blind[rsl])
        unseen = (unk_frac > 0) if cells.evidence else (unk_frac >= p.unknown_fraction)
        is_unknown = (cells_per > 0) & (unseen | (blind_frac >= p.unknown_fraction)) & ~(near < p.unknown_distance_m)
        near = np.where(is_unknown, p.unknown_distance_m, near)
        is_unknown |= (bound < measured) & np.isfinite(bound)

        prev = state.get("value")
        duty_of = lambda x: table_duty(x, p.distances_m, p.duties, p.curve)  # noqa: E731
        value = relax_array(prev, near, p.hysteresis_m, duty_of)
        state["value"] = value
        prev_on = state["on"]
        ranked = sorted((i for i in range(p.motors) if value[i] > 0),
                        key=lambda i: (near[i], i not in prev_on, i))
        on = ranked[: p.max_on]
        duty = np.zeros(p.motors)
        pulse = np.zeros(p.motors)
        for i in on:
            if p.mode == "pulse":
                duty[i] = p.pulse_duty
                pulse[i] = p.pulse_min_hz + (p.pulse_max_hz - p.pulse_min_hz) * value[i]
            else:
                duty[i] = value[i]
            if is_unknown[i] and p.unknown_pulse_hz > 0:
                pulse[i] = p.unknown_pulse_hz
        state["on"] = set(on)
        state["nearest_m"] = near

        events: list = []
        frac = float(np.mean(cells.unresolved))
        state["no_depth"].update(frac >= p.no_depth_fraction, grid.t, {"unknown_fraction": round(frac, 3)}, events)
        haptic = HapticFrame(tuple(duty), tuple(pulse) if np.any(pulse > 0) else None, "ring")
        return Cues(grid.t, (), haptic, events)
