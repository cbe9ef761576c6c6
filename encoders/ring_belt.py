"""Ring belt (feelSpace / Sound of Vision style): N motors around the waist, one per azimuth sector.

Motor numbering (docs/architecture.md): 0 straight ahead, numbers growing clockwise seen from above (to the
right); motor k is centred on azimuth k·360/N and covers ±180/N around it. Each grid column goes to
the sector holding its centre ray; motors behind the camera's field of view simply stay off.

Decided on the walkable-space model (:mod:`sonify.walkable`): per sector, the nearest footprint
whose azimuth span on the ground overlaps the sector (obstacles whose height span overlaps
[``min_height_m``, ``head_height_m``], holes always, remembered obstacles that left the view while
approached; of the grid cells only the rows of ``rows``) sets the motor's intensity through the
preset's curve (``distances_m`` / ``duties``, ``steps`` or ``linear``); only the ``max_on``
nearest sectors vibrate (ties: the motor already on, then the lower number). A motor's intensity
becomes more urgent at once but relaxes only ``hysteresis_m`` past a curve step (no flicker on an
edge). ``mode = "pulse"`` keeps the duty at ``pulse_duty`` and encodes distance as pulse rate
instead (the curve's value 1 -> ``pulse_max_hz``, towards 0 -> ``pulse_min_hz``; beyond the curve:
off).

Distance is ``range`` (straight-line distance to the footprint's nearest point: what "how far in
that direction" means on a belt) or ``depth`` (how far ahead it is on the ground).

Unknown is never free, and keeps the model's three meanings: sky, out of view and the stereo
view's blind edge are nothing there (an open street is silent; no motor buzzes for the edge of
the view); unknown with the ground seen clear only to G is an obstacle at G; unknown without any
evidence is an obstacle where it could first stand unseen, and no farther than
``unknown_distance_m``. A motor whose nearest footprint is unknown pulses at ``unknown_pulse_hz``
(0 = steady) so it feels different from a measured one. When the fraction of the grid that is
unknown without evidence reaches ``no_depth_fraction`` the Event ``no_depth`` is raised (after a
short hold, then every ``no_depth_repeat_s``), as the tonal encoder does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sonify.encoders._haptic import check_table, relax_array, table_duty
from sonify.encoders.base import Encoder
from sonify.cues import Cues, HapticFrame
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.params import param
from sonify.walkable import UNKNOWN, UNSEEN, Alert, Body, Memory, walkable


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
    unknown_distance_m: float = param(1.5, gt=0, max=100,
                                      doc="an unknown without any evidence counts no farther than this, m")
    unknown_pulse_hz: float = param(2.0, min=0, max=16, doc="unknown sectors pulse at this rate (0 = steady)")
    hysteresis_m: float = param(0.1, min=0, max=5, doc="a motor's intensity relaxes only this far past a curve step")
    no_depth_fraction: float = param(1.0, gt=0, max=1, doc="unknown fraction of the grid that raises no_depth")
    no_depth_repeat_s: float = param(2.0, min=0, max=60, doc="repeat no_depth while it lasts (0 = only on entering)")
    memory_s: float = param(3.0, min=0, max=10,
                            doc="remember an obstacle that left the view while approached for at most this long, s")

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
        p = self.params
        return {"on": set(), "no_depth": Alert("no_depth", p.no_depth_repeat_s), "memory": Memory(p.memory_s),
                "cache": {}}

    def sectors(self, grid: DepthGrid, state: dict) -> tuple[np.ndarray, np.ndarray, float]:
        """(nearest distance m per motor, whether that nearest is unknown, unresolved fraction of
        the grid) from the walkable-space model."""
        p = self.params
        body = Body(width_m=0.6, min_height_m=p.min_height_m, head_height_m=p.head_height_m,
                    blind_near_m=p.blind_near_m, unknown_near_m=p.unknown_distance_m)
        fp = walkable(grid, body, state["memory"], state["cache"]).fp
        rows = grid.rows
        r0 = int(round(p.rows[0] * rows))
        r1 = max(int(round(p.rows[1] * rows)), r0 + 1)
        row = np.where(fp.cell >= 0, fp.cell // grid.cols, r0)
        keep = (row >= r0) & (row < r1) & (fp.ahead > 0)
        unresolved = float(np.count_nonzero(keep & (fp.kind == UNKNOWN) & (fp.cell >= 0))) / grid.distance.size
        lo, hi, ahead, kind = fp.lat_lo[keep], fp.lat_hi[keep], fp.ahead[keep], fp.kind[keep]
        if p.distance == "range":
            lat = np.clip(0.0, lo, hi)
            h = grid.camera_height_m
            with np.errstate(invalid="ignore"):
                dh = np.where(np.isfinite(fp.h_lo[keep]) & np.isfinite(h),
                              np.clip(h, fp.h_lo[keep], np.minimum(fp.h_hi[keep], p.head_height_m)) - h, 0.0)
            dist = np.sqrt(lat ** 2 + ahead ** 2 + dh ** 2)
        else:
            dist = ahead
        az_lo, az_hi = np.degrees(np.arctan2(lo, ahead)), np.degrees(np.arctan2(hi, ahead))
        width = 360.0 / p.motors
        centre = np.arange(p.motors) * width
        centre = np.where(centre > 180.0, centre - 360.0, centre)[:, None]
        over = (az_hi[None, :] >= centre - width / 2) & (az_lo[None, :] < centre + width / 2)
        if p.motors == 1:
            over = np.ones((1, dist.size), bool)
        d = np.where(over, dist[None, :], np.inf)
        k = np.argmin(d, axis=1) if dist.size else np.zeros(p.motors, np.int64)
        near = d[np.arange(p.motors), k] if dist.size else np.full(p.motors, np.inf)
        unknown = np.isfinite(near) & np.isin(kind[k], (UNSEEN, UNKNOWN)) if dist.size else np.zeros(p.motors, bool)
        return near, unknown, unresolved

    def encode(self, grid: DepthGrid, state: dict) -> Cues:
        p = self.params
        near, is_unknown, frac = self.sectors(grid, state)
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
        state["no_depth"].update(frac >= p.no_depth_fraction, grid.t, {"unknown_fraction": round(frac, 3)}, events)
        haptic = HapticFrame(tuple(duty), tuple(pulse) if np.any(pulse > 0) else None, "ring")
        return Cues(grid.t, (), haptic, events)
