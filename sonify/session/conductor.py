"""A session: presets switchable at frame boundaries, safety cues, volume; the same live and offline.

Three parts, so that the audio callback only copies:

- :class:`Slot`: one switchable preset (its Resolved, encoder state and AudioEngine) or the
  built-in ``quiet`` preset (voices off, a heartbeat tick), with its earcons made in advance.
- :class:`Conductor` (the pipeline side, one thread): per frame, drains the remote's actions into
  the :class:`~sonify.remote.control.ControlState`, encodes the frame with the current preset, runs
  :meth:`AudioEngine.prepare` and hands the result over as one :class:`Handoff` (single slot,
  latest wins: an unconsumed handoff is replaced, its earcons carried into the new one).
- :class:`Mixer` (the rendering side: the audio callback live, the sample loop offline): takes the
  latest handoff at a block boundary (:meth:`AudioEngine.apply`), crossfades to a new preset over
  ``CROSSFADE_MS`` and then announces it, and watches the clock: no frame for ``timeout_s`` →
  the voices fade out within ``LOST_FADE_MS`` and "sensor_lost" sounds, repeating every
  ``lost_repeat_s`` until a frame returns ("sensor_resumed"). Quiet/muted → a heartbeat tick
  every ``heartbeat_s``. The mixer allocates nothing per block: preallocated buffers, earcon
  waveforms made by the slots, a preallocated event and latency log.

Crossfades are linear (old·(1 − r) + new·r), so a mix of two limited engines never exceeds the
larger ceiling; volume is the engines' output gain, applied before their limiters: the ceiling
stays a hard cap whatever the volume.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sonify.cues import Cues, Event
from sonify.errors import DeviceError, InputError, ParameterError
from sonify.remote.control import QUIET, ControlState, RemoteControl, RemoteMap
from sonify.audio.engine import AudioEngine, AudioParams, Prepared

CROSSFADE_MS = 50.0
LOST_FADE_MS = 50.0
VOLUME_RAMP_MS = 50.0
DEFAULT_TIMEOUT_S = 0.5
LOST_REPEAT_S = 2.0
HEARTBEAT_S = 2.0
_LOG = 4096
_LAT = 1 << 16


@dataclass
class Slot:
    """One preset of the session, 1-based ``number`` (what its announcement beeps)."""

    number: int
    name: str
    resolved: Any  # sonify.pipeline.Resolved, or None for the quiet preset
    engine: AudioEngine
    state: Any = None
    empty: Prepared | None = None
    waves: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def quiet(self) -> bool:
        return self.resolved is None


def load_prompt(path: str | Path, sr: int) -> np.ndarray:
    """A WAV prompt as mono float at ``sr`` (resampled if needed)."""
    import soundfile as sf
    from scipy.signal import resample_poly

    try:
        x, fs = sf.read(str(path), dtype="float64", always_2d=True)
    except (OSError, RuntimeError, sf.LibsndfileError) as e:
        raise InputError(f"{path}: not a readable WAV prompt ({e})") from None
    mono = x.mean(axis=1)
    if fs != sr:
        g = math.gcd(int(fs), int(sr))
        mono = resample_poly(mono, sr // g, int(fs) // g)
    if not mono.size or not np.any(mono):
        raise InputError(f"{path}: the prompt is empty or silent")
    return mono


def speak(text: str, sr: int) -> np.ndarray | None:
    """``text`` spoken by espeak-ng as mono at ``sr``; None when espeak-ng is not installed."""
    import shutil
    import subprocess
    import tempfile

    exe = shutil.which("espeak-ng")
    if exe is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "say.wav"
        try:
            subprocess.run([exe, "-w", str(out), text], check=True, capture_output=True, timeout=20)
        except (OSError, subprocess.SubprocessError) as e:
            raise DeviceError(f"espeak-ng failed to speak {text!r} ({e})") from None
        return load_prompt(out, sr)


def build_slots(names: list[str], overrides: list[str], block: int, rmap: RemoteMap | None = None,
                log: Callable[[str], None] | None = None) -> list[Slot]:
    """One slot per preset name (a shipped name, a .toml, or "quiet"); all share one sample rate.
    Announcements as the map says: beeps (default), a WAV prompt per preset, or espeak-ng."""
    from sonify.pipeline import resolve
    from sonify.preset import load_preset

    log = log or (lambda line: sys.stderr.write(line + "\n"))
    if not names:
        raise ParameterError("a session needs at least one preset")
    resolved = [None if n == QUIET else resolve(load_preset(n).with_overrides(overrides)) for n in names]
    real = [r for r in resolved if r is not None]
    audio = real[0].audio if real else AudioParams()
    rates = {r.audio.sample_rate for r in real}
    if len(rates) > 1:
        raise ParameterError(f"presets {', '.join(names)} differ in audio.sample_rate ({sorted(rates)}): "
                             "a live session runs at one rate")
    announce = rmap.announce if rmap is not None else "beeps"
    slots = []
    for i, (name, r) in enumerate(zip(names, resolved)):
        engine = AudioEngine(r.audio if r is not None else audio, block=block)
        number = i + 1
        if announce == "wav" and name in rmap.prompts:
            engine.set_earcon_waveform("preset", number, load_prompt(rmap.prompts[name], engine.sr))
        elif announce == "speech":
            spoken = speak(f"{number}, {Path(name).stem.replace('-', ' ')}", engine.sr)
            if spoken is None:
                if i == 0:
                    log("sonify: espeak-ng is not installed (apt-get install espeak-ng); announcing presets as beeps")
            else:
                engine.set_earcon_waveform("preset", number, spoken)
        slot = Slot(number=number, name=r.preset.name if r is not None else QUIET, resolved=r, engine=engine,
                    state=r.new_encoder_state() if r is not None else None)
        slot.empty = engine.prepare(Cues(0.0, ()))
        for kind, data in (("preset", {"index": number}), ("sensor_lost", {}), ("sensor_resumed", {}),
                           ("heartbeat", {})):
            slot.waves[kind] = engine.earcon(Event(kind, 0.0, data))
        slots.append(slot)
    return slots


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
        self.pos = 0                       # samples rendered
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
        self.log_n = 0
        self.latency = np.zeros(_LAT)
        self.latency_n = 0
        self.frames = 0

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
            self.frames += 1
            if self.lost:
                self.lost = False
                engine.play_earcon(self.slots[self.cur].waves["sensor_resumed"])
                self._log(("sensor_resumed", None))
            if self.latency_n < _LAT:
                self.latency[self.latency_n] = now + out_delay - h.capture_t
                self.latency_n += 1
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
        """The event log as sidecar entries (time = sample position / rate)."""
        out = []
        for i in range(self.log_n):
            t = round(int(self.log_pos[i]) / self.sr, 6)
            what = self.log_obj[i]
            if isinstance(what, Handoff):
                out.extend({**e.as_json(), "t": t} for e in what.events)
            elif what[0] in ("preset", "announce"):
                s = self.slots[what[1]]
                out.append({"name": "preset", "t": t, "index": s.number, "preset": s.name,
                            **({"repeat": True} if what[0] == "announce" else {})})
            else:
                out.append({"name": what[0], "t": t, **({"repeat": True} if what[1] == "repeat" else {})})
        return out

    def latencies(self) -> np.ndarray:
        return self.latency[: self.latency_n].copy()


class Conductor:
    """The pipeline side: remote actions at frame boundaries, encoding, prepare, handoff."""

    def __init__(self, slots: list[Slot], mixer: Mixer, state: ControlState, control: RemoteControl | None = None,
                 log: Callable[[str], None] | None = None) -> None:
        self.slots, self.mixer, self.state, self.control = slots, mixer, state, control
        self.log = log or (lambda line: sys.stderr.write(line + "\n"))
        self.seq = 0
        self.announce = 0
        self.counts = {"frames": 0, "replaced": 0, "errors": 0, "switches": 0}
        self._last: Handoff | None = None
        self._last_error_log = -math.inf
        self.haptic = None  # the HapticFrame of the last frame encoded (None: no belt, or belt off)

    def grid_params(self):
        """The [grid] of the current preset (the quiet preset: the first real one's)."""
        s = self.slots[self.state.index]
        if s.resolved is None:
            s = next((x for x in self.slots if x.resolved is not None), None)
            if s is None:
                from sonify.preset import GridParams
                return GridParams()
        return s.resolved.grid

    def actions(self) -> bool:
        """Apply the remote's pending actions; True if anything changed."""
        if self.control is None:
            return False
        changed = False
        for a in self.control.drain():
            what = self.state.apply(a)
            if what == "preset":
                self.counts["switches"] += 1
                slot = self.slots[self.state.index]
                if slot.state is not None:
                    slot.state = slot.resolved.new_encoder_state()
            elif what == "announce":
                self.announce += 1
            changed = changed or what is not None
        return changed

    def step(self, frame: tuple[float, Any] | None, force: bool = False) -> Handoff | None:
        """One pipeline step: ``frame`` = (capture_time_s, DepthGrid) or None (control only);
        hands over and returns a Handoff when there is something new."""
        changed = self.actions()
        if frame is None and not (changed or force):
            return None
        slot = self.slots[self.state.index]
        quiet = slot.quiet or self.state.muted
        prepared, events, capture_t = None, (), math.nan
        if frame is not None:
            capture_t, grid = frame
            self.counts["frames"] += 1
            self.haptic = None  # the belt's frame: off while quiet, muted or failing
            try:
                if slot.quiet:
                    prepared = slot.empty
                else:
                    cues = slot.resolved.encoder.encode(grid, slot.state)
                    events = cues.events
                    self.haptic = None if self.state.muted else cues.haptic
                    if self.state.muted:  # voices off; alerts still sound
                        cues = Cues(cues.t, (), None, cues.events)
                    prepared = slot.engine.prepare(cues)
            except Exception as e:  # a bug or bad frame must not silence the walker: count, log, go on
                self.counts["errors"] += 1
                now = time.monotonic()
                if now - self._last_error_log > 5.0:
                    self._last_error_log = now
                    self.log(f"sonify: pipeline error ({type(e).__name__}: {e}); audio continues "
                             f"({self.counts['errors']} so far)")
                return None
        last = self._last
        has_frame = frame is not None
        if last is not None and last.seq > self.mixer.consumed and last.slot == self.state.index:
            # the renderer has not taken the previous one: keep what it would have lost
            if not has_frame:  # a control change: the frame before it still stands
                prepared, capture_t, has_frame = last.prepared, last.capture_t, last.frame
            elif last.prepared is not None and last.prepared.waves:  # a newer frame: keep the earcons
                prepared = Prepared(prepared.keys, prepared.gains, prepared.columns,
                                    last.prepared.waves + prepared.waves, prepared.all_sound)
            events = tuple(last.events) + tuple(events)
        self.seq += 1
        h = Handoff(self.seq, self.state.index, prepared, capture_t, has_frame, self.state.volume_gain,
                    quiet, self.announce, events)
        if self.mixer.submit(h):
            self.counts["replaced"] += 1
        self._last = h
        return h


def session_presets(start: str, rmap: RemoteMap | None) -> tuple[list[str], int]:
    """The session's preset list (the map's, or just ``start``) and the start index; ``start`` is
    appended when the map does not list it."""
    names = list(rmap.presets) if rmap is not None and rmap.presets else []
    for i, n in enumerate(names):
        if n == start:
            return names, i
    return names + [start], len(names)


def percentiles(x: np.ndarray) -> dict[str, float | None]:
    if not len(x):
        return {"p50": None, "p99": None, "max": None}
    return {"p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)), "max": float(np.max(x))}
