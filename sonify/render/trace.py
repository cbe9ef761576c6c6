"""What a render's pictures need beyond its last frame, kept while it runs, in bounded memory.

- :class:`VoiceTrace`: the loudest voice level per pitch (a semitone) in each of at most
  :data:`TRACE_BINS` time bins over the whole render, for the timeline picture. Grouping by pitch
  serves every encoder alike (a tonal preset's row, a bleeper's height); its size is fixed by the
  bins, not the duration.
- :class:`BleepWatch`: the onsets of each named voice (a key that is not a grid cell's) over the
  last :data:`BLEEP_WINDOW_S` before a snapshot. A voice that starts again and again is a bleep:
  its rate is 1 / (the last interval between onsets), in bleeps per second. A bleeper is often
  silent at the instant of a snapshot, so the frame alone would show "voices: 0".
- :func:`snapshot_times`: the times asked for (``--png-times``) checked against the duration.

A leaf of :mod:`sonify.render.walk`: imports only the contracts.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from sonify.cues import Cues
from sonify.errors import ParameterError

#: Time bins of the timeline picture: its width in pixels at most (a 24 h render: 86 s a bin).
TRACE_BINS = 1000
#: Semitones kept (A4 = 440 Hz is 57, as :func:`sonify.render.picture.note_name` numbers them):
#: 0 (C0, 16 Hz) .. 127 (G10, 25 kHz); pitches outside are clipped to the ends.
SEMITONES = 128
#: Seconds of onsets looked at before a snapshot to find its bleeps (a 1 per second bleep
#: shows 2 onsets in any 3 s).
BLEEP_WINDOW_S = 3.0
#: Most snapshot times ``--png-times`` may ask for (each one is a band of the picture).
MAX_SNAPSHOTS = 12


def semitone(freq_hz: np.ndarray) -> np.ndarray:
    """The equal-tempered semitone number (A4 = 57) nearest each frequency, clipped to the kept range."""
    with np.errstate(divide="ignore", invalid="ignore"):
        n = np.round(12 * np.log2(np.maximum(np.asarray(freq_hz, float), 1e-3) / 440.0)) + 57
    return np.clip(n, 0, SEMITONES - 1).astype(np.int64)


class VoiceTrace:
    """The loudest linear gain per (time bin, semitone) over ``duration_s`` seconds."""

    def __init__(self, duration_s: float, bins: int = TRACE_BINS) -> None:
        self.duration_s = float(duration_s)
        self.bins = int(max(1, min(bins, math.ceil(duration_s * 50))))  # at most 50 bins a second
        self.level = np.zeros((self.bins, SEMITONES), np.float32)

    def add(self, t: float, cues: Cues) -> None:
        """Fold in one frame's voices (``t`` in seconds from the render's start)."""
        bank = cues.bank
        if len(bank) == 0:
            return
        b = int(np.clip(t / self.duration_s * self.bins, 0, self.bins - 1))
        np.maximum.at(self.level[b], semitone(bank.freq_hz), np.asarray(bank.gain, np.float32))

    def used(self) -> np.ndarray:
        """The semitones that sounded at all, low to high."""
        return np.flatnonzero(self.level.max(axis=0) > 0)


def _cell_key(key) -> bool:
    return isinstance(key, tuple) and len(key) == 3 and key[0] == "cell"


class BleepWatch:
    """Onsets of named voices (key not ``("cell", r, c)``) in a sliding window of ``window_s`` s."""

    def __init__(self, window_s: float = BLEEP_WINDOW_S) -> None:
        self.window_s = window_s
        self.primed = False
        self.prev: set = set()
        self.onsets: dict = {}  # key -> [(t, freq_hz, gain, azimuth_deg)]

    def clear(self) -> None:
        self.primed, self.prev, self.onsets = False, set(), {}

    def feed(self, t: float, cues: Cues, first: bool = False) -> None:
        """One frame: a named voice present now but not in the frame before is an onset. The
        first frame fed only primes (what sounds then may have started long before), unless it is
        the render's ``first`` frame (nothing sounded before it)."""
        if first:
            self.primed, self.prev = True, set()
        bank = cues.bank
        now = set()
        for i, k in enumerate(bank.keys):
            if _cell_key(k):
                continue
            now.add(k)
            if self.primed and k not in self.prev:
                self.onsets.setdefault(k, []).append(
                    (t, float(bank.freq_hz[i]), float(bank.gain[i]), float(bank.azimuth_deg[i])))
        self.prev, self.primed = now, True
        for k in list(self.onsets):
            self.onsets[k] = [o for o in self.onsets[k] if o[0] >= t - self.window_s]
            if not self.onsets[k]:
                del self.onsets[k]

    def bleeps(self) -> list[dict]:
        """Each voice with two onsets or more in the window: its rate (bleeps per second, from
        the last interval), and the pitch (Hz), level (dB re the reference) and direction (deg,
        negative = left) of its last bleep."""
        out = []
        for k, on in self.onsets.items():
            if len(on) < 2:
                continue
            t1, f, g, az = on[-1]
            out.append({"voice": str(k), "rate_hz": round(1.0 / max(t1 - on[-2][0], 1e-6), 3),
                        "pitch_hz": round(f, 2), "level_db": round(20 * math.log10(max(g, 1e-6)), 1),
                        "azimuth_deg": round(az, 1), "last_onset_s": round(t1, 6)})
        return out


def snapshot_times(times: Sequence[float], duration_s: float) -> list[float]:
    """``times`` (seconds from the start) sorted, each in [0, duration); at most :data:`MAX_SNAPSHOTS`,
    no two alike."""
    ts = sorted(float(t) for t in times)
    if not ts:
        raise ParameterError("--png-times: give at least one time in seconds, e.g. --png-times 0.5,2")
    if len(ts) > MAX_SNAPSHOTS:
        raise ParameterError(f"--png-times: {len(ts)} times; at most {MAX_SNAPSHOTS} snapshots in one picture")
    for a, b in zip(ts, ts[1:]):
        if b - a < 1e-6:
            raise ParameterError(f"--png-times: {a:g} s is given twice")
    for t in ts:
        if not (math.isfinite(t) and 0 <= t < duration_s):
            raise ParameterError(f"--png-times: {t:g} s is outside the render (0 to {duration_s:g} s)")
    return ts
