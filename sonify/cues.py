"""Cues: what an encoder returns for one frame; the one contract between encoding and rendering.

Encoders never synthesise samples; renderers never look at depth. Units:

- :class:`Voice`: a continuous sound. ``freq_hz`` in Hz; ``gain`` a linear amplitude factor
  relative to the engine's reference level (1.0 = the level of a 0 dB voice, see
  :mod:`sonify.synth`); ``azimuth_deg`` negative = left; ``elevation_deg`` positive = up;
  ``timbre`` a name the audio engine knows. The same ``key`` in the next frame is the same sound:
  the renderer keeps its phase and smooths its gain.
- :class:`HapticFrame`: one duty value per motor, 0..1, and optionally a pulse rate per motor
  (Hz, 0 = steady vibration). ``layout`` says how motors are numbered (DESIGN.md): ``"linear"``
  (0 leftmost, growing to the right) or ``"ring"`` (0 straight ahead, growing clockwise from above).
- :class:`Event`: a discrete cue at time ``t`` (an alert earcon, a preset announcement, "no depth").
  ``data`` holds small JSON-able details for the sidecar.

A leaf module: imports nothing of ours but :mod:`sonify.errors`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Hashable, Mapping

from sonify.errors import ParameterError


@dataclass(frozen=True)
class Voice:
    key: Hashable
    freq_hz: float
    gain: float
    azimuth_deg: float = 0.0
    elevation_deg: float = 0.0
    timbre: str = "sine"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.freq_hz) and self.freq_hz > 0):
            raise ParameterError(f"Voice {self.key!r}: freq_hz must be a positive number, got {self.freq_hz!r}")
        if not (math.isfinite(self.gain) and self.gain >= 0):
            raise ParameterError(f"Voice {self.key!r}: gain must be >= 0, got {self.gain!r}")
        if not (math.isfinite(self.azimuth_deg) and -180 <= self.azimuth_deg <= 180):
            raise ParameterError(f"Voice {self.key!r}: azimuth_deg must be in -180..180, got {self.azimuth_deg!r}")
        if not (math.isfinite(self.elevation_deg) and -90 <= self.elevation_deg <= 90):
            raise ParameterError(f"Voice {self.key!r}: elevation_deg must be in -90..90, got {self.elevation_deg!r}")


@dataclass(frozen=True)
class HapticFrame:
    duty: tuple[float, ...]
    pulse_hz: tuple[float, ...] | None = None
    layout: str = "linear"

    def __post_init__(self) -> None:
        duty = tuple(float(x) for x in self.duty)
        if not duty:
            raise ParameterError("HapticFrame needs at least one motor")
        if any(not (0.0 <= x <= 1.0) for x in duty):
            raise ParameterError(f"HapticFrame duty values must be within 0..1, got {duty}")
        object.__setattr__(self, "duty", duty)
        if self.pulse_hz is not None:
            pulse = tuple(float(x) for x in self.pulse_hz)
            if len(pulse) != len(duty) or any(not (math.isfinite(x) and x >= 0) for x in pulse):
                raise ParameterError("HapticFrame pulse_hz needs one rate >= 0 Hz per motor")
            object.__setattr__(self, "pulse_hz", pulse)
        if self.layout not in ("linear", "ring"):
            raise ParameterError(f"HapticFrame layout must be 'linear' or 'ring', got {self.layout!r}")

    @property
    def motors(self) -> int:
        return len(self.duty)


@dataclass(frozen=True)
class Event:
    name: str
    t: float
    data: Mapping[str, Any] = field(default_factory=dict)

    def as_json(self) -> dict:
        return {"name": self.name, "t": round(float(self.t), 6), **dict(self.data)}


@dataclass(frozen=True)
class Cues:
    t: float
    voices: tuple[Voice, ...] = ()
    haptic: HapticFrame | None = None
    events: tuple[Event, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "voices", tuple(self.voices))
        object.__setattr__(self, "events", tuple(self.events))
        keys = [v.key for v in self.voices]
        if len(set(keys)) != len(keys):
            raise ParameterError("Cues: two voices share one key; a key names one continuous sound")
