"""Cues: what an encoder returns for one frame; the one contract between encoding and rendering.

Encoders never synthesise samples; renderers never look at depth. Units:

- :class:`Voice`: a continuous sound. ``freq_hz`` in Hz; ``gain`` a linear amplitude factor
  relative to the engine's reference level (1.0 = the level of a 0 dB voice, see
  :mod:`sonify.audio.engine`); ``azimuth_deg`` negative = left; ``elevation_deg`` positive = up;
  ``timbre`` a name the audio engine knows. The same ``key`` in the next frame is the same sound:
  the renderer keeps its phase and smooths its gain.
- :class:`HapticFrame`: one duty value per motor, 0..1, and optionally a pulse rate per motor
  (Hz, 0 = steady vibration). ``layout`` says how motors are numbered (docs/architecture.md): ``"linear"``
  (0 leftmost, growing to the right) or ``"ring"`` (0 straight ahead, growing clockwise from above).
- :class:`Event`: a discrete cue at time ``t`` (an alert earcon, a preset announcement, "no depth").
  ``data`` holds small JSON-able details for the sidecar.

A leaf module: imports nothing of ours but :mod:`sonify.errors`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Hashable, Mapping, Sequence

import numpy as np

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


class VoiceArrays:
    """Many voices as columns (what an encoder with hundreds of cells returns, and what the audio
    engine consumes without building one object per cell). Same units as :class:`Voice`."""

    __slots__ = ("_keys", "freq_hz", "gain", "azimuth_deg", "elevation_deg", "timbre", "layout", "index")

    def __init__(self, keys: Sequence[Hashable], freq_hz, gain, azimuth_deg, elevation_deg=None,
                 timbre: str | Sequence[str] = "sine") -> None:
        n = len(keys)
        self.layout = self.index = None
        self._keys = tuple(keys)
        self.freq_hz = np.asarray(freq_hz, dtype=np.float64).reshape(n)
        self.gain = np.asarray(gain, dtype=np.float64).reshape(n)
        self.azimuth_deg = np.asarray(azimuth_deg, dtype=np.float64).reshape(n)
        el = np.zeros(n) if elevation_deg is None else elevation_deg
        self.elevation_deg = np.asarray(el, dtype=np.float64).reshape(n)
        self.timbre = timbre if isinstance(timbre, str) else tuple(timbre)
        if not isinstance(self.timbre, str) and len(self.timbre) != n:
            raise ParameterError("VoiceArrays: one timbre, or one per voice")
        if len(set(self._keys)) != n:
            raise ParameterError("Cues: two voices share one key; a key names one continuous sound")
        if n and not (np.all(np.isfinite(self.freq_hz)) and self.freq_hz.min() > 0):
            raise ParameterError("VoiceArrays: freq_hz must be positive numbers")
        if n and not (np.all(np.isfinite(self.gain)) and self.gain.min() >= 0):
            raise ParameterError("VoiceArrays: gain must be >= 0")
        if n and not (np.all(np.isfinite(self.azimuth_deg)) and np.abs(self.azimuth_deg).max() <= 180):
            raise ParameterError("VoiceArrays: azimuth_deg must be in -180..180")
        if n and not (np.all(np.isfinite(self.elevation_deg)) and np.abs(self.elevation_deg).max() <= 90):
            raise ParameterError("VoiceArrays: elevation_deg must be in -90..90")

    @property
    def keys(self) -> tuple:
        if self._keys is None:
            all_keys = self.layout.keys
            self._keys = tuple(all_keys[i] for i in self.index.tolist())
        return self._keys

    def __len__(self) -> int:
        return len(self.gain)

    @staticmethod
    def from_layout(layout: "VoiceLayout", index, gain) -> "VoiceArrays":
        """The voices ``index`` of a fixed layout at linear ``gain``: the fast way for encoders
        whose voices come from a fixed set (one per cell). Only the gains are checked per frame."""
        index = np.asarray(index, dtype=np.intp).reshape(-1)
        gain = np.asarray(gain, dtype=np.float64).reshape(-1)
        if len(gain) != len(index):
            raise ParameterError("VoiceArrays.from_layout: one gain per index")
        if len(index) and (index.min() < 0 or index.max() >= len(layout.freq_hz)):
            raise ParameterError("VoiceArrays.from_layout: index outside the layout")
        if len(gain) and not (np.all(np.isfinite(gain)) and gain.min() >= 0):
            raise ParameterError("VoiceArrays: gain must be >= 0")
        v = VoiceArrays.__new__(VoiceArrays)
        v.layout, v.index, v._keys, v.gain, v.timbre = layout, index, None, gain, layout.timbre
        v.freq_hz = layout.freq_hz[index]
        v.azimuth_deg = layout.azimuth_deg[index]
        v.elevation_deg = layout.elevation_deg[index]
        return v

    @staticmethod
    def many_from_layout(layout: "VoiceLayout", bounds, index, gain) -> list["VoiceArrays"]:
        """:meth:`from_layout` for many frames at once: frame f's voices are ``index[bounds[f]:
        bounds[f + 1]]`` at ``gain[...]`` (the same slices; checked and looked up once)."""
        index = np.asarray(index, dtype=np.intp).reshape(-1)
        gain = np.asarray(gain, dtype=np.float64).reshape(-1)
        bounds = [int(b) for b in bounds]
        if len(gain) != len(index) or bounds[0] != 0 or bounds[-1] != len(index) or bounds != sorted(bounds):
            raise ParameterError("VoiceArrays.many_from_layout: one gain per index, bounds from 0 to the end")
        if len(index) and (index.min() < 0 or index.max() >= len(layout.freq_hz)):
            raise ParameterError("VoiceArrays.from_layout: index outside the layout")
        if len(gain) and not (np.all(np.isfinite(gain)) and gain.min() >= 0):
            raise ParameterError("VoiceArrays: gain must be >= 0")
        freq, az, el = layout.freq_hz[index], layout.azimuth_deg[index], layout.elevation_deg[index]
        out = []
        for lo, hi in zip(bounds, bounds[1:]):
            v = VoiceArrays.__new__(VoiceArrays)
            v.layout, v.index, v._keys, v.gain, v.timbre = layout, index[lo:hi], None, gain[lo:hi], layout.timbre
            v.freq_hz, v.azimuth_deg, v.elevation_deg = freq[lo:hi], az[lo:hi], el[lo:hi]
            out.append(v)
        return out

    def timbre_of(self, i: int) -> str:
        return self.timbre if isinstance(self.timbre, str) else self.timbre[i]

    @staticmethod
    def from_voices(voices: Sequence[Voice]) -> "VoiceArrays":
        return VoiceArrays([v.key for v in voices], [v.freq_hz for v in voices], [v.gain for v in voices],
                           [v.azimuth_deg for v in voices], [v.elevation_deg for v in voices],
                           [v.timbre for v in voices])

    def to_voices(self) -> tuple[Voice, ...]:
        return tuple(Voice(k, float(f), float(g), float(a), float(e), self.timbre_of(i))
                     for i, (k, f, g, a, e) in enumerate(zip(self.keys, self.freq_hz, self.gain,
                                                            self.azimuth_deg, self.elevation_deg)))


class VoiceLayout:
    """A fixed set of possible voices (typically one per grid cell), checked once. A frame then
    names only which of them sound and how loud (:meth:`VoiceArrays.from_layout`), and the audio
    engine caches its per-voice work (pan gains, oscillator lookup) per layout."""

    __slots__ = ("keys", "freq_hz", "azimuth_deg", "elevation_deg", "timbre")

    def __init__(self, keys: Sequence[Hashable], freq_hz, azimuth_deg, elevation_deg=None, timbre: str = "sine") -> None:
        if not isinstance(timbre, str):
            raise ParameterError("VoiceLayout: one timbre for the whole layout")
        checked = VoiceArrays(keys, freq_hz, np.zeros(len(keys)), azimuth_deg, elevation_deg, timbre)
        self.keys = checked.keys
        self.freq_hz, self.azimuth_deg, self.elevation_deg = checked.freq_hz, checked.azimuth_deg, checked.elevation_deg
        self.timbre = timbre
        for a in (self.freq_hz, self.azimuth_deg, self.elevation_deg):
            a.setflags(write=False)


class Cues:
    """What one frame should sound and feel like: ``Cues(t, voices, haptic, events)``.

    ``voices`` may be given as a sequence of :class:`Voice` or as one :class:`VoiceArrays`;
    both views are available (``.voices`` and ``.bank``), each built on first use.
    """

    __slots__ = ("t", "_voices", "_bank", "haptic", "events")

    def __init__(self, t: float, voices: Sequence[Voice] | VoiceArrays = (), haptic: HapticFrame | None = None,
                 events: Sequence[Event] = ()) -> None:
        self.t = float(t)
        self.haptic = haptic
        self.events = tuple(events)
        if isinstance(voices, VoiceArrays):
            self._bank, self._voices = voices, None
        else:
            self._voices = tuple(voices)
            keys = [v.key for v in self._voices]
            if len(set(keys)) != len(keys):
                raise ParameterError("Cues: two voices share one key; a key names one continuous sound")
            self._bank = None

    @property
    def voices(self) -> tuple[Voice, ...]:
        if self._voices is None:
            self._voices = self._bank.to_voices()
        return self._voices

    @property
    def bank(self) -> VoiceArrays:
        if self._bank is None:
            self._bank = VoiceArrays.from_voices(self._voices)
        return self._bank

    def __repr__(self) -> str:
        return f"Cues(t={self.t}, voices={len(self.bank)}, haptic={self.haptic}, events={self.events})"
