"""Earcons: the short sounds events make (no depth, no free path, sensor lost, a preset's number...).

Each kind has its own rhythm *and* pitch, so they can be told apart without learning a table.
:func:`earcon_waveform` makes the mono waveform (peak 1); :class:`EarconBank` scales it to the
engine's level, pans it to the event's azimuth and caches the stereo result, and holds the
waveforms a preset substitutes for the built-in ones (spoken or recorded prompts).
"""

from __future__ import annotations

import math

import numpy as np

from sonify.audio.pan import PanSettings, pan_gains
from sonify.cues import Event
from sonify.errors import ParameterError


def _tone(sr: int, parts: list[tuple[float, float, float]], gap_s: float = 0.0) -> np.ndarray:
    """Concatenated tones (freq_start_hz, freq_end_hz, dur_s) with 5 ms raised-cosine edges."""
    out = []
    for f0, f1, dur in parts:
        n = max(1, int(round(dur * sr)))
        f = np.linspace(f0, f1, n)
        phase = 2 * np.pi * np.cumsum(f) / sr
        x = np.sin(phase)
        edge = min(n // 2, int(0.005 * sr))
        if edge > 0:
            ramp = 0.5 - 0.5 * np.cos(np.linspace(0, np.pi, edge))
            x[:edge] *= ramp
            x[-edge:] *= ramp[::-1]
        out.append(x)
        out.append(np.zeros(int(round(gap_s * sr))))
    return np.concatenate(out)


def earcon_waveform(event: Event, sr: int) -> np.ndarray:
    """The mono waveform (peak 1, at ``sr`` Hz) an event sounds as. Distinct rhythm *and* pitch per kind."""
    name = event.name
    if name == "no_depth":
        return _tone(sr, [(330, 330, 0.12)] * 2, gap_s=0.08)
    if name == "no_free_path":
        return _tone(sr, [(1000, 1000, 0.06)] * 3, gap_s=0.05)
    if name == "head_height":
        return _tone(sr, [(800, 1600, 0.15)])
    if name == "hole":
        return _tone(sr, [(440, 220, 0.2)])
    if name == "sensor_lost":
        return _tone(sr, [(660, 660, 0.1), (440, 440, 0.15)], gap_s=0.03)
    if name == "sensor_resumed":
        return _tone(sr, [(440, 440, 0.1), (660, 660, 0.1)], gap_s=0.03)
    if name == "heartbeat":  # the quiet preset's sign of life: one short soft tick
        return 0.5 * _tone(sr, [(1500, 1500, 0.012)])
    if name == "preset":
        count = int(event.data.get("index", 1)) if str(event.data.get("index", "1")).isdigit() else 1
        return _tone(sr, [(880, 880, 0.08)] * max(1, min(count, 16)), gap_s=0.12)
    return _tone(sr, [(600, 600, 0.1)])


class EarconBank:
    """Stereo earcons at one sample rate and level: ``level`` is the linear peak of an earcon
    (the engine's reference level times its earcon gain), ``pan`` the pan law they are placed by
    (at 1 kHz for the binaural law, and by magnitude only: an earcon is not delayed per ear)."""

    def __init__(self, pan: PanSettings, sample_rate: int, level: float) -> None:
        self.pan = pan
        self.sr = int(sample_rate)
        self.level = float(level)
        self._cache: dict[tuple, np.ndarray] = {}
        self._custom: dict[tuple[str, str], np.ndarray] = {}

    def set_waveform(self, name: str, index: object, mono: np.ndarray) -> None:
        """Sound events ``name`` whose ``data['index']`` is ``index`` as ``mono`` (peak 1, at this
        bank's sample rate) instead of the built-in earcon: a spoken or recorded preset prompt."""
        mono = np.asarray(mono, dtype=np.float64).reshape(-1)
        peak = float(np.max(np.abs(mono))) if mono.size else 0.0
        if not (mono.size and np.all(np.isfinite(mono)) and peak > 0):
            raise ParameterError(f"earcon for {name!r} {index!r}: the waveform is empty, silent or not finite")
        self._custom[(name, str(index))] = mono / peak
        self._cache = {k: v for k, v in self._cache.items() if k[:2] != (name, str(index))}

    def stereo(self, event: Event) -> np.ndarray:
        """The (m, 2) float32 stereo waveform of an event's earcon, positioned by
        ``data['azimuth_deg']`` (cached; allocates on first use)."""
        az = event.data.get("azimuth_deg", 0.0)
        az = float(az) if isinstance(az, (int, float)) and math.isfinite(az) else 0.0
        key = (event.name, str(event.data.get("index", "")), round(az, 1))
        wave = self._cache.get(key)
        if wave is None:
            mono = self._custom.get(key[:2])
            shared = None
            if mono is None:  # a built-in earcon: the same for every bank of this rate, level and pan
                shared = (key, self.sr, self.level, _hashable(self.pan))
                wave = _SHARED.get(shared) if shared[3] is not None else None
                if wave is not None:
                    self._cache[key] = wave
                    return wave
                mono = earcon_waveform(event, self.sr)
            mono = mono * self.level
            gl, gr = pan_gains(self.pan, np.array([az]), np.array([1000.0]))
            wave = np.stack([mono * abs(gl[0]), mono * abs(gr[0])], axis=1).astype(np.float32)
            wave.setflags(write=False)  # shared between banks (and engines): never written
            self._cache[key] = wave
            if shared is not None and shared[3] is not None:
                if len(_SHARED) >= _MAX_SHARED:
                    _SHARED.pop(next(iter(_SHARED)))
                _SHARED[shared] = wave
        return wave


#: Built-in earcons already made, across banks: (key, rate, level, pan settings) -> waveform. A
#: stimulus batch builds one engine per trial, and each made its earcons afresh (~1.5 ms a trial).
_SHARED: dict[tuple, np.ndarray] = {}
_MAX_SHARED = 256


def _hashable(pan: PanSettings):
    """``pan`` as a dictionary key, or None when it cannot be one (then nothing is shared)."""
    try:
        hash(pan)
    except TypeError:
        return None
    return pan
