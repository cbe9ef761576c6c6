"""The belt in a live run: the offline belt renderer (:class:`sonify.haptics.renderer.BeltRenderer`:
minimum on-time, kick pulses, update-rate limit) fed by the pipeline, its rows sent as they are
decided to a driver (:mod:`sonify.live.belt_out`) and kept for ``--belt-record``.

Times are seconds since the first frame's capture, as an offline render's start at its first
frame: a scene played live gives the schedule ``sonify render --belt`` gives (each row later by at
most the pipeline's delay, well within a frame period). A frame's time is never before the rows
already sent (the belt thread advances the renderer on the wall clock between frames).

Safety, in the order things can fail:

- a bad frame (the encoder failed) is not fed: the motors keep the last good frame, as the audio
  keeps the last good cues;
- no frame fed for ``timeout_s`` (the sensor lost, the source or the pipeline stalled or dead):
  every motor off through the renderer (the haptics module has no sensor-lost pattern), until a
  frame comes back;
- the end of a file source: the schedule closes as offline (off one frame period after the last);
- :meth:`LiveBelt.stop` (a stop, Ctrl-C, SIGTERM, a crash of the session: called first, before the
  audio fades): every motor off at once, an ``off`` line, the port closed;
- sonify killed outright: the serial driver's own timeout (no line for 0.3 s: all off).
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sonify.haptics.params import BeltParams
from sonify.haptics.renderer import BeltRenderer
from sonify.haptics.schedule import BeltSchedule
from sonify.live.belt_out import KEEPALIVE_S

#: Seconds between the belt thread's turns (pulses, kick ends and minimum on-times fall due).
TICK_S = 0.005


class LiveBelt:
    """``driver``: an opened :mod:`sonify.live.belt_out` driver, or None (rows only recorded);
    ``params`` the starting preset's ``[belt]``; ``record`` the ``--belt-record`` CSV or None;
    ``timeout_s`` seconds without a frame before the motors go off; ``log`` one line each."""

    def __init__(self, driver: Any, params: BeltParams | None, record: str | None, timeout_s: float,
                 log: Callable[[str], None], clock: Callable[[], float] = time.perf_counter) -> None:
        self.driver, self.record, self.timeout_s, self.log, self.clock = driver, record, timeout_s, log, clock
        self.renderer = BeltRenderer(params)
        self.sent: list[tuple[float, int, float]] = []
        self.origin: float | None = None  # clock() of the first frame's capture: belt time 0
        self.lost = False
        self.closed = False
        self.counts = {"frames": 0, "rows": 0, "keepalives": 0, "sensor_lost": 0}
        self._lock = threading.Lock()
        self._t = -math.inf      # the renderer's time so far (frames and advances)
        self._last_frame = 0.0   # clock() of the last frame fed
        self._last_send = clock()
        self._said_error = False
        self._said_missing = False

    # --- the pipeline's side --------------------------------------------------------------------
    def feed(self, capture_t: float, haptic: Any, params: BeltParams | None = None) -> None:
        """One frame's HapticFrame (None: all motors off) captured at ``capture_t`` (clock()
        seconds); ``params``: the current preset's ``[belt]`` (a switch retunes the renderer)."""
        with self._lock:
            if self.closed:
                return
            if self.origin is None:
                self.origin = capture_t
            t = max(capture_t - self.origin, self._t + 1e-6 if self.counts["frames"] else 0.0)
            if params is not None and params != self.renderer.params:
                self.renderer.retune(params)
            self._t = t
            self._last_frame = self.clock()
            self.lost = False
            self.counts["frames"] += 1
            self._send(self.renderer.feed(t, haptic))

    def end_of_source(self) -> None:
        """The source has no more frames: close the schedule as offline (every motor off one
        median frame interval after the last frame)."""
        with self._lock:
            if not self.closed and self.origin is not None:
                self._send(self.renderer.close(None))
                self._finish()

    # --- the belt thread ------------------------------------------------------------------------
    def run(self, stop: threading.Event) -> None:
        """Every :data:`TICK_S`: rows falling due between frames, the sensor timeout, the
        keep-alive. Whatever ends it (``stop``, an error), the motors are switched off."""
        try:
            while not stop.wait(TICK_S) and not self.closed:
                self.tick()
        except Exception as e:  # noqa: BLE001 - a bug here must not stop the sound: said, motors off
            self.log(f"sonify: belt error ({type(e).__name__}: {e}); every motor is off, the audio goes on")
        finally:
            self.stop()

    def tick(self) -> None:
        with self._lock:
            if self.closed:
                return
            now = self.clock()
            if self.origin is not None:
                t = now - self.origin
                if t > self._t:
                    self._t = t
                    self._send(self.renderer.advance(t))
                if not self.lost and now - self._last_frame > self.timeout_s:
                    self.lost = True
                    self.counts["sensor_lost"] += 1
                    self._t += 1e-6
                    self._send(self.renderer.feed(self._t, None))  # every motor off
            if self.driver is not None and now - self._last_send >= KEEPALIVE_S:
                self.driver.keepalive()
                self.counts["keepalives"] += 1
                self._last_send = now

    # --- the main thread ------------------------------------------------------------------------
    def stop(self) -> None:
        """Every motor off now and the driver closed (idempotent; safe from any thread)."""
        with self._lock:
            if self.closed:
                return
            if self.origin is not None:
                end = max(self.clock() - self.origin, self._t)
                rows = self.renderer.close(end)
                if not self.renderer.params.off_at_end:  # live always ends with every motor off
                    rows += [(end, m, 0.0) for m in range(self.renderer.motors) if self._duty(m) > 0]
                self._send(rows)
            self._finish()

    def _finish(self) -> None:
        self.closed = True
        if self.driver is not None:
            self.driver.all_off()
            self.driver.close()

    def _duty(self, m: int) -> float:
        return next((d for _, mm, d in reversed(self.sent) if mm == m), 0.0)

    def _send(self, rows: list) -> None:
        if not rows:
            return
        self.sent.extend(rows)
        self.counts["rows"] += len(rows)
        if self.driver is not None:
            self._last_send = self.clock()
            ok = self.driver.rows(rows)
            if getattr(self.driver, "missing", 0) and not self._said_missing:
                self._said_missing = True
                self.log(f"sonify: warning: belt {self.driver.name}: the encoder drives {self.renderer.motors} "
                         "motors, more than the pins given; the motors beyond them are not driven")
            if not ok and not self._said_error:
                self._said_error = True
                self.log(f"sonify: warning: belt {self.driver.name} failed ({self.driver.error}); "
                         "no more rows are sent (its driver switches the motors off), the audio goes on")

    # --- the record -----------------------------------------------------------------------------
    def schedule(self) -> BeltSchedule:
        """The rows as sent, in the order sent (the same CSV as ``sonify render --belt``)."""
        a = np.array(self.sent, dtype=np.float64).reshape(-1, 3)
        end = float(a[:, 0].max()) if len(a) else 0.0
        return BeltSchedule(a[:, 0].copy(), a[:, 1].astype(np.int64), a[:, 2].copy(), self.renderer.motors,
                            self.renderer.layout or "linear", 0.0, end, self.renderer.params)

    def write_record(self) -> Path | None:
        """Write ``--belt-record`` (temporary, then renamed): None without one."""
        if self.record is None:
            return None
        from sonify.files import atomic_paths

        path = Path(self.record)
        with atomic_paths(path) as (tmp,):
            tmp.write_text(self.schedule().csv_text(), encoding="utf-8")
        return path

    def stats(self) -> dict[str, Any]:
        d = dict(self.counts)
        d["out"] = self.driver.name if self.driver is not None else None
        d["error"] = self.driver.error if self.driver is not None else None
        d["motors"] = self.renderer.motors
        d["rows_not_driven"] = getattr(self.driver, "missing", 0)  # motors beyond the GPIO pins
        return d
