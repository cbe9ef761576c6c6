"""Live earphone guidance: source → encoder → AudioEngine → a sounddevice OutputStream.

Threads and what each may do:

- **source** (``sonify-source``): iterates the frame source (:mod:`sonify.live.sources`, or any
  iterator of ``(capture_time_s, DepthGrid)``): a stereo source runs its front end here, on the
  newest frame its own capture thread holds (:class:`sonify.inputs.live_source.StereoLiveSource`).
  Frames are dropped, never queued: a grid too old when ready is dropped (:mod:`sonify.live.frames`),
  and of the grids ready only the latest waits for the pipeline (``dropped_at_source``).
- **pipeline** (``sonify-pipeline``): takes the latest frame, applies the remote's actions at that
  frame boundary, encodes, prepares the engine's new state (everything that allocates) and hands it
  over through one slot (:class:`sonify.session.conductor.Conductor`). An exception here is logged,
  counted, and the audio goes on.
- **audio callback** (PortAudio's thread): :meth:`sonify.session.mixer.Mixer.render` only — take the
  latest handoff, copy it into the engine, render, watch the sensor timeout; then tee the block
  for ``--record`` (:class:`sonify.live.recorder.Recorder`) and note the callback's load. No
  allocation of sample buffers, no lock, no logging, no I/O.
- **recorder** (``sonify-record``): drains the recording's ring to disk as it fills.
- **belt** (``sonify-belt``, with ``--belt-out``/``--belt-record``): the offline belt renderer fed
  by the pipeline, rows sent to the driver as they fall due, motors off on a sensor timeout and at
  once on any stop (:mod:`sonify.live.belt`).
- **remote** (``sonify-midi``/``sonify-midi-script``): feeds MIDI messages to the RemoteControl
  (:mod:`sonify.remote.ports`, :mod:`sonify.remote.script`).

The options are checked first (:meth:`sonify.live.options.LiveOptions.check`), then the source
opened, then the presets, then the audio device (:mod:`sonify.live.devices`): a mistake is reported
before any sound. While audio plays, SIGTERM, SIGHUP and SIGQUIT end the run like Ctrl-C
(:mod:`sonify.live.realtime`): faded out, files written; from the stop until the files are
written the terminating signals are held (a second Ctrl-C cannot lose the recording) and the
ones that arrived are listed in ``stats["signals"]`` (the command then exits 128 + N, unless the
only one was a Ctrl-C: the documented way to stop).
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from typing import Any, Callable

import numpy as np

from sonify.audio.engine import oscillator_limits
from sonify.audio.limiter import limiter_stats
from sonify.errors import DeviceError
from sonify.files import write_json
from sonify.grid import DepthGrid
from sonify.interrupts import held, take_pending
from sonify.interrupts import name as signal_name
from sonify.live.belt import LiveBelt
from sonify.live.devices import import_sounddevice, open_output
from sonify.live.frames import FrameLog
from sonify.live.grid_record import GridRecorder
from sonify.live.options import LiveOptions
from sonify.live.realtime import fed, is_realtime, main_below_audio, realtime_main_thread, thread_policy
from sonify.live.recorder import Recorder, live_sidecar
from sonify.live.remote_log import LoggedState
from sonify.live.sources import open_source
from sonify.remote.control import ControlState, RemoteControl
from sonify.remote.map import QUIET, RemoteMap
from sonify.remote.ports import PortReader, list_midi_inputs, open_midi_input
from sonify.remote.script import MidiScript
from sonify.session.conductor import Conductor
from sonify.session.mixer import Mixer, percentiles
from sonify.session.slots import build_slots, session_presets
from sonify.session.valuelog import ValueLog

#: Underruns whose times the stats list (``underrun_at_s``: at the start, the end, or all along).
_FIRST_UNDERRUNS = 16
#: A device is called unpaced once its audio clock runs this many times ahead of the wall clock
#: (plus UNPACED_SLACK_S, s, for the output buffer filling at the start): the ALSA null device
#: consumes ~250 s of audio per second; a paced device stays within its latency of 1x.
UNPACED_RATIO = 2.0
UNPACED_SLACK_S = 0.5
#: Seconds of wall time within which an unpaced device is refused (without ``--allow-unpaced``);
#: the ALSA null device shows itself within milliseconds, a paced one never does.
UNPACED_REFUSE_S = 1.0


class LiveSession:
    """Everything a live run holds; :meth:`run` blocks until the end (duration, end of a file
    source, Ctrl-C, SIGTERM) and returns the stats. ``source``/``port`` replace the ones the
    options name (tests: any iterator of (capture_time_s, DepthGrid), an in-memory MIDI port)."""

    def __init__(self, opts: LiveOptions, *, source: Any = None, port: Any = None,
                 log: Callable[[str], None] | None = None, on_start: Callable[[Any], None] | None = None) -> None:
        self.opts = o = opts
        self.log = log or (lambda line: sys.stderr.write(line + "\n"))
        o.check()
        remote = o.remote or port is not None
        self.rmap = (RemoteMap.load(o.remote_map) if o.remote_map else RemoteMap.default()) if remote else None
        self.script = MidiScript(o.remote_script) if o.remote_script else None
        if o.midi is not None and port is None:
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
        self.sd = import_sounddevice()
        names, start = session_presets(o.preset, self.rmap)
        self.slots = build_slots(names, o.overrides, o.block, self.rmap, self.log)
        self.start = start
        self.sr = self.slots[0].engine.sr
        self.control = RemoteControl(self.rmap, len(names)) if self.rmap is not None else None
        quiet = names.index(QUIET) if QUIET in names else None
        self.state = (ControlState.for_map(self.rmap, len(names), start, quiet) if self.rmap is not None
                      else ControlState(n_presets=len(names), index=start))
        if self.rmap is not None:  # every remote action said on stderr, one line each
            self.state = LoggedState.of(self.state, [s.name for s in self.slots], self.log)
        self.t0 = time.perf_counter()
        self.mixer = Mixer(self.slots, start, timeout_s=o.timeout_s, start_time=self.t0)
        self.conductor = Conductor(self.slots, self.mixer, self.state, self.control, self.log)
        self.port = port
        self.on_start = on_start
        # callback-side state, all preallocated
        self.t_start: float | None = None
        self.audio_policy: tuple[int, int] | None = None  # the audio thread's (policy, priority), first callback
        self.workers_realtime: dict[str, bool] = {}  # thread -> real-time just below the audio (realtime.fed)
        self.underruns = 0
        self.underrun_at = np.zeros(_FIRST_UNDERRUNS)  # wall seconds from the first callback, the first ones
        self.callback_errors = 0
        self.last_callback_error: Exception | None = None
        self.callbacks = 0.0
        self.loads = ValueLog(512, 512)  # the last 2^18 callbacks' loads (23 minutes of 256-sample blocks)
        self._inv_period = self.sr / o.block
        self.recorder = Recorder(o.record, self.sr, o.block) if o.record is not None else None
        self._rec_cap: float | None = None  # --allow-unpaced: samples teed ahead of the wall clock at most
        self.grid_rec = GridRecorder(o.record_grids) if o.record_grids is not None else None
        self.belt: LiveBelt | None = None
        self._out_delay = 0.0
        # the other threads
        self._stop = threading.Event()
        self._frame_lock = threading.Lock()
        self._frame_ready = threading.Event()
        self._latest: tuple[float, DepthGrid] | None = None
        self._last_frame_wall = 0.0
        self.counts = {"source_frames": 0, "dropped_at_source": 0, "source_errors": 0, "pipeline_errors": 0}
        self.frame_log = FrameLog(self.source, o.fps)
        self.warnings = {"unpaced": 0, "record_behind": 0}  # warning lines written, by kind
        self._overflow_warned = 0  # recorder.overflow when the last record_behind line was written
        self.source_ended = False
        self.signals: list[int] = []  # the terminating signals that arrived, in order (sonify.interrupts)
        self._threads: list[threading.Thread] = []

    # --- the audio callback -----------------------------------------------------------------------
    def _callback(self, outdata, frames, time_info, status) -> None:
        t = time.perf_counter()
        if self.t_start is None:
            self.t_start = t
            self.mixer.wall_origin = t  # events get t_wall, wall seconds since this first callback
            self.audio_policy = thread_policy()  # (once: what the feeding threads go just below)
        if status.output_underflow:
            if self.underruns < _FIRST_UNDERRUNS:
                self.underrun_at[self.underruns] = t - self.t_start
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
        rec = self.recorder
        if rec is not None and (self._rec_cap is None or rec.written + frames <= (t - self.t_start) * self.sr
                                + self._rec_cap):
            rec.tee(outdata, frames)  # (unpaced and allowed: cut to the wall clock's length)
        self.loads.add((time.perf_counter() - t) * self._inv_period * (block / frames if frames else 1.0))
        self.callbacks += 1.0  # (a float: an int past 256 is a new object, allocated, every callback)

    # --- threads ------------------------------------------------------------------------------------
    def _source_loop(self) -> None:
        try:
            for item in self.source:
                if self._stop.is_set():
                    break
                if not self.frame_log.fresh(item[0]):  # too old when ready (sonify.live.frames)
                    continue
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
                    self._last_frame_wall = now = time.perf_counter()
                    self.frame_log.encoded(item[0], now)
                    if self.conductor.step(item) is not None:  # (a failed frame keeps the last belt)
                        self._perceived(item)
                elif time.perf_counter() - self._last_frame_wall >= 0.1:
                    self.conductor.step(None)  # no frames: remote actions still take effect
            except Exception as e:  # Conductor already catches encoder errors; this is the last net
                self.counts["pipeline_errors"] += 1
                self.log(f"sonify: pipeline error ({type(e).__name__}: {e}); audio continues")
            if self.source_ended and self._latest is None and self.belt is not None:
                self.belt.end_of_source()

    def _perceived(self, item: tuple[float, DepthGrid]) -> None:
        """A frame the pipeline encoded: to the belt (with the current preset's [belt]) and to
        ``--record-grids`` (at its capture time on the session clock)."""
        capture_t, grid = item
        if self.belt is not None:
            r = self.slots[self.state.index].resolved
            self.belt.feed(capture_t, self.conductor.haptic, r.belt if r is not None else None)
        if self.grid_rec is not None and self.t_start is not None:
            self.grid_rec.add(capture_t - self.t_start, grid)

    def _clock(self) -> float:
        return time.perf_counter() - self.t_start if self.t_start is not None else -1.0

    def _start_remote(self) -> None:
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
        """Open the device, play until the end, write ``--record``/``--stats``; returns the stats
        (:meth:`stats`). A failure on the way leaves no half-written recording."""
        sd = self.sd
        o = self.opts
        self._reader = None
        self._open_belt()
        try:
            stream, self.device_name = open_output(sd, self.sr, o.block, o.device, o.latency, self._callback)
        except BaseException:
            self._belt_off()
            raise
        self._out_delay = float(stream.latency)
        if o.allow_unpaced:
            self._rec_cap = (self._out_delay + UNPACED_SLACK_S / 5) * self.sr + 2 * o.block
        if self.recorder is not None:
            self.recorder.open()
        try:
            return self._run(stream)
        except BaseException:
            self._belt_off()
            self._stop.set()
            if hasattr(self.source, "close"):
                self.source.close()
            if self.recorder is not None:
                self.recorder.abort()
            raise

    def _open_belt(self) -> None:
        """The belt's driver (``--belt-out``; a port that cannot open is one line, before any
        sound) and renderer, with the starting preset's [belt]."""
        o = self.opts
        if o.belt_out is None and o.belt_record is None:
            return
        first = next((s.resolved for s in self.slots[self.start:] + self.slots if s.resolved is not None), None)
        params = first.belt if first is not None else None
        driver = None
        if o.belt_out is not None:
            from sonify.live.belt_out import open_belt_out

            driver = open_belt_out(o.belt_out, params.pwm_hz if params is not None else 200.0)
        self.belt = LiveBelt(driver, params, o.belt_record, o.timeout_s, self.log)

    def _belt_off(self) -> None:
        if self.belt is not None:
            self.belt.stop()

    def _run(self, stream) -> dict[str, Any]:
        loops = [(self._source_loop, (), "sonify-source"), (self._pipeline_loop, (), "sonify-pipeline")]
        if self.recorder is not None:
            loops.append((self.recorder.run, (self._stop,), "sonify-record"))
        if self.belt is not None:
            loops.append((self.belt.run, (self._stop,), "sonify-belt"))
        for target, args, name in loops:  # each just below the audio thread (the source's capture inherits it)
            if self.opts.realtime_workers:
                target = fed(target, lambda: self.audio_policy, self._stop, name.removeprefix("sonify-"),
                             self.workers_realtime)
            self._threads.append(threading.Thread(target=target, args=args, name=name, daemon=True))
        if self.on_start is not None:
            self.on_start(self)
        interrupted = self._interrupted = False
        self.mixer.restart_clock(time.perf_counter())  # the sensor timeout counts from the start
        with contextlib.ExitStack() as held_until_written:
            with realtime_main_thread():  # TERM/INT/HUP/QUIT as Ctrl-C, the GIL handed over sooner
                try:
                    self._play(stream)
                except KeyboardInterrupt as e:
                    interrupted = True
                    self._note(e)
                finally:  # from here until the files are written no signal cuts in (a second Ctrl-C)
                    held_until_written.enter_context(held())
            interrupted = interrupted or self._interrupted
            self._belt_off()  # (again, signals held: a second signal cannot cut it short here)
            self._stop.set()
            self.source.close() if hasattr(self.source, "close") else None
            if self._reader is not None:
                self._reader.stop()
            for th in self._threads:
                th.join(timeout=2.0)
            self._check_pace(self._clock(), final=True)
            self.signals += take_pending()
            stats = self.stats(interrupted or bool(self.signals))
            self._write(stats)
            self.signals += take_pending()  # (consumed: the command line exits 128 + N for them)
        stats["signals"] = [signal_name(s) for s in self.signals]
        return stats

    def _note(self, e: BaseException) -> None:
        """Remember the signal a KeyboardInterrupt stands for (SIGINT when it does not say)."""
        self.signals.append(getattr(e, "signum", 2))

    def _play(self, stream) -> None:
        o = self.opts
        self._interrupted = False
        with contextlib.ExitStack() as below, stream:  # (the stream stops before the policy returns)
            for th in self._threads:
                th.start()
            try:
                while self.t_start is None and stream.active:
                    time.sleep(0.002)
                if self.opts.realtime_workers:
                    below.enter_context(main_below_audio(self.audio_policy, self.workers_realtime))  # fade too
                self._wait(stream)
            except KeyboardInterrupt as e:
                self._interrupted = True
                self._note(e)
            finally:
                self._belt_off()  # the motors first, at once: the sound fades after
            # fade out, then stop: nothing ends on a click
            try:
                at = self.mixer.pos
                self.mixer.fade_out()
                deadline = time.perf_counter() + 1.0
                while self.mixer.pos < at + int(0.08 * self.sr) + o.block and time.perf_counter() < deadline:
                    time.sleep(0.005)
            except KeyboardInterrupt as e:  # a second signal while fading: the files are still written
                self._interrupted = True
                self._note(e)

    def _wait(self, stream) -> None:
        """The main thread while audio plays: the remote started, callback errors logged, the
        pace checked, until the duration, the end of the source or the stream's end."""
        o = self.opts
        if self.control is not None:
            self._start_remote()
        logged = 0
        while stream.active:
            if self.callback_errors != logged:
                logged = self.callback_errors
                e = self.last_callback_error
                self.log(f"sonify: audio callback error ({type(e).__name__}: {e}); {logged} so far")
            elapsed = self._clock()
            self._check_pace(elapsed)
            if o.duration_s is not None:
                if elapsed >= o.duration_s:
                    break
            elif self.source_ended and self._latest is None and elapsed >= 0:
                time.sleep(0.3)  # let the last frame sound
                break
            time.sleep(0.01)

    def _check_pace(self, wall: float, final: bool = False) -> None:
        """Say (once) when the device is not paced, and when the recording falls behind (at the
        first loss, and at the end if more was lost since): the console must not just say "wrote"
        of a WAV that is mostly zero-fill. Main thread; reads counters the others write."""
        audio = self.mixer.pos / self.sr
        if not self.warnings["unpaced"] and wall > 0 and audio > UNPACED_RATIO * wall + UNPACED_SLACK_S:
            if not self.opts.allow_unpaced and wall < UNPACED_REFUSE_S:
                raise DeviceError(
                    f"the audio device {getattr(self, 'device_name', '')!r} is not paced ({audio:.1f} s of audio "
                    f"played in {wall:.2f} s): nothing on it is heard live; choose an output with --device "
                    "(see sonify live --list-devices), render offline with sonify render, or add --allow-unpaced")
            self.warnings["unpaced"] += 1
            self.log(f"sonify: warning: the audio device {getattr(self, 'device_name', '')!r} is not paced: "
                     f"{audio:.1f} s of audio played in {wall:.2f} s of wall time ({audio / wall:.0f}x real "
                     "time); it is not heard live, frames cannot keep up and a recording runs long")
        rec = self.recorder
        lost = rec.overflow if rec is not None else 0
        if lost > self._overflow_warned and (not self.warnings["record_behind"] or final):
            self.warnings["record_behind"] += 1
            self._overflow_warned = lost
            self.log(f"sonify: warning: the recording fell behind the audio: {lost / self.sr:.1f} s lost "
                     f"{'in all' if final else 'so far'} "
                     f"({lost} samples written as zeros in {rec.path.name})")

    def stats(self, interrupted: bool = False) -> dict[str, Any]:
        n = len(self.loads)
        lat = self.mixer.latencies()
        wall = self._clock() if self.t_start is not None else 0.0
        return {
            "sample_rate": self.sr, "block": self.opts.block, "block_period_ms": round(1000 * self.opts.block / self.sr, 3),
            "device": getattr(self, "device_name", None), "output_latency_s": round(self._out_delay, 6),
            "audio_s": round(self.mixer.pos / self.sr, 3),
            "wall_s": round(self._clock(), 3) if self.t_start is not None else 0.0,
            "pace": round(self.mixer.pos / self.sr / wall, 3) if wall > 0 else None,  # audio s per wall s
            "unpaced": bool(self.warnings["unpaced"]),
            "warnings": dict(self.warnings),
            "callbacks": int(self.callbacks), "underruns": self.underruns,
            "underrun_at_s": [round(float(x), 3) for x in self.underrun_at[:min(self.underruns, _FIRST_UNDERRUNS)]],
            "callback_errors": self.callback_errors,
            "realtime": {"audio_thread": is_realtime(self.audio_policy or (-1, 0)),
                         "audio_priority": (self.audio_policy or (-1, 0))[1], "workers": dict(self.workers_realtime)},
            "callback_load": percentiles(self.loads.kept()), "callback_load_of_last": n,
            "latency_s": percentiles(lat),
            "frames": self.frame_log.stats(self.counts["source_frames"], self.mixer.frames,
                                           self.counts["dropped_at_source"], self.conductor.counts["replaced"]),
            "errors": {"source": self.counts["source_errors"],
                       "pipeline": self.counts["pipeline_errors"] + self.conductor.counts["errors"],
                       "encoder": self.conductor.counts["encoder_errors"]},
            "sensor_lost": self.mixer.lost_count,
            "limiter": limiter_stats(s.engine.limiter for s in self.slots),
            "preset": {"start": self.slots[self.start].name, "end": self.slots[self.state.index].name,
                       "switches": self.conductor.counts["switches"]},
            "remote": dict(self.control.counts) if self.control is not None else None,
            "remote_port": dict(self._reader.counts) if getattr(self, "_reader", None) is not None else None,
            "record_overflow_samples": self.recorder.overflow if self.recorder is not None else 0,
            "record_overflows": self.recorder.overflows if self.recorder is not None else 0,
            "oscillator_limit": oscillator_limit(self.slots),
            "events": self.mixer.events(),
            "belt": self.belt.stats() if self.belt is not None else None,
            "record_grids": self.grid_rec.stats() if self.grid_rec is not None else None,
            "interrupted": interrupted,
            "signals": [signal_name(s) for s in self.signals],
        }

    def _write(self, stats: dict[str, Any]) -> None:
        """The outputs, each whole or absent; one that cannot be written loses none of the others
        (the first error is raised after all were tried)."""
        jobs = [(lambda: self.recorder.finish(live_sidecar(self, stats))) if self.recorder is not None else None,
                self.belt.write_record if self.belt is not None else None,
                self.grid_rec.finish if self.grid_rec is not None else None,
                (lambda: write_json(self.opts.stats, stats)) if self.opts.stats is not None else None]
        first: BaseException | None = None
        for job in jobs:
            if job is None:
                continue
            try:
                job()
            except Exception as e:  # noqa: BLE001 - raised below, after the other files
                first = first or e
        if first is not None:
            raise first


def oscillator_limit(slots) -> dict[str, Any]:
    """Pitches the presets' engines left unsounded at ``max_oscillators``, summed over the
    session (:func:`sonify.audio.engine.oscillator_limits`), with each preset's limit."""
    return {**oscillator_limits(s.engine for s in slots),
            "max_oscillators": {s.name: s.engine.params.max_oscillators for s in slots}}


def run_live(opts: LiveOptions, **kwargs) -> dict[str, Any]:
    """One live run with ``opts`` (``kwargs``: :class:`LiveSession`'s); returns its stats."""
    return LiveSession(opts, **kwargs).run()
