"""Helpers shared by the nearest, freespace, scan and objects encoders: bleeps timed by the frames'
clock, the hole alert, and a pitch from a height.

Private to the encoders package; imports only the leaves and the tonal encoder's ladder.

Bleeps: an encoder describes voices per frame, so a bleep is a voice present in the frames that
start within ``on_s`` of the bleep's onset (at least one frame; the engine's 20 ms gain ramps shape
it). Onsets are scheduled on the frames' own times (``grid.t``): the next onset is one period after
the previous *scheduled* onset, so the mean rate is exact whatever the frame rate, each onset
jittering by at most one frame interval; a faster rate takes effect at once (the pending onset is
brought forward). Rates above half the frame rate cannot leave a silent frame between bleeps:
callers cap their rates (15 frames/s: at most 7.5 Hz).
"""

from __future__ import annotations

import math

import numpy as np

from sonify.cues import Event
from sonify.grid import DepthGrid
from sonify.walkable import Alert


class Bleeper:
    """When a repeating bleep sounds, frame by frame (see the module docstring). Lives in an
    encoder's per-stream state."""

    __slots__ = ("onset", "next")

    def __init__(self) -> None:
        self.onset: float | None = None     # time of the current bleep's onset, s
        self.next: float | None = None      # scheduled time of the next onset, s

    def reset(self) -> None:
        """Nothing to bleep for: the next bleep starts on the first frame it is wanted."""
        self.onset = self.next = None

    def on(self, t: float, rate_hz: float, on_s: float) -> bool:
        """Whether the bleep sounds in the frame at ``t`` (s) at ``rate_hz`` bleeps per second,
        each held ``on_s`` seconds (at least the onset frame)."""
        period = 1.0 / rate_hz
        if self.onset is not None and self.next is not None:
            self.next = min(self.next, self.onset + period)
        if self.next is None or t >= self.next - 1e-9 or (self.onset is not None and t < self.onset):
            late = self.next is not None and self.onset is not None and 0.0 <= t - self.next < period
            self.next = (self.next + period) if late else t + period
            self.onset = t
            return True
        return t < self.onset + on_s - 1e-9


class HoleAlert:
    """The ``hole`` event (its own earcon, a falling 440->220 Hz glide) when the grid flags a
    negative obstacle (``masks["hole"]``) in the walker's way: a hole cell whose lateral offset on
    the ground (its depth times the tangent of the nearest edge of its column) lies within
    ``corridor_half_m`` of straight ahead (a drop 3 m to the side of the path is not a warning).
    It is an :class:`sonify.walkable.Alert`: after a short hold, then every ``repeat_s`` while it
    lasts; placed at the holes' mean azimuth, with the nearest hole distance in its data."""

    __slots__ = ("alert", "corridor_half_m")

    def __init__(self, repeat_s: float, corridor_half_m: float = 1.0) -> None:
        self.alert = Alert("hole", float(repeat_s))
        self.corridor_half_m = float(corridor_half_m)

    def update(self, grid: DepthGrid, events: list) -> None:
        hole = grid.mask("hole")
        if hole.any():
            edges = np.tan(np.radians(grid.hfov_deg) / 2) * (np.arange(grid.cols + 1) / grid.cols * 2.0 - 1.0)
            inner = np.where((edges[:-1] < 0) & (edges[1:] > 0), 0.0,
                             np.minimum(np.abs(edges[:-1]), np.abs(edges[1:])))
            with np.errstate(invalid="ignore"):
                hole = hole & (np.nan_to_num(grid.distance, nan=0.0, posinf=0.0) * inner[None, :]
                               <= self.corridor_half_m)
        data = {}
        if hole.any():
            _, c = np.nonzero(hole)
            d = grid.distance[hole]
            near = float(np.nanmin(d)) if np.isfinite(d).any() else None
            data = {"cells": int(hole.sum()), "distance_m": None if near is None else round(near, 2),
                    "azimuth_deg": round(float(np.mean(grid.azimuths_deg()[c])), 1)}
        self.alert.update(bool(hole.any()), grid.t, data, events)


def rate_for(distance_m: float, near_m: float, far_m: float, rate_near_hz: float, rate_far_hz: float) -> float:
    """Repetition rate (Hz) for a distance: ``rate_near_hz`` at and nearer than ``near_m``, falling
    linearly to ``rate_far_hz`` at ``far_m`` and beyond."""
    if not math.isfinite(distance_m):
        return rate_far_hz
    frac = (min(max(distance_m, near_m), far_m) - near_m) / (far_m - near_m)
    return rate_near_hz + frac * (rate_far_hz - rate_near_hz)


def level_gain(distance_m: float, near_m: float, far_m: float, near_db: float, far_db: float) -> float:
    """Linear gain of the level law: ``near_db`` at and nearer than ``near_m``, linear in dB to
    ``far_db`` at ``far_m``; 0 beyond ``far_m`` or when not finite."""
    if not (math.isfinite(distance_m) and distance_m <= far_m):
        return 0.0
    frac = (min(max(distance_m, near_m), far_m) - near_m) / (far_m - near_m)
    return 10.0 ** ((near_db + frac * (far_db - near_db)) / 20.0)


def ladder_pick(ladder: np.ndarray, frac: float) -> float:
    """The ladder's pitch (Hz) at ``frac`` 0..1 of its span (0 = lowest), nearest step."""
    if not math.isfinite(frac):
        frac = 0.5
    i = int(round(min(max(frac, 0.0), 1.0) * (len(ladder) - 1)))
    return float(ladder[i])
