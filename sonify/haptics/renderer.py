"""Belt rendering: HapticFrames at the frame rate -> a :class:`BeltSchedule` of motor changes.

A renderer never looks at depth: it takes the :class:`~sonify.cues.HapticFrame` of each frame
(``duty`` per motor 0..1, optional ``pulse_hz`` per motor, ``layout``) and produces the schedule a
belt driver plays: one row ``t_s,motor,duty`` per change of a motor's duty.

Actuator realism (all in :class:`~sonify.haptics.params.BeltParams`, the preset's ``[belt]`` table):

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
"""

from __future__ import annotations

import heapq
import math
from typing import Iterable

import numpy as np

from sonify.cues import Cues, HapticFrame
from sonify.errors import ParameterError
from sonify.haptics.params import BeltParams
from sonify.haptics.schedule import TIME_EPS, BeltSchedule, RowLog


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
        self._rows = RowLog()  # compact: 24 bytes a row, whatever the length of the stream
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

    def retune(self, params: BeltParams) -> None:
        """Shape the changes from now on with ``params`` (a preset switch: its kick, minimum
        on-time, update limit, duty steps, pulse fraction); motors, rows and timers carry on."""
        self.params = params
        self._min_on = params.min_on_ms / 1000.0
        self._kick = params.kick_ms / 1000.0
        self._interval = 1.0 / params.max_update_hz if params.max_update_hz > 0 else 0.0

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
            if len(self._rows):
                final = max(final, self._rows.max_t())
        t_s, motor, duty = self._rows.sorted_arrays()
        return BeltSchedule(t_s, motor, duty, self.motors,
                            self._first_layout(), float(self._t_first), final, p, tuple(self._layout_changes))

    def close(self, end_t: float | None = None) -> list[tuple[float, int, float]]:
        """:meth:`finish` for a live driver: the rows finishing added (the motors switched off at
        ``end_t``, held to their minimum on-time), in the order decided."""
        start = len(self._rows)
        self.finish(end_t)
        return self._rows[start:]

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
        on = frac < q - TIME_EPS
        self._push(t, 0, m, self._frame_duty[m] if on else 0.0)
        nxt = (q - frac) if on else (1.0 - frac)
        self._push(t + nxt / f, 3, m, float(self._pulse_gen[m]))

    def _run(self, until: float, inclusive: bool) -> None:
        heap = self._heap
        while heap:
            t = heap[0][0]
            if t > until + TIME_EPS or (not inclusive and t >= until - TIME_EPS):
                break
            dirty: set[int] = set()
            while heap and heap[0][0] <= t + TIME_EPS:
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
                    k = math.floor(phase + TIME_EPS)
                    cand = min((k, k + q, k + 1.0), key=lambda c: abs(c - phase))
                    self._schedule_pulse(m, t, cand)
            self._evaluate(t, dirty | self._pending)

    def _want(self, m: int, t: float) -> tuple[float, bool]:
        """(duty the motor should have now, whether that starts a kick)."""
        p = self.params
        tgt, o = self._target[m], self._out[m]
        if o > 0:
            if t < self._kick_until[m] - TIME_EPS:
                return p.kick_duty, False
            if tgt <= 0 and t < self._t_on[m] + self._min_on - TIME_EPS:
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
        if t < self._t_update + self._interval - TIME_EPS:
            self._pending = {m for m, _, _ in changes}
            wake = self._t_update + self._interval
            if self._wake_at is None or self._wake_at > wake + TIME_EPS:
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
