"""The rendering side of a session (the audio callback live, the sample loop offline).

:class:`Mixer` takes the latest :class:`Handoff` at a block boundary (:meth:`AudioEngine.apply`),
crossfades to a new preset over ``CROSSFADE_MS`` and then announces it, and watches the clock: no
frame for ``timeout_s`` -> the voices fade out within ``LOST_FADE_MS`` and "sensor_lost" sounds,
repeating every ``lost_repeat_s`` until a frame returns ("sensor_resumed"). Quiet/muted -> a
heartbeat tick every ``heartbeat_s``. The mixer allocates nothing per block: preallocated
buffers, earcon waveforms made by the slots, a preallocated event and latency log.

Crossfades are linear (old·(1 − r) + new·r), so a mix of two limited engines never exceeds the
larger ceiling; volume is the engines' output gain, applied before their limiters: the ceiling
stays a hard cap whatever the volume.

Dependency direction: -> ``sonify.session.slots`` (Slot), the contracts. The conductor
(:mod:`sonify.session.conductor`) fills it; nothing here imports the conductor.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sonify.errors import ParameterError
from sonify.session.slots import Slot
from sonify.session.valuelog import ValueLog

CROSSFADE_MS = 50.0
LOST_FADE_MS = 50.0
VOLUME_RAMP_MS = 50.0
DEFAULT_TIMEOUT_S = 0.5
LOST_REPEAT_S = 2.0
HEARTBEAT_S = 2.0
_LOG = 4096
_LAT = 1 << 16


class Handoff:
    """What the pipeline hands the renderer for one frame (or one control change)."""

    __slots__ = ("seq", "slot", "prepared", "capture_t", "frame", "volume", "quiet", "announce", "events")

    def __init__(self, seq, slot, prepared, capture_t, frame, volume, quiet, announce, events):
        self.seq, self.slot, self.prepared, self.capture_t = seq, slot, prepared, capture_t
        self.frame, self.volume, self.quiet, self.announce, self.events = frame, volume, quiet, announce, events


class Mixer:
    """The rendering side of a session: see the module docstring. ``render`` is callback-safe."""

    def __init__(self, slots: list[Slot], start: int = 0, *, timeout_s: float = DEFAULT_TIMEOUT_S,
                 lost_repeat_s: float = LOST_REPEAT_S, heartbeat_s: float = HEARTBEAT_S, start_time: float = 0.0,
                 volume: float = 1.0) -> None:
        if not (math.isfinite(timeout_s) and 0.05 <= timeout_s <= 60):
            raise ParameterError(f"sensor timeout {timeout_s} s is not allowed: must be within 0.05..60 s")
        self.slots = slots
        self.sr = slots[0].engine.sr
        self.block = slots[0].engine.block
        self.timeout_s, self.lost_repeat_s, self.heartbeat_s = timeout_s, lost_repeat_s, heartbeat_s
        self.handoff: Handoff | None = None
        self.consumed = 0                  # seq of the last handoff taken
        self.pos = 0.0                     # samples rendered (a float, exact: no int allocated per block)
        self.cur, self.prev = start, -1
        self._xfade_len = max(1, int(round(CROSSFADE_MS * 1e-3 * self.sr)))
        self._xfade_pos = 0
        self._announce_pending = False
        self._announce_seq = 0
        self._lost_fade = max(1, int(round(LOST_FADE_MS * 1e-3 * self.sr)))
        self.lost = False
        self.lost_count = 0
        self._last_frame = start_time
        self._next_repeat = 0.0
        self._quiet = slots[start].quiet
        self._next_tick = start_time + heartbeat_s
        self._volume = volume
        self._fading = False
        self._ended = False
        for s in slots:
            s.engine.set_output_gain(volume, 0.0)
        self._ar = np.arange(1, self.block + 1, dtype=np.float32)
        self._w = np.zeros(self.block, dtype=np.float32)
        self._w2 = np.zeros(self.block, dtype=np.float32)
        self.log_pos = np.zeros(_LOG, dtype=np.int64)
        self.log_obj: list[Any] = [None] * _LOG
        self.log_wall = np.zeros(_LOG)     # the render's ``now`` (s) at each logged event
        self.wall_origin: float | None = None  # live: the first callback's wall time -> events' t_wall
        self._now = 0.0
        self.log_n = 0
        self.latency = ValueLog(256, _LAT // 256, wrap=False)  # the first 2^16 frames' (allocation-free)
        self._frames = 0.0                 # frames applied (a float, exact: no int allocated per frame)

    @property
    def frames(self) -> int:
        """Frames applied so far."""
        return int(self._frames)

    # --- called from the pipeline side ---------------------------------------------------------
    def submit(self, h: Handoff) -> bool:
        """Make ``h`` the latest handoff; True if it replaced one the renderer had not taken."""
        old = self.handoff
        self.handoff = h
        return old is not None and old.seq > self.consumed

    def restart_clock(self, now: float) -> None:
        """Count the sensor timeout (and the heartbeat) from ``now``: call just before audio starts."""
        self._last_frame = now
        self._next_tick = now + self.heartbeat_s

    def fade_out(self) -> None:
        """Fade everything to silence (end of session)."""
        self._fading = True

    # --- called from the rendering side (audio callback) -----------------------------------------
    def _log(self, what: Any) -> None:
        i = self.log_n
        if i < _LOG:
            self.log_pos[i] = self.pos
            self.log_obj[i] = what
            self.log_wall[i] = self._now
            self.log_n = i + 1

    def _take(self, h: Handoff, now: float, out_delay: float) -> None:
        self.consumed = h.seq
        if h.slot != self.cur:
            if self.prev >= 0:  # a switch during a crossfade: the older one goes at once
                self.slots[self.prev].engine.reset()
            self.prev, self.cur = self.cur, h.slot
            self.slots[self.cur].engine.reset()
            self._xfade_pos = 0
            self._announce_pending = True
            self._log(("preset", h.slot))
        elif h.announce != self._announce_seq:
            self.slots[self.cur].engine.play_earcon(self.slots[self.cur].waves["preset"])
            self._log(("announce", h.slot))
        self._announce_seq = h.announce
        if h.volume != self._volume and not self._ended:
            self._volume = h.volume
            for s in self.slots:
                s.engine.set_output_gain(h.volume, VOLUME_RAMP_MS)
        if h.quiet and not self._quiet:
            self._next_tick = now + self.heartbeat_s
        self._quiet = h.quiet
        engine = self.slots[self.cur].engine
        if h.frame:
            self._last_frame = now
            self._frames += 1.0
            if self.lost:
                self.lost = False
                engine.play_earcon(self.slots[self.cur].waves["sensor_resumed"])
                self._log(("sensor_resumed", None))
            self.latency.add(now + out_delay - h.capture_t)
        if h.prepared is not None:
            engine.apply(h.prepared)
            if h.events:
                self._log(h)

    def _watch(self, now: float) -> None:
        slot = self.slots[self.cur]
        if not self.lost and now - self._last_frame > self.timeout_s:
            self.lost = True
            self.lost_count += 1
            slot.engine.apply(slot.empty, ramp_samples=self._lost_fade)
            slot.engine.play_earcon(slot.waves["sensor_lost"])
            self._next_repeat = now + self.lost_repeat_s
            self._log(("sensor_lost", None))
        elif self.lost and now >= self._next_repeat:
            slot.engine.play_earcon(slot.waves["sensor_lost"])
            self._next_repeat = now + self.lost_repeat_s
            self._log(("sensor_lost", "repeat"))
        if self._quiet and now >= self._next_tick:
            slot.engine.play_earcon(slot.waves["heartbeat"])
            self._next_tick = now + self.heartbeat_s

    def render(self, n: int, out: np.ndarray, now: float, out_delay: float = 0.0) -> None:
        """Render the next ``n`` (<= block) samples into ``out`` ((n, 2) float32) at wall time
        ``now`` (offline: the audio time); ``out_delay``: seconds until they are heard."""
        self._now = now
        h = self.handoff
        if h is not None and h.seq != self.consumed:
            self._take(h, now, out_delay)
        if self._fading and not self._ended:
            self._ended = True
            for s in self.slots:
                s.engine.set_output_gain(0.0, LOST_FADE_MS)
        self._watch(now)
        cur = self.slots[self.cur].engine
        if self.prev < 0:
            cur.render(n, out)
        else:
            old = self.slots[self.prev].engine.render(n)
            cur.render(n, out)
            w, w2 = self._w[:n], self._w2[:n]
            np.add(self._ar[:n], self._xfade_pos, out=w)
            w *= 1.0 / self._xfade_len
            np.minimum(w, 1.0, out=w)
            np.subtract(1.0, w, out=w2)
            out[:, 0] *= w
            out[:, 1] *= w
            old[:, 0] *= w2
            old[:, 1] *= w2
            out += old
            self._xfade_pos += n
            if self._xfade_pos >= self._xfade_len:
                self.slots[self.prev].engine.reset()
                self.prev = -1
        if self._announce_pending and self.prev < 0:
            self._announce_pending = False
            cur.play_earcon(self.slots[self.cur].waves["preset"])
        self.pos += n

    # --- after the session ---------------------------------------------------------------------
    def events(self) -> list[dict]:
        """The event log as sidecar entries (``t`` = sample position / rate, s; live, with a
        ``wall_origin``, also ``t_wall``: wall seconds since it, which part ways with ``t`` when the
        device is not paced)."""
        out = []
        for i in range(self.log_n):
            t = round(int(self.log_pos[i]) / self.sr, 6)
            what = self.log_obj[i]
            n0 = len(out)
            if isinstance(what, Handoff):
                out.extend({**e.as_json(), "t": t} for e in what.events)
            elif what[0] in ("preset", "announce"):
                s = self.slots[what[1]]
                out.append({"name": "preset", "t": t, "index": s.number, "preset": s.name,
                            **({"repeat": True} if what[0] == "announce" else {})})
            else:
                out.append({"name": what[0], "t": t, **({"repeat": True} if what[1] == "repeat" else {})})
            if self.wall_origin is not None:
                for e in out[n0:]:
                    e["t_wall"] = round(float(self.log_wall[i]) - self.wall_origin, 6)
        return out

    def take_events(self) -> list[dict]:
        """The events logged so far (as :meth:`events`), emptying the log: a long offline render
        drains it as it goes, so nothing is lost to the log's fixed size. Not callback-safe."""
        n, out = self.log_n, self.events()
        self.log_n = 0
        self.log_obj[:n] = [None] * n
        return out

    def latencies(self) -> np.ndarray:
        return self.latency.kept().copy()


def percentiles(x: np.ndarray) -> dict[str, float | None]:
    """p50, p99 and max of ``x`` (in its units: the mixer's latencies are seconds), None when empty."""
    if not len(x):
        return {"p50": None, "p99": None, "max": None}
    return {"p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)), "max": float(np.max(x))}
