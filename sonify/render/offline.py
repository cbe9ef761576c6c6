"""Offline rendering: a timeline through the AudioEngine into samples, in memory or streamed to a WAV.

The clock is the only thing that differs from live output: each frame's Cues are applied at the
sample ``round(t · sample_rate)`` of its time and the engine then renders up to the next frame,
so a WAV rendered here is what the walker would have heard, safety cues included: every render
runs through the live session's mixer (:mod:`sonify.render.walk`), so a gap in the input's own
timestamps sounds ``sensor_lost``/``sensor_resumed`` as live would. The belt schedule is made
from the same cues, its times (like the audio's) starting at 0.

:func:`render_offline` with ``wav`` streams the samples to that file block by block (running
peak and RMS for the sidecar): its memory does not grow with the duration. Without it the samples
are kept in memory (``Rendered.audio``), for stimuli and tests.

Dependency direction: -> ``sonify.render.walk`` (and through it ``sonify.session``),
``sonify.pipeline`` (Resolved), ``sonify.inputs.timeline`` (Timeline), ``sonify.render.sidecar``,
``sonify.audio.engine``, the contracts.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np

from sonify.audio.chunked import ChunkedEngine
from sonify.audio.engine import AudioEngine, oscillator_limits
from sonify.audio.limiter import limiter_stats
from sonify.cues import Cues
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.haptics.schedule import BeltSchedule
from sonify.inputs.timeline import Timeline
from sonify.pipeline import Resolved
from sonify.render.sidecar import make_sidecar, timeline_calibration
from sonify.render.walk import CHUNK_BLOCKS, END_FADE_MS, ArraySink, ChunkSink, StreamSink, walk
from sonify.session.slots import make_slot


@dataclass
class Rendered:
    """Samples (frames, 2) float32 at ``sample_rate`` (None when streamed to a WAV: then
    ``levels`` holds their (peak, RMS) dBFS); the events played, with their times."""

    audio: np.ndarray | None
    sample_rate: int
    events: list[dict] = field(default_factory=list)
    frames: int = 0
    limited_blocks: int = 0
    limiter: dict | None = None  # the limiter's gain reduction (sonify.audio.limiter.limiter_stats)
    oscillator_limit: dict | None = None  # pitches dropped at max_oscillators (AudioEngine.oscillator_limit)
    channels: int = 2
    levels: tuple[float, float] | None = None
    #: per snapshot: its time, its frame's time and the bleeps heard (sonify.render.walk.Walked)
    snapshot_info: list[dict] = field(default_factory=list)
    trace: Any = None  # voice levels over time for the timeline picture (sonify.render.trace.VoiceTrace)


@dataclass
class OfflineResult:
    """The audio, the belt schedule (``schedule.motors == 0`` when the encoder drives no belt),
    a few (grid, cues) snapshots for pictures, and the sidecar."""

    rendered: Rendered
    schedule: BeltSchedule
    snapshots: list[tuple[DepthGrid, Cues]]
    sidecar: dict[str, Any]


def render_timeline(cues: Iterable[Cues], engine: AudioEngine, duration_s: float, t0: float = 0.0) -> Rendered:
    """The engine alone, in memory: ``duration_s`` seconds of ``cues`` (times relative to ``t0``,
    in time order), each applied at its sample; before the first, silence; after the end, ignored;
    the last :data:`~sonify.render.walk.END_FADE_MS` fade to silence as every render does.
    (No session and no safety cues: the benchmark's engine-only baseline and engine tests.)"""
    if not duration_s > 0:
        raise ParameterError(f"duration must be > 0 s, got {duration_s}")
    sr = engine.sr
    total = int(round(duration_s * sr))
    audio = np.zeros((total, 2), dtype=np.float32)
    events: list[dict] = []
    pos = 0
    frames = 0
    last_t = -np.inf
    fade_at = max(0, total - int(round(END_FADE_MS * 1e-3 * sr)) - engine.block)  # as every render ends
    faded = False

    def advance(until: int) -> None:
        nonlocal pos, faded
        while pos < until:
            if not faded and pos >= fade_at:
                engine.set_output_gain(0.0, END_FADE_MS)
                faded = True
            n = min(engine.block, until - pos, max(fade_at - pos, 0) or engine.block)
            engine.render(n, out=audio[pos:pos + n])
            pos += n

    for c in cues:
        t = c.t - t0
        if t < last_t:
            raise ParameterError(f"cues out of time order: frame at {c.t} s after {last_t + t0} s")
        last_t = t
        start = max(0, int(round(t * sr)))
        if start >= total:
            break
        advance(start)
        engine.set_cues(c)
        frames += 1
        events.extend({**e.as_json(), "t": round(pos / sr, 6)} for e in c.events)
    advance(total)
    flush = getattr(engine, "flush", None)  # a ChunkedEngine: its deferred blocks into ``audio`` now
    if flush is not None:
        flush()
    return Rendered(audio=audio, sample_rate=sr, events=events, frames=frames,
                    limited_blocks=engine.limited_blocks, limiter=engine.limiter.stats(),
                    oscillator_limit=engine.oscillator_limit())


def offline_block(sample_rate: int, fps: float) -> int:
    """One engine block per frame when a frame is a whole number of samples (the fast path:
    no partial blocks), else 4096."""
    per_frame = sample_rate / fps
    if abs(per_frame - round(per_frame)) < 1e-6 and 64 <= round(per_frame) <= 8192:
        return int(round(per_frame))
    return 4096


def new_offline_engine(audio: Any, fps: float, *, chunked: bool | None = None) -> AudioEngine:
    """The engine an offline render uses: a :class:`~sonify.audio.chunked.ChunkedEngine` (the
    per-block engine's samples to float32 rounding, its products batched per chunk) unless
    ``chunked`` is False or ``SONIFY_OFFLINE_ENGINE=block`` is set (the per-block reference)."""
    import os

    if chunked is None:
        chunked = os.environ.get("SONIFY_OFFLINE_ENGINE", "chunked") != "block"
    cls = ChunkedEngine if chunked else AudioEngine
    return cls(audio, block=offline_block(audio.sample_rate, fps))


def render_with(engine: AudioEngine, timeline: Timeline, resolved: Resolved, snapshots: int | list[float] = 0, *,
                wav: Any = None) -> tuple[Rendered, BeltSchedule, list[tuple[DepthGrid, Cues]]]:
    """The timeline's cues through ``engine`` (as it stands: fresh, or pre-rolled by a caller) and
    the belt renderer: (audio, belt schedule, ``snapshots`` evenly spaced (grid, cues) pairs).

    ``wav`` (a :class:`sonify.audio.wav.WavBlocks`, open): the samples go there block by block and
    ``Rendered.audio`` is None; else they are kept in memory."""
    total = int(round(timeline.duration_s * engine.sr))
    flush = getattr(engine, "flush", None)  # a ChunkedEngine: its sinks keep buffers until flushed
    if wav is None:
        sink = ArraySink(total, flush=flush, chunk=CHUNK_BLOCKS * engine.block)
    else:
        sink = StreamSink(wav, engine.block) if flush is None else ChunkSink(wav, engine.block, flush)
    done = walk(timeline, [make_slot(1, resolved, engine)], 0, sink, snapshots=snapshots)
    return walked(done, sink, [engine], streamed=wav is not None), done.schedule, done.snapshots


def walked(done: Any, sink: Any, engines: list[AudioEngine], *, streamed: bool) -> Rendered:
    """The :class:`Rendered` of a finished :func:`sonify.render.walk.walk` into ``sink``, with the
    limiter and oscillator-limit totals of every engine that played (one, or a session's)."""
    return Rendered(audio=None if streamed else sink.audio, sample_rate=engines[0].sr, events=done.events,
                    frames=done.frames, limited_blocks=done.limited_blocks, levels=sink.levels(),
                    limiter=limiter_stats(e.limiter for e in engines), oscillator_limit=oscillator_limits(engines),
                    snapshot_info=done.snapshot_info, trace=done.trace)


def render_offline(timeline: Timeline, resolved: Resolved, *, snapshots: int | list[float] = 0,
                   seed: int | None = None, wav: Any = None) -> OfflineResult:
    """Render the timeline; keep ``snapshots`` (grid, cues) pairs for pictures: that many evenly
    spaced, or those in effect at a list of times (s; :func:`sonify.render.walk.walk`).
    ``wav``: stream the samples to that open :class:`sonify.audio.wav.WavBlocks` (see :func:`render_with`)."""
    engine = new_offline_engine(resolved.audio, timeline.fps)
    rendered, schedule, kept = render_with(engine, timeline, resolved, snapshots, wav=wav)
    sidecar = make_sidecar(resolved, timeline, rendered, seed=seed, calibration=timeline_calibration(timeline))
    return OfflineResult(rendered=rendered, schedule=schedule, snapshots=kept, sidecar=sidecar)
