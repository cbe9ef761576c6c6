"""A belt schedule and its files: rows ``t_s,motor,duty`` as CSV and JSON, and belt WAVs.

One row per change of a motor's duty (0..1) at time ``t_s`` (seconds); a belt driver plays the
rows. CSV: the header ``t_s,motor,duty``, times to the microsecond. JSON: the same rows with the
layout, motor count, start and end times and the ``[belt]`` settings.

WAV rendering (one channel per motor, channel n = motor n; WAVEX above 2 channels), streamed in
blocks so a long belt file never sits in memory:

- ``pwm``: a rectangular PWM at ``pwm_hz`` whose mean equals the duty. Edges are area-sampled
  (each sample holds the fraction of its interval that is on), so the mean is exact at any rate;
- ``carrier``: a sine at ``carrier_hz`` (default 250 Hz, for LRAs / voice-coil tactors) whose
  amplitude is the duty (``carrier_ramp_ms`` > 0 ramps each change linearly to avoid clicks).

Every file is written to a temporary name in the target folder and renamed into place: a failed
write leaves nothing behind.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

from sonify.errors import InputError, ParameterError
from sonify.files import atomic_paths
from sonify.haptics.params import BeltParams
from sonify.params import to_table

#: seconds: times closer than this are the same instant (float rounding of frame times)
TIME_EPS = 1e-9
SCHEDULE_FORMAT = "sonify-belt-schedule"


class RowLog:
    """Rows ``(t_s, motor, duty)`` as they are decided, kept compactly (one float64 triple, 24
    bytes, a row, in an array that doubles as it fills): a long walk's belt costs a few MB, not a
    Python tuple per row. ``log[start:]`` gives rows as tuples."""

    def __init__(self) -> None:
        self._a = np.empty((1024, 3))
        self._n = 0

    def append(self, row: tuple[float, int, float]) -> None:
        if self._n == len(self._a):
            grown = np.empty((2 * len(self._a), 3))
            grown[:self._n] = self._a
            self._a = grown
        self._a[self._n] = row
        self._n += 1

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, index: slice) -> list[tuple[float, int, float]]:
        return [(float(t), int(m), float(d)) for t, m, d in self._a[:self._n][index]]

    def max_t(self) -> float:
        return float(self._a[:self._n, 0].max())

    def sorted_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t_s, motor int64, duty), ordered by time then motor (equal rows keep their order)."""
        a = self._a[:self._n]
        k = np.lexsort((a[:, 1], a[:, 0]))
        return a[k, 0].copy(), a[k, 1].astype(np.int64), a[k, 2].copy()


@dataclass(frozen=True, eq=False)
class BeltSchedule:
    """Rows ``(t_s, motor, duty)`` sorted by time then motor; ``end_s`` is when the stream ends."""

    t_s: np.ndarray
    motor: np.ndarray
    duty: np.ndarray
    motors: int
    layout: str
    start_s: float
    end_s: float
    params: BeltParams = field(default_factory=BeltParams)
    layout_changes: tuple = ()

    def __len__(self) -> int:
        return int(self.t_s.size)

    def rows(self) -> list[tuple[float, int, float]]:
        return [(float(t), int(m), float(d)) for t, m, d in zip(self.t_s, self.motor, self.duty)]

    def motor_rows(self, motor: int) -> tuple[np.ndarray, np.ndarray]:
        """(times, duties) of one motor's changes."""
        k = self.motor == motor
        return self.t_s[k], self.duty[k]

    def duty_at(self, t: float) -> np.ndarray:
        """Every motor's duty at time ``t`` (0 before its first row)."""
        out = np.zeros(self.motors)
        for m in range(self.motors):
            ts, ds = self.motor_rows(m)
            k = int(np.searchsorted(ts, t + TIME_EPS, side="right")) - 1
            if k >= 0:
                out[m] = ds[k]
        return out

    # --- text forms ---------------------------------------------------------------------------
    def csv_text(self) -> str:
        lines = ["t_s,motor,duty"]
        lines += [row_text(t, m, d) for t, m, d in zip(self.t_s, self.motor, self.duty)]
        return "\n".join(lines) + "\n"

    def as_json(self, meta: Mapping[str, Any] | None = None) -> dict:
        out = {"format": SCHEDULE_FORMAT, "version": 1, "layout": self.layout, "motors": self.motors,
               "start_s": round(self.start_s, 6), "end_s": round(self.end_s, 6),
               "belt": to_table(self.params),
               "columns": ["t_s", "motor", "duty"],
               "rows": [[round(t, 6), m, round(d, 6)] for t, m, d in self.rows()]}
        if self.layout_changes:
            out["layout_changes"] = [{"t": round(t, 6), "layout": lay, "motors": n} for t, lay, n in self.layout_changes]
        if meta:
            out.update(dict(meta))
        return out

    def write_csv(self, path: str | os.PathLike) -> Path:
        with atomic_paths(path) as (tmp,):
            tmp.write_text(self.csv_text(), encoding="utf-8")
        return Path(path)

    def write_json(self, path: str | os.PathLike, meta: Mapping[str, Any] | None = None) -> Path:
        with atomic_paths(path) as (tmp,):
            tmp.write_text(json.dumps(self.as_json(meta), indent=1) + "\n", encoding="utf-8")
        return Path(path)

    @staticmethod
    def read_csv(path: str | os.PathLike, params: BeltParams | None = None, layout: str = "linear") -> "BeltSchedule":
        """Read a schedule CSV back (for tests and replay); errors name the file and line."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8").splitlines()
        except OSError as e:
            raise InputError(f"{path}: cannot read belt schedule ({e.strerror or e})") from None
        if not text or text[0].strip() != "t_s,motor,duty":
            raise InputError(f"{path}: not a belt schedule: the first line must be 't_s,motor,duty'")
        t, m, d = [], [], []
        for i, line in enumerate(text[1:], start=2):
            if not line.strip():
                continue
            try:
                a, b, c = line.split(",")
                t.append(float(a)), m.append(int(b)), d.append(float(c))
            except ValueError:
                raise InputError(f"{path}:{i}: expected 't_s,motor,duty', got {line!r}") from None
            if not (0 <= d[-1] <= 1) or m[-1] < 0 or not math.isfinite(t[-1]):
                raise InputError(f"{path}:{i}: duty must be 0..1, motor >= 0, time finite: {line!r}")
        t_a, m_a, d_a = np.array(t, float), np.array(m, np.int64), np.array(d, float)
        motors = int(m_a.max()) + 1 if m_a.size else 0
        return BeltSchedule(t_a, m_a, d_a, motors, layout, float(t_a.min()) if t_a.size else 0.0,
                            float(t_a.max()) if t_a.size else 0.0, params or BeltParams())

    # --- WAV ------------------------------------------------------------------------------------
    def iter_blocks(self, mode: str | None = None, sample_rate: int | None = None,
                    block: int = 1 << 16) -> Iterator[np.ndarray]:
        """Float64 blocks (frames, motors) of the WAV signal, from t = min(0, start) to the end."""
        p = self.params
        mode = mode or p.wav_mode
        sr = int(sample_rate or p.sample_rate)
        if mode not in ("pwm", "carrier"):
            raise ParameterError(f"belt WAV mode = {mode!r} is not allowed: must be one of 'pwm', 'carrier'")
        if self.motors < 1:
            raise ParameterError("belt WAV: the schedule drives no motors (the encoder produced no HapticFrames)")
        origin = min(0.0, self.start_s)
        total = int(round((self.end_s - origin) * sr))
        idx, val = [], []
        for m in range(self.motors):
            ts, ds = self.motor_rows(m)
            idx.append(np.rint((ts - origin) * sr).astype(np.int64))
            val.append(np.concatenate([[0.0], ds]))
        f = p.pwm_hz if mode == "pwm" else p.carrier_hz
        if f >= sr / 2 and not (mode == "pwm" and f == sr / 2):
            raise ParameterError(f"belt WAV: {mode} frequency {f:g} Hz is not allowed at sample_rate = {sr}: "
                                 f"must be below {sr / 2:g} Hz")
        step = f / sr
        ramp = p.carrier_ramp_ms / 1000.0 * sr if mode == "carrier" else 0.0
        for s0 in range(0, total, block):
            n = min(block, total - s0)
            pos = np.arange(s0, s0 + n, dtype=np.int64)
            duty = np.empty((n, self.motors))
            for m in range(self.motors):
                if ramp > 0 and idx[m].size:
                    duty[:, m] = _ramped(idx[m], val[m], pos, ramp)
                    continue
                # piecewise constant: one slice per change inside the block
                ix, vm = idx[m], val[m]
                j = int(np.searchsorted(ix, s0, side="right"))
                j1 = int(np.searchsorted(ix, s0 + n - 1, side="right"))
                a = 0
                for jj in range(j, j1):
                    b = int(ix[jj]) - s0
                    duty[a:b, m] = vm[j]
                    a, j = b, jj + 1
                duty[a:, m] = vm[j]
            if mode == "pwm":
                # the integral of the on-indicator (frac(u) < D) over u is F(u) = floor(u)·D + min(frac(u), D);
                # each sample holds (F(u1) - F(u0)) / step, u0/u1 its start/end in PWM cycles
                u0 = np.mod(pos * step, 1.0)
                u1 = u0 + step
                wrap = np.floor(u1)
                u1 -= wrap
                sig = (wrap[:, None] * duty + np.minimum(u1[:, None], duty) - np.minimum(u0[:, None], duty)) * (1.0 / step)
            else:
                ph = (pos % sr) * (p.carrier_hz / sr) + (pos // sr) * p.carrier_hz
                sig = np.sin(2 * np.pi * np.mod(ph, 1.0))[:, None] * duty
            yield sig * p.level

    def write_wav(self, path: str | os.PathLike, mode: str | None = None, sample_rate: int | None = None,
                  sidecar: Mapping[str, Any] | None = None) -> Path:
        """Write the belt WAV (channel n = motor n) atomically; with ``sidecar`` also ``OUT.json``
        (the schedule JSON plus those fields), renamed into place only once both are complete."""
        path = Path(path)
        targets = [path] + ([path.with_suffix(".json")] if sidecar is not None else [])
        with atomic_paths(*targets) as temps:
            self.write_wav_files(temps[0], temps[1] if sidecar is not None else None, mode, sample_rate,
                                 sidecar, name=path.name)
        return path

    def write_wav_files(self, wav_path: str | os.PathLike, json_path: str | os.PathLike | None = None,
                        mode: str | None = None, sample_rate: int | None = None,
                        sidecar: Mapping[str, Any] | None = None, *, name: str | None = None) -> None:
        """Write the belt WAV to ``wav_path`` and (with ``json_path``) the schedule JSON with the
        WAV's format and ``sidecar``'s fields to ``json_path``, as given: the temporaries of an
        output set that publishes them (``name``: the WAV's final file name, for the JSON)."""
        import soundfile as sf

        p = self.params
        mode = mode or p.wav_mode
        sr = int(sample_rate or p.sample_rate)
        if self.motors < 1:
            raise ParameterError("belt WAV: the schedule drives no motors (the encoder produced no HapticFrames)")
        fmt = "WAVEX" if self.motors > 2 else "WAV"
        with sf.SoundFile(str(wav_path), "w", samplerate=sr, channels=self.motors, subtype=p.subtype,
                          format=fmt) as out:
            for blk in self.iter_blocks(mode, sr):
                out.write(_to_pcm(blk, p.subtype))
        if fmt == "WAVEX":
            _set_channel_mask(Path(wav_path), p.channel_mask)
        if json_path is not None:
            meta = {"wav": {"path": name or Path(wav_path).name, "mode": mode, "sample_rate": sr,
                            "channels": self.motors, "channel_motor": list(range(self.motors)), "format": fmt,
                            "subtype": p.subtype}, **dict(sidecar or {})}
            Path(json_path).write_text(json.dumps(self.as_json(meta), indent=1) + "\n", encoding="utf-8")


def _ramped(idx: np.ndarray, val: np.ndarray, pos: np.ndarray, ramp: float) -> np.ndarray:
    """Per-sample duty moving linearly from the previous duty to the new one over ``ramp`` samples
    after each change (``val`` has a leading 0: the duty before the first change)."""
    k = np.searchsorted(idx, pos, side="right")
    km = np.maximum(k - 1, 0)
    a = np.clip((pos - idx[km] + 1) / ramp, 0.0, 1.0)
    prev = val[km]
    return np.where(k > 0, prev + (val[k] - prev) * a, 0.0)


def _set_channel_mask(path: Path, mask: int) -> None:
    """Overwrite WAVEX's dwChannelMask (libsndfile writes speaker masks for 4 and 8 channels, e.g.
    channel 3 = LFE, which a sound card may low-pass or route to a subwoofer)."""
    with open(path, "r+b") as f:
        head = f.read(4096)
        i = head.find(b"fmt ", 12)
        size = int.from_bytes(head[i + 4:i + 8], "little") if i >= 0 else 0
        if i < 0 or size < 40 or head[i + 8:i + 10] != b"\xfe\xff":
            raise ParameterError(f"{path}: not a WAVE_FORMAT_EXTENSIBLE file, cannot set its channel mask")
        f.seek(i + 8 + 20)
        f.write(int(mask).to_bytes(4, "little"))


def row_text(t_s: float, motor: int, duty: float) -> str:
    """One schedule row as the CSV holds it (and the live belt protocol sends it): seconds to the
    microsecond, the motor's number, the duty 0..1 with no trailing zeros."""
    return f"{t_s:.6f},{int(motor)},{_fmt_duty(duty)}"


def _fmt_duty(d: float) -> str:
    s = f"{d:.6f}".rstrip("0").rstrip(".")
    return s if s else "0"


def _to_pcm(x: np.ndarray, subtype: str) -> np.ndarray:
    if subtype == "FLOAT":
        return x.astype(np.float32)
    if subtype == "PCM_16":
        return np.rint(np.clip(x, -1.0, 1.0) * 32767.0).astype(np.int16)
    return (np.rint(np.clip(x, -1.0, 1.0) * 8388607.0).astype(np.int32) << 8)

