"""Belt rendering: HapticFrames at the frame rate -> a schedule of motor changes -> CSV / JSON / WAV.

A renderer never looks at depth: it takes the :class:`~sonify.cues.HapticFrame` of each frame
(``duty`` per motor 0..1, optional ``pulse_hz`` per motor, ``layout``) and produces the schedule a
belt driver plays: one row ``t_s,motor,duty`` per change of a motor's duty (DESIGN.md CSV).

Actuator realism (all in :class:`BeltParams`, the preset's ``[belt]`` table):

- ``pulse_hz`` is realised as on/off rows (``pulse_on_fraction`` of each period on, the phase
  carried across frames);
- minimum on-time (``min_on_ms``, default 30 ms: shorter pulses are not felt): a motor that turns
  on stays on at least that long;
- ERM kick (``kick_ms`` > 0): a motor starting from rest at a duty below ``kick_below`` is driven at
  ``kick_duty`` for ``kick_ms`` first (low duties may not start an ERM);
- update-rate limit (``max_update_hz`` > 0): belt-wide, updates (all rows sharing a time) are at
  least 1/max_update_hz apart; changes in between are coalesced into the next allowed update;
- ``duty_steps`` (e.g. 100 for the naviBelt's 0-100) quantises duties (a duty > 0 never becomes 0).

The schedule opens with one row per motor at the first frame (the driver starts from a known state)
and, with ``off_at_end``, closes with every running motor switched off at the end time. A steady
scene therefore gives no rows between those.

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

import heapq
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping

import numpy as np

from sonify.cues import Cues, HapticFrame
from sonify.errors import InputError, ParameterError
from sonify.files import atomic_paths
from sonify.params import build, param, to_table

_EPS = 1e-9
SCHEDULE_FORMAT = "sonify-belt-schedule"


@dataclass(frozen=True)
class BeltParams:
    """The ``[belt]`` table. The number of motors and their layout come from the HapticFrames."""

    min_on_ms: float = param(30.0, min=0, max=2000, doc="a motor that turns on stays on at least this long")
    kick_ms: float = param(0.0, min=0, max=500, doc="ERM kick pulse length when starting a low duty (0 = off)")
    kick_duty: float = param(1.0, gt=0, max=1, doc="duty of the kick pulse")
    kick_below: float = param(0.5, min=0, max=1, doc="kick only starts whose duty is below this")
    max_update_hz: float = param(0.0, min=0, max=10000, doc="belt-wide update-rate limit (0 = none)")
    duty_steps: int = param(0, min=0, max=65535, doc="quantise duties to this many steps (0 = continuous; naviBelt 100)")
    pulse_on_fraction: float = param(0.5, gt=0, lt=1, doc="fraction of each pulse period that is on")
    off_at_end: bool = param(True, doc="switch every motor off at the end of the stream")
    wav_mode: str = param("pwm", choices=("pwm", "carrier"), doc="WAV rendering: PWM or sine carrier")
    sample_rate: int = param(8000, min=1000, max=192000, doc="WAV sample rate, Hz")
    pwm_hz: float = param(200.0, gt=0, max=96000, doc="PWM frequency, Hz")
    carrier_hz: float = param(250.0, gt=0, max=96000, doc="carrier frequency, Hz")
    carrier_ramp_ms: float = param(0.0, min=0, max=100,
                                   doc="carrier: linear amplitude ramp at each change (0 = steps; 2-5 ms avoids clicks)")
    level: float = param(1.0, gt=0, max=1, doc="WAV amplitude of duty 1 (full scale = 1)")
    subtype: str = param("PCM_16", choices=("PCM_16", "PCM_24", "FLOAT"), doc="WAV sample format")
    channel_mask: int = param(0, min=0, max=0xFFFFFFFF,
                              doc="WAVEX speaker mask; 0 = none: channel n is motor n, never routed to a speaker (LFE)")

    def validate(self) -> None:
        nyq = self.sample_rate / 2
        if self.pwm_hz > nyq:
            raise ParameterError(f"pwm_hz = {self.pwm_hz} is not allowed: must be <= sample_rate / 2 = {nyq:g}")
        if self.carrier_hz >= nyq:
            raise ParameterError(f"carrier_hz = {self.carrier_hz} is not allowed: must be < sample_rate / 2 = {nyq:g}")


def belt_params(table: Mapping[str, Any] | None, where: str = "[belt]") -> BeltParams:
    """BeltParams from a preset's ``[belt]`` table (unknown keys and bad values: one-line ParameterError)."""
    return build(BeltParams, table, where)


# --- the schedule -------------------------------------------------------------------------------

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
            k = int(np.searchsorted(ts, t + _EPS, side="right")) - 1
            if k >= 0:
                out[m] = ds[k]
        return out

    # --- text forms ---------------------------------------------------------------------------
    def csv_text(self) -> str:
        lines = ["t_s,motor,duty"]
        lines += [f"{t:.6f},{m},{_fmt_duty(d)}" for t, m, d in zip(self.t_s, self.motor, self.duty)]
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
        import soundfile as sf

        p = self.params
        mode = mode or p.wav_mode
        sr = int(sample_rate or p.sample_rate)
        if self.motors < 1:
            raise ParameterError("belt WAV: the schedule drives no motors (the encoder produced no HapticFrames)")
        fmt = "WAVEX" if self.motors > 2 else "WAV"
        path = Path(path)
        with atomic_paths(path) as (tmp,):
            with sf.SoundFile(str(tmp), "w", samplerate=sr, channels=self.motors, subtype=p.subtype,
                              format=fmt) as out:
                for blk in self.iter_blocks(mode, sr):
                    out.write(_to_pcm(blk, p.subtype))
            if fmt == "WAVEX":
                _set_channel_mask(tmp, p.channel_mask)
            if sidecar is not None:
                meta = {"wav": {"path": path.name, "mode": mode, "sample_rate": sr, "channels": self.motors,
                                "channel_motor": list(range(self.motors)), "format": fmt, "subtype": p.subtype},
                        **dict(sidecar)}
                with atomic_paths(path.with_suffix(".json")) as (jtmp,):
                    jtmp.write_text(json.dumps(self.as_json(meta), indent=1) + "\n", encoding="utf-8")
        return path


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


def _fmt_duty(d: float) -> str:
    s = f"{d:.6f}".rstrip("0").rstrip(".")
    return s if s else "0"


def _to_pcm(x: np.ndarray, subtype: str) -> np.ndarray:
    if subtype == "FLOAT":
        return x.astype(np.float32)
    if subtype == "PCM_16":
        return np.rint(np.clip(x, -1.0, 1.0) * 32767.0).astype(np.int16)
    return (np.rint(np.clip(x, -1.0, 1.0) * 8388607.0).astype(np.int32) << 8)


# --- the renderer ---------------------------------------------------------------------------------

class BeltRenderer:
    """Feed it one HapticFrame per frame (in time order); it shapes the changes and keeps the rows.

    ``feed(t, frame)`` returns the rows decided up to and including ``t`` (for a live driver);
    ``advance(t)`` returns rows that fall due between frames (pulses, kick ends, minimum on-time);
    ``finish(end_t)`` closes the stream and returns the :class:`BeltSchedule`.
    """

    def __init__(self, params: BeltParams | None = None) -> None:
        self.params = params if params is not None else BeltParams()
        p = self.params
        self._min_on = p.min_on_ms / 1000.0
        self._kick = p.kick_ms / 1000.0
        self._interval = 1.0 / p.max_update_hz if p.max_update_hz > 0 else 0.0
        self.motors = 0
        self.layout: str | None = None
        self._layout_first: str | None = None
        self._layout_changes: list = []
        self._rows: list[tuple[float, int, float]] = []
        self._heap: list = []
        self._seq = 0
        self._t: float | None = None       # time of the last frame
        self._t_first: float | None = None
        self._dt: list[float] = []
        self._t_update = -math.inf
        self._pending: set[int] = set()
        self._wake_at: float | None = None
        # per motor
        self._target: list[float] = []
        self._out: list[float] = []        # NaN = not yet set
        self._t_on: list[float] = []
        self._kick_until: list[float] = []
        self._frame_duty: list[float] = []
        self._pulse_hz: list[float] = []
        self._pulse_ref: list[tuple[float, float]] = []  # (t, phase in cycles)
        self._pulse_gen: list[int] = []

    # --- public API ---------------------------------------------------------------------------
    def feed_cues(self, cues: Cues) -> list[tuple[float, int, float]]:
        return self.feed(cues.t, cues.haptic)

    def feed(self, t: float, frame: HapticFrame | None) -> list[tuple[float, int, float]]:
        t = float(t)
        if not math.isfinite(t):
            raise ParameterError(f"BeltRenderer: frame time must be finite, got {t!r}")
        if self._t is not None and t <= self._t:
            raise ParameterError(f"BeltRenderer: frame times must increase, got {t} after {self._t}")
        start = len(self._rows)
        if frame is None:
            if self.motors == 0:  # nothing to drive yet (an encoder without haptics)
                self._mark(t)
                return []
            frame = HapticFrame((0.0,) * self.motors, None, self.layout or "linear")
        self._run(t, inclusive=False)
        if frame.motors > self.motors:
            self._grow(frame.motors)
        if self.layout is None:
            self.layout = self._layout_first = frame.layout
        elif frame.layout != self.layout:
            self._layout_changes.append((t, frame.layout, frame.motors))
            self.layout = frame.layout
        self._mark(t)
        pulses = frame.pulse_hz or (0.0,) * frame.motors
        for m in range(self.motors):
            d = self._quant(frame.duty[m]) if m < frame.motors else 0.0
            f = pulses[m] if m < frame.motors and d > 0 else 0.0
            self._set_frame(m, t, d, f)
        self._run(t, inclusive=True)
        return self._rows[start:]

    def advance(self, t: float) -> list[tuple[float, int, float]]:
        """Rows due up to and including ``t`` between frames (live use); no new targets."""
        start = len(self._rows)
        self._run(float(t), inclusive=True)
        return self._rows[start:]

    def finish(self, end_t: float | None = None) -> BeltSchedule:
        """Close the stream at ``end_t`` (default: last frame + the median frame interval)."""
        p = self.params
        if self._t is None:
            return BeltSchedule(np.zeros(0), np.zeros(0, np.int64), np.zeros(0), 0, "linear", 0.0, 0.0, p)
        if end_t is None:
            end_t = self._t + (float(np.median(self._dt)) if self._dt else 0.0)
        end_t = float(end_t)
        if end_t < self._t:
            raise ParameterError(f"BeltRenderer.finish: end_t = {end_t} is before the last frame at {self._t}")
        self._run(end_t, inclusive=False)
        final = end_t
        if p.off_at_end:
            for m in range(self.motors):  # stop pulses; every motor's target is off from end_t
                self._pulse_hz[m] = 0.0
                self._pulse_gen[m] += 1
                self._push(end_t, 0, m, 0.0)
            self._run(math.inf, inclusive=True)  # only finite timers remain: min on-time, kick, rate limit
            if self._rows:
                final = max(final, max(r[0] for r in self._rows))
        rows = sorted(self._rows, key=lambda r: (r[0], r[1]))
        a = np.array(rows, dtype=np.float64).reshape(-1, 3)
        return BeltSchedule(a[:, 0].copy(), a[:, 1].astype(np.int64), a[:, 2].copy(), self.motors,
                            self._first_layout(), float(self._t_first), final, p, tuple(self._layout_changes))

    def render(self, frames: Iterable[tuple[float, HapticFrame | None]] | Iterable[Cues],
               end_t: float | None = None) -> BeltSchedule:
        """Feed a whole stream ((t, frame) pairs or Cues) and finish it."""
        for item in frames:
            if isinstance(item, Cues):
                self.feed(item.t, item.haptic)
            else:
                self.feed(*item)
        return self.finish(end_t)

    # --- internals ----------------------------------------------------------------------------
    def _first_layout(self) -> str:
        return self._layout_first or "linear"

    def _mark(self, t: float) -> None:
        if self._t is not None:
            self._dt.append(t - self._t)
        else:
            self._t_first = t
        self._t = t

    def _grow(self, n: int) -> None:
        for _ in range(n - self.motors):
            self._target.append(0.0)
            self._out.append(math.nan)
            self._t_on.append(-math.inf)
            self._kick_until.append(-math.inf)
            self._frame_duty.append(0.0)
            self._pulse_hz.append(0.0)
            self._pulse_ref.append((0.0, 0.0))
            self._pulse_gen.append(0)
        self.motors = n

    def _quant(self, d: float) -> float:
        n = self.params.duty_steps
        if n <= 0 or d <= 0:
            return d
        return max(round(d * n), 1) / n

    def _push(self, t: float, kind: int, m: int, data: float = 0.0) -> None:
        self._seq += 1
        heapq.heappush(self._heap, (t, self._seq, kind, m, data))

    # kinds: 0 = new target (data = value), 1 = re-evaluate motor, 2 = rate-limit wake, 3 = pulse toggle
    def _set_frame(self, m: int, t: float, d: float, f: float) -> None:
        old_f, old_d = self._pulse_hz[m], self._frame_duty[m]
        self._frame_duty[m] = d
        if f > 0:
            if old_f > 0:
                t0, ph0 = self._pulse_ref[m]
                phase = ph0 + old_f * (t - t0)
            else:
                phase = 0.0
            if old_f == f and old_f > 0:
                # same rhythm: only the on-level may change
                on = (phase % 1.0) < self.params.pulse_on_fraction
                if on and d != old_d:
                    self._push(t, 0, m, d)
                return
            self._pulse_hz[m] = f
            self._pulse_ref[m] = (t, phase)
            self._pulse_gen[m] += 1
            self._schedule_pulse(m, t, phase)
        else:
            if old_f > 0:
                self._pulse_hz[m] = 0.0
                self._pulse_gen[m] += 1
            if d != self._target[m] or old_f > 0 or math.isnan(self._out[m]):
                self._push(t, 0, m, d)

    def _schedule_pulse(self, m: int, t: float, phase: float) -> None:
        """Set the pulse state at ``t`` (phase in cycles) and queue the next toggle."""
        f, q = self._pulse_hz[m], self.params.pulse_on_fraction
        frac = phase % 1.0
        on = frac < q - _EPS
        self._push(t, 0, m, self._frame_duty[m] if on else 0.0)
        nxt = (q - frac) if on else (1.0 - frac)
        self._push(t + nxt / f, 3, m, float(self._pulse_gen[m]))

    def _run(self, until: float, inclusive: bool) -> None:
        heap = self._heap
        while heap:
            t = heap[0][0]
            if t > until + _EPS or (not inclusive and t >= until - _EPS):
                break
            dirty: set[int] = set()
            while heap and heap[0][0] <= t + _EPS:
                _, _, kind, m, data = heapq.heappop(heap)
                if kind == 0:
                    self._target[m] = data
                    dirty.add(m)
                elif kind == 1:
                    dirty.add(m)
                elif kind == 2:
                    self._wake_at = None
                    dirty |= self._pending
                elif kind == 3 and int(data) == self._pulse_gen[m] and self._pulse_hz[m] > 0:
                    t0, ph0 = self._pulse_ref[m]
                    # snap to the nearest toggle phase to keep rounding from drifting
                    phase = ph0 + self._pulse_hz[m] * (t - t0)
                    q = self.params.pulse_on_fraction
                    k = math.floor(phase + _EPS)
                    cand = min((k, k + q, k + 1.0), key=lambda c: abs(c - phase))
                    self._schedule_pulse(m, t, cand)
            self._evaluate(t, dirty | self._pending)

    def _want(self, m: int, t: float) -> tuple[float, bool]:
        """(duty the motor should have now, whether that starts a kick)."""
        p = self.params
        tgt, o = self._target[m], self._out[m]
        if o > 0:
            if t < self._kick_until[m] - _EPS:
                return p.kick_duty, False
            if tgt <= 0 and t < self._t_on[m] + self._min_on - _EPS:
                return o, False
            return tgt, False
        if tgt > 0 and self._kick > 0 and tgt < p.kick_below:
            return p.kick_duty, True
        return tgt, False

    def _evaluate(self, t: float, motors: set[int]) -> None:
        changes = []
        for m in sorted(motors):
            want, kick = self._want(m, t)
            if want != self._out[m]:
                changes.append((m, want, kick))
        if not changes:
            self._pending = set()
            return
        if t < self._t_update + self._interval - _EPS:
            self._pending = {m for m, _, _ in changes}
            wake = self._t_update + self._interval
            if self._wake_at is None or self._wake_at > wake + _EPS:
                self._wake_at = wake
                self._push(wake, 2, -1)
            return
        self._pending = set()
        self._t_update = t
        for m, want, kick in changes:
            if kick:
                self._kick_until[m] = t + self._kick
                self._push(t + self._kick, 1, m)
            self._emit(t, m, want)

    def _emit(self, t: float, m: int, duty: float) -> None:
        o = self._out[m]
        if not o > 0 and duty > 0:
            self._t_on[m] = t
            if self._min_on > 0:
                self._push(t + self._min_on, 1, m)
        self._out[m] = duty
        self._rows.append((t, m, duty))


def render_schedule(cues: Iterable[Cues], params: BeltParams | None = None,
                    end_t: float | None = None) -> BeltSchedule:
    """The schedule of a stream of Cues (frames without haptics count as all motors off)."""
    return BeltRenderer(params).render(cues, end_t)
