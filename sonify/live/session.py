"""Live earphone guidance: source → encoder → AudioEngine → a sounddevice OutputStream.

Threads and what each may do:

- **source** (``sonify-source``): iterates the frame source, an iterator of
  ``(capture_time_s, DepthGrid)`` (``time.perf_counter()`` seconds of the capture) that ends
  cleanly when it has no more frames; it keeps only the latest frame (stale frames are dropped,
  never queued).
- **pipeline** (``sonify-pipeline``): takes the latest frame, applies the remote's actions at that
  frame boundary, encodes, prepares the engine's new state (everything that allocates) and hands it
  over through one slot (:class:`sonify.session.conductor.Conductor`). An exception here is logged, counted,
  and the audio goes on.
- **audio callback** (PortAudio's thread): :meth:`sonify.session.mixer.Mixer.render` only — take the
  latest handoff, copy it into the engine, render, watch the sensor timeout; then tee the block
  into a preallocated ring for ``--record`` and note the callback's load. No allocation of sample
  buffers, no lock, no logging, no I/O.
- **recorder** (``sonify-record``): drains the ring to disk as it fills (a
  :class:`sonify.audio.wav.WavStream` under a temporary name: an hour-long walk keeps nothing in
  memory); the WAV and its sidecar are published together when the session ends.
- **remote** (``sonify-midi``/``sonify-midi-script``): feeds MIDI messages to the RemoteControl.

Sources: ``scene:FILE`` (a scene gridded at the source's own times, paced by the wall clock, with
the current preset's [grid]), ``recording:FILE`` (a grid ``.npz``: a sequence plays at its own
timestamps, a single grid repeats at ``--fps``), and the stereo sources ``camera:N``/``camera:L,R``,
``video:FILE`` (side by side), ``pairs:DIR`` and ``recording:DIR`` (saved stereo frames), which run
the starting preset's stereo front end (:class:`sonify.inputs.live_source.StereoLiveSource`, ``--calib``).
"""

from __future__ import annotations

import math
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from sonify.errors import DeviceError, InputError, ParameterError
from sonify.grid import DepthGrid, load_grids
from sonify.session.conductor import Conductor
from sonify.session.mixer import DEFAULT_TIMEOUT_S, Mixer, percentiles
from sonify.session.slots import build_slots, session_presets

SOURCE_KINDS = ("camera", "video", "pairs", "scene", "recording")
STEREO_KINDS = ("camera", "video", "pairs")
DEFAULT_BLOCK = 256
DEFAULT_FPS = 30.0
_LOADS = 1 << 18
_RING_S = 4.0
SWITCH_INTERVAL_S = 0.0005


def import_sounddevice():
    """sounddevice with PortAudio, or a one-line DeviceError saying what to install."""
    try:
        import sounddevice as sd
    except OSError as e:  # the wheel bundles no PortAudio on Linux
        raise DeviceError(f"live audio needs the PortAudio library: apt-get install libportaudio2 ({e})") from None
    except ImportError:
        raise DeviceError("live audio needs sounddevice: pip install sounddevice") from None
    return sd


def list_devices() -> list[str]:
    """One line per output device: index, name, host API, channels, default rate."""
    sd = import_sounddevice()
    apis = sd.query_hostapis()
    lines = []
    try:
        default_out = sd.default.device[1]
    except (TypeError, IndexError):
        default_out = sd.default.device
    for d in sd.query_devices():
        if d["max_output_channels"] > 0:
            mark = " (default)" if d["index"] == default_out else ""
            lines.append(f"{d['index']}: {d['name']} [{apis[d['hostapi']]['name']}], {d['max_output_channels']} out, "
                         f"{d['default_samplerate']:g} Hz{mark}")
    return lines


# --- sources -----------------------------------------------------------------------------------------

class _Paced:
    """Base of file sources: frames at their own times, paced by the wall clock; a frame that is
    already late when its turn comes is skipped in favour of the newest one that is due."""

    identity: dict[str, Any]

    def __init__(self, clock: Callable[[], float] = time.perf_counter) -> None:
        self.clock = clock
        self._stop = threading.Event()

    def close(self) -> None:
        self._stop.set()

    def _count(self) -> int:
        raise NotImplementedError

    def _time(self, i: int) -> float:  # frame i's time relative to the start
        raise NotImplementedError

    def _due(self, elapsed: float, i: int) -> int:
        """The newest frame due at ``elapsed`` (at least ``i``)."""
        n = self._count()
        while i + 1 < n and self._time(i + 1) <= elapsed:
            i += 1
        return i

    def _frame(self, i: int, t: float) -> DepthGrid:
        raise NotImplementedError

    def __iter__(self) -> Iterator[tuple[float, DepthGrid]]:
        start = self.clock()
        n = self._count()
        i = 0
        while i < n and not self._stop.is_set():
            wait = start + self._time(i) - self.clock()
            if wait > 0:
                if self._stop.wait(wait):
                    return
            else:
                i = self._due(self.clock() - start, i)
            t = self._time(i)
            yield start + t, self._frame(i, t)
            i += 1


class _Regular(_Paced):
    """Frames every 1/fps for duration_s (None: until closed)."""

    fps: float
    duration_s: float | None

    def _count(self) -> int:
        return int(math.ceil(self.duration_s * self.fps - 1e-9)) if self.duration_s else 2 ** 62

    def _time(self, i: int) -> float:
        return i / self.fps

    def _due(self, elapsed: float, i: int) -> int:
        return max(i, min(self._count() - 1, int(elapsed * self.fps + 1e-9)))


class SceneSource(_Regular):
    """``scene:FILE``: the scene's exact grid at ``fps``, gridded with ``grid_params()`` (the
    current preset's [grid]) for ``duration_s`` (default: the scene's own)."""

    def __init__(self, path: str | Path, grid_params: Callable[[], Any], fps: float = DEFAULT_FPS,
                 duration_s: float | None = None, clock: Callable[[], float] = time.perf_counter) -> None:
        from sonify.files import sha256_file
        from sonify.scene import Scene

        super().__init__(clock)
        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: no such scene file")
        self.scene = Scene.load(path)
        self.grid_params, self.fps = grid_params, fps
        self.duration_s = self.scene.duration_s if duration_s is None else duration_s
        self.identity = {"kind": "scene", "path": str(path), "sha256": sha256_file(path), "fps": fps}

    def _frame(self, i: int, t: float) -> DepthGrid:
        g = self.grid_params()
        return self.scene.grid(g.rows, g.cols, t, supersample=g.supersample, min_height_m=g.min_height_m)


class RecordingSource(_Regular):
    """``recording:FILE``: a grid ``.npz``; a sequence at its own timestamps (relative to the
    first), a single grid repeated at ``fps`` for ``duration_s`` (default: until stopped)."""

    def __init__(self, path: str | Path, fps: float = DEFAULT_FPS, duration_s: float | None = None,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        from sonify.files import sha256_file

        super().__init__(clock)
        path = Path(path)
        if path.suffix.lower() != ".npz":
            raise InputError(f"{path}: a recording is a grid file (.npz)")
        self.grids = load_grids(path)
        self.fps, self.duration_s = fps, duration_s
        self.identity = {"kind": "recording", "path": str(path), "sha256": sha256_file(path),
                         "frames": len(self.grids)}

    def _count(self) -> int:
        return len(self.grids) if len(self.grids) > 1 else super()._count()

    def _time(self, i: int) -> float:
        return self.grids[i].t - self.grids[0].t if len(self.grids) > 1 else i / self.fps

    def _due(self, elapsed: float, i: int) -> int:
        return _Paced._due(self, elapsed, i) if len(self.grids) > 1 else super()._due(elapsed, i)

    def _frame(self, i: int, t: float) -> DepthGrid:
        return self.grids[i] if len(self.grids) > 1 else self.grids[0].replace(t=t)


def parse_source(spec: str) -> tuple[str, str]:
    kind, sep, target = spec.partition(":")
    if not sep or kind not in SOURCE_KINDS or not target:
        raise ParameterError(f"--source {spec!r} is not allowed: must be one of "
                             + ", ".join(f"{k}:..." for k in SOURCE_KINDS) + " (e.g. camera:0, scene:street.toml)")
    return kind, target


def open_source(spec: str, grid_params: Callable[[], Any], fps: float = DEFAULT_FPS,
                duration_s: float | None = None, *, preset: str = "visual-system", overrides: Any = (),
                calib: str | None = None):
    """The frame source named by a ``--source`` spec (see the module docstring). Stereo sources
    (``camera:``, ``video:``, ``pairs:``, ``recording:DIR``) run the front end of ``preset``."""
    kind, target = parse_source(spec)
    if kind == "scene":
        return SceneSource(target, grid_params, fps, duration_s)
    if kind == "recording" and not Path(target).is_dir():
        return RecordingSource(target, fps, duration_s)
    from sonify.inputs.live_source import StereoLiveSource

    return StereoLiveSource(spec, preset, list(overrides), calib, fps, duration_s)


# --- the live session ----------------------------------------------------------------------------------

@dataclass
class LiveOptions:
    source: str = ""
    preset: str = "visual-system"
    overrides: list[str] = field(default_factory=list)
    midi: str | None = None
    remote_map: str | None = None
    remote_script: str | None = None
    device: Any = None
    block: int = DEFAULT_BLOCK
    duration_s: float | None = None
    record: str | None = None
    stats: str | None = None
    calib: str | None = None
    fps: float = DEFAULT_FPS
    timeout_s: float = DEFAULT_TIMEOUT_S
    latency: Any = "low"


class LiveSession:
    """Everything a live run holds; :meth:`run` blocks until the end (duration, end of a file
    source, Ctrl-C) and returns the stats. ``source``/``port`` replace the ones the options name
    (tests: any iterator of (capture_time_s, DepthGrid), an in-memory MIDI port)."""

    def __init__(self, opts: LiveOptions, *, source: Any = None, port: Any = None,
                 log: Callable[[str], None] | None = None, on_start: Callable[[Any], None] | None = None) -> None:
        from sonify.remote.map import RemoteMap
        from sonify.remote.script import MidiScript

        self.opts = o = opts
        self.log = log or (lambda line: sys.stderr.write(line + "\n"))
        if not (isinstance(o.block, int) and 16 <= o.block <= 8192):
            raise ParameterError(f"--block {o.block} is not allowed: must be 16..8192 samples")
        if o.duration_s is not None and not (math.isfinite(o.duration_s) and 0 < o.duration_s <= 24 * 3600):
            raise ParameterError(f"--duration {o.duration_s} is not allowed: must be > 0 s and <= 24 h")
        if not (math.isfinite(o.fps) and 0 < o.fps <= 240):
            raise ParameterError(f"--fps {o.fps} is not allowed: must be > 0 and <= 240")
        for path, suffix, what in ((o.record, ".wav", "--record"), (o.stats, ".json", "--stats")):
            if path is not None:
                p = Path(path)
                if p.suffix.lower() != suffix:
                    raise ParameterError(f"{path}: {what} must end in {suffix}")
                if not p.parent.is_dir():
                    raise InputError(f"{path}: output folder {p.parent} does not exist")
        if o.record is not None and o.stats is not None and Path(o.stats).resolve() == Path(o.record).with_suffix(".json").resolve():
            raise ParameterError(f"--stats {o.stats} would overwrite the sidecar of --record {o.record}: choose another name")
        remote = o.midi is not None or o.remote_script is not None or port is not None or o.remote_map is not None
        self.rmap = (RemoteMap.load(o.remote_map) if o.remote_map else RemoteMap.default()) if remote else None
        self.script = MidiScript(o.remote_script) if o.remote_script else None
        if o.midi is not None and port is None:
            from sonify.remote.ports import list_midi_inputs

            list_midi_inputs()  # no MIDI backend at all: say so now, before any sound
        # the source first (its errors need no audio device), gridded with the current preset
        self.source = source if source is not None else open_source(
            o.source, lambda: self.conductor.grid_params(), o.fps, o.duration_s, preset=o.preset,
            overrides=o.overrides, calib=o.calib)
        try:
            self._setup(o, port, on_start)
        except BaseException:
            if hasattr(self.source, "close"):
                self.source.close()
            raise

    def _setup(self, o: LiveOptions, port: Any, on_start: Callable[[Any], None] | None) -> None:
        from sonify.remote.control import ControlState, RemoteControl
        from sonify.remote.map import QUIET

        self.sd = import_sounddevice()
        names, start = session_presets(o.preset, self.rmap)
        self.slots = build_slots(names, o.overrides, o.block, self.rmap, self.log)
        self.start = start
        self.sr = self.slots[0].engine.sr
        self.control = RemoteControl(self.rmap, len(names)) if self.rmap is not None else None
        quiet = names.index(QUIET) if QUIET in names else None
        self.state = (ControlState.for_map(self.rmap, len(names), start, quiet) if self.rmap is not None
                      else ControlState(n_presets=len(names), index=start))
        self.t0 = time.perf_counter()
        self.mixer = Mixer(self.slots, start, timeout_s=o.timeout_s, start_time=self.t0)
        self.conductor = Conductor(self.slots, self.mixer, self.state, self.control, self.log)
        self.port = port
        self.on_start = on_start
        # callback-side state, all preallocated
        self.t_start: float | None = None
        self.underruns = 0
        self.callback_errors = 0
        self.last_callback_error: Exception | None = None
        self.callbacks = 0
        self.loads = np.zeros(_LOADS)
        self._inv_period = self.sr / o.block
        self._ring = np.zeros((int(_RING_S * self.sr) // o.block * o.block, 2), dtype=np.float32)
        self._ring_w = 0
        self._ring_r = 0
        self._record = o.record is not None
        self._writer = None  # a WavStream while recording: blocks go to disk as they come
        self.record_overflow = 0
        self._out_delay = 0.0
        # the other threads
        self._stop = threading.Event()
        self._frame_lock = threading.Lock()
        self._frame_ready = threading.Event()
        self._latest: tuple[float, DepthGrid] | None = None
        self._last_frame_wall = 0.0
        self.counts = {"source_frames": 0, "dropped_at_source": 0, "source_errors": 0, "pipeline_errors": 0}
        self.source_ended = False
        self._threads: list[threading.Thread] = []

    # --- the audio callback -----------------------------------------------------------------------
    def _callback(self, outdata, frames, time_info, status) -> None:
        t = time.perf_counter()
        if self.t_start is None:
            self.t_start = t
        if status.output_underflow:
            self.underruns += 1
        delay = time_info.outputBufferDacTime - time_info.currentTime
        if not 0.0 <= delay < 1.0:
            delay = self._out_delay
        block = self.opts.block
        mixer = self.mixer
        try:
            if frames <= block:
                mixer.render(frames, outdata, t, delay)
            else:  # PortAudio gave more than asked for: render it in pieces
                for a in range(0, frames, block):
                    mixer.render(min(block, frames - a), outdata[a:a + block], t, delay)
        except Exception as e:  # a bug must not stop the stream: count it, the main thread logs it
            outdata.fill(0.0)
            self.callback_errors += 1
            self.last_callback_error = e
        if self._record:
            ring = self._ring
            size = len(ring)
            i = self._ring_w % size
            m = min(frames, size - i)
            ring[i:i + m] = outdata[:m]
            if m < frames:
                ring[:frames - m] = outdata[m:frames]
            self._ring_w += frames
        k = self.callbacks
        self.loads[k % _LOADS] = (time.perf_counter() - t) * self._inv_period * (block / frames if frames else 1.0)
        self.callbacks = k + 1

    # --- threads ------------------------------------------------------------------------------------
    def _source_loop(self) -> None:
        try:
            for item in self.source:
                if self._stop.is_set():
                    break
                with self._frame_lock:
                    if self._latest is not None:
                        self.counts["dropped_at_source"] += 1
                    self._latest = item
                self.counts["source_frames"] += 1
                self._frame_ready.set()
        except Exception as e:
            self.counts["source_errors"] += 1
            self.log(f"sonify: source {self.opts.source or 'given'} failed ({type(e).__name__}: {e}); "
                     "frames stopped (the sensor-lost cue will sound)")
        self.source_ended = True
        self._frame_ready.set()

    def _pipeline_loop(self) -> None:
        while not self._stop.is_set():
            self._frame_ready.wait(0.1)
            self._frame_ready.clear()
            with self._frame_lock:
                item, self._latest = self._latest, None
            try:
                if item is not None:
                    self._last_frame_wall = time.perf_counter()
                    self.conductor.step(item)
                elif time.perf_counter() - self._last_frame_wall >= 0.1:
                    self.conductor.step(None)  # no frames: remote actions still take effect
            except Exception as e:  # Conductor already catches encoder errors; this is the last net
                self.counts["pipeline_errors"] += 1
                self.log(f"sonify: pipeline error ({type(e).__name__}: {e}); audio continues")

    def _record_loop(self) -> None:
        size = len(self._ring)
        while True:
            stopping = self._stop.is_set()
            w = self._ring_w
            r = self._ring_r
            if w - r > size:
                self.record_overflow += w - r - size
                self._writer.write(np.zeros((w - r - size, 2), np.float32))
                r = w - size
            while r < w:
                i = r % size
                m = min(w - r, size - i)
                self._writer.write(self._ring[i:i + m])
                r += m
            self._ring_r = r
            if stopping:
                return
            self._stop.wait(0.05)

    def _clock(self) -> float:
        return time.perf_counter() - self.t_start if self.t_start is not None else -1.0

    def _start_remote(self) -> None:
        from sonify.remote.ports import PortReader, list_midi_inputs, open_midi_input

        if self.port is not None:
            self._reader = PortReader(lambda: self.port, self.control, log=self.log).start()
        elif self.opts.midi is not None:
            name = self.opts.midi
            self._reader = PortReader(lambda: open_midi_input(name), self.control, log=self.log,
                                      present=lambda: any(name.lower() in n.lower() for n in list_midi_inputs())).start()
        if self.script is not None:
            self._threads.append(self.script.play(self.control, self._clock, self._stop))

    # --- running ------------------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        sd = self.sd
        o = self.opts
        self._reader = None
        try:
            stream = sd.OutputStream(samplerate=self.sr, blocksize=o.block, device=o.device, channels=2,
                                     dtype="float32", callback=self._callback, latency=o.latency)
        except (sd.PortAudioError, ValueError, TypeError) as e:
            raise DeviceError(f"audio device {o.device if o.device is not None else '(default)'}: {e}; "
                              "see sonify live --list-devices") from None
        self._out_delay = float(stream.latency)
        info = sd.query_devices(stream.device)
        self.device_name = f"{info['name']} [{sd.query_hostapis(info['hostapi'])['name']}]"
        if self._record:
            from sonify.audio.wav import WavStream

            self._writer = WavStream(self.opts.record, self.sr)
        try:
            return self._run(stream)
        except BaseException:
            if self._writer is not None:  # no half-written recording is left behind
                self._writer.abort()
            raise

    def _run(self, stream) -> dict[str, Any]:
        for target, name in ((self._source_loop, "sonify-source"), (self._pipeline_loop, "sonify-pipeline")) + (
                ((self._record_loop, "sonify-record"),) if self._record else ()):
            th = threading.Thread(target=target, name=name, daemon=True)
            self._threads.append(th)
        if self.on_start is not None:
            self.on_start(self)
        interrupted = self._interrupted = False
        self.mixer.restart_clock(time.perf_counter())  # the sensor timeout counts from the start
        restore = _sigterm_as_interrupt()
        # The callback needs the GIL within a fraction of a block: by default a busy thread keeps
        # it up to 5 ms (a 256-sample block is 5.3 ms at 48 kHz), so hand it over sooner.
        switch = sys.getswitchinterval()
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        try:
            self._play(stream)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            sys.setswitchinterval(switch)
            restore()
        interrupted = interrupted or self._interrupted
        self._stop.set()
        self.source.close() if hasattr(self.source, "close") else None
        if self._reader is not None:
            self._reader.stop()
        for th in self._threads:
            th.join(timeout=2.0)
        stats = self.stats(interrupted)
        self._write(stats)
        return stats

    def _play(self, stream) -> None:
        o = self.opts
        self._interrupted = False
        with stream:
            for th in self._threads:
                th.start()
            try:
                while self.t_start is None and stream.active:
                    time.sleep(0.002)
                if self.control is not None:
                    self._start_remote()
                logged = 0
                while stream.active:
                    if self.callback_errors != logged:
                        logged = self.callback_errors
                        e = self.last_callback_error
                        self.log(f"sonify: audio callback error ({type(e).__name__}: {e}); {logged} so far")
                    elapsed = self._clock()
                    if o.duration_s is not None:
                        if elapsed >= o.duration_s:
                            break
                    elif self.source_ended and self._latest is None and elapsed >= 0:
                        time.sleep(0.3)  # let the last frame sound
                        break
                    time.sleep(0.01)
            except KeyboardInterrupt:
                self._interrupted = True
            # fade out, then stop: nothing ends on a click
            try:
                at = self.mixer.pos
                self.mixer.fade_out()
                deadline = time.perf_counter() + 1.0
                while self.mixer.pos < at + int(0.08 * self.sr) + o.block and time.perf_counter() < deadline:
                    time.sleep(0.005)
            except KeyboardInterrupt:
                self._interrupted = True

    def stats(self, interrupted: bool = False) -> dict[str, Any]:
        n = min(self.callbacks, _LOADS)
        lat = self.mixer.latencies()
        return {
            "sample_rate": self.sr, "block": self.opts.block, "block_period_ms": round(1000 * self.opts.block / self.sr, 3),
            "device": getattr(self, "device_name", None), "output_latency_s": round(self._out_delay, 6),
            "audio_s": round(self.mixer.pos / self.sr, 3),
            "wall_s": round(self._clock(), 3) if self.t_start is not None else 0.0,
            "callbacks": self.callbacks, "underruns": self.underruns, "callback_errors": self.callback_errors,
            "callback_load": percentiles(self.loads[:n]), "callback_load_of_last": n,
            "latency_s": percentiles(lat),
            "frames": {"source": self.counts["source_frames"], "applied": self.mixer.frames,
                       "dropped_at_source": self.counts["dropped_at_source"],
                       "replaced_before_played": self.conductor.counts["replaced"]},
            "errors": {"source": self.counts["source_errors"],
                       "pipeline": self.counts["pipeline_errors"] + self.conductor.counts["errors"]},
            "sensor_lost": self.mixer.lost_count,
            "preset": {"start": self.slots[self.start].name, "end": self.slots[self.state.index].name,
                       "switches": self.conductor.counts["switches"]},
            "remote": dict(self.control.counts) if self.control is not None else None,
            "remote_port": dict(self._reader.counts) if getattr(self, "_reader", None) is not None else None,
            "record_overflow_samples": self.record_overflow,
            "interrupted": interrupted,
        }

    def _write(self, stats: dict[str, Any]) -> None:
        from sonify.files import write_json
        from sonify.render.offline import Rendered
        from sonify.inputs.timeline import Timeline
        from sonify.render.sidecar import make_sidecar
        if self._record:
            writer = self._writer
            audio = np.zeros((0, 2), np.float32)  # the samples are on disk already
            resolved = next(s.resolved for s in self.slots[self.start:] + self.slots if s.resolved is not None) \
                if any(s.resolved is not None for s in self.slots) else None
            rendered = Rendered(audio=audio, sample_rate=self.sr, events=self.mixer.events(),
                                frames=self.mixer.frames, limited_blocks=sum(s.engine.limited_blocks for s in self.slots))
            timeline = Timeline(grids=lambda: iter(()), t0=0.0, duration_s=writer.frames / self.sr,
                                identity=getattr(self.source, "identity", {"kind": "given"}))
            sidecar = make_sidecar(resolved, timeline, rendered, seed=None) if resolved is not None else {}
            sidecar["live"] = {"source": self.opts.source, "presets": [{"index": s.number, "name": s.name} for s in self.slots],
                               "remote_map": self.rmap.origin if self.rmap is not None else None,
                               "remote_script": self.opts.remote_script, "midi": self.opts.midi, "stats": stats}
            if sidecar:
                sidecar.update(channels=2, peak_dbfs=_db_or_none(writer.peak_dbfs()), rms_dbfs=_db_or_none(writer.rms_dbfs()))
            writer.finish(sidecar)
        if self.opts.stats is not None:
            write_json(self.opts.stats, stats)


def _db_or_none(x: float) -> float | None:
    return round(x, 3) if math.isfinite(x) else None


def _sigterm_as_interrupt() -> Callable[[], None]:
    """While live audio plays, SIGTERM (a service manager stopping us) ends it like Ctrl-C:
    faded out, files written. Returns the function that restores the old handler."""
    import signal

    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def handler(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    return lambda: signal.signal(signal.SIGTERM, old)


def run_live(opts: LiveOptions, **kwargs) -> dict[str, Any]:
    return LiveSession(opts, **kwargs).run()
