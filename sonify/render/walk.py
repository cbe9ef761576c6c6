"""The one offline render loop: a timeline's grids through a session (slots, mixer, conductor, as
``sonify live`` runs them) into a sample sink, with the belt and the snapshots alongside.

Every offline render goes through here, with or without a remote script, so the safety timeline
is the live one: the mixer's clock is the audio clock and each frame arrives at its own time
(``grid.t - t0``, the input's timestamps), so a gap longer than the sensor timeout
(:data:`sonify.session.mixer.DEFAULT_TIMEOUT_S`, the live default) fades the voices and sounds
``sensor_lost`` (repeated every ``LOST_REPEAT_S``) until the next frame (``sensor_resumed``),
exactly as live decides it. A frame takes effect at sample ``round(t · sample_rate)``. Every
render ends on silence, as a live stop does: the output fades over :data:`END_FADE_MS` (50 ms),
ending one block before the last sample, so the file never stops on a click.

Samples go to a sink block by block (:class:`ArraySink` in memory, :class:`StreamSink` to a WAV
on disk with running peak and RMS), the mixer's event log is drained as it goes, and the belt
keeps its rows compactly: memory does not grow with the duration (but for the events).

A walk with one preset and no remote encodes ahead, :data:`sonify.pipeline.ENCODE_CHUNK` frames at
a time, when the encoder offers ``encode_many`` (the same Cues as frame by frame: docs/encoders.md),
and grids a scene input that many frames at once (``Scene.grids``: the same bits as per frame).

Dependency direction: -> ``sonify.session``, ``sonify.haptics.renderer``, ``sonify.audio``,
``sonify.inputs.timeline`` (Timeline, frame_times), ``sonify.pipeline`` (ENCODE_CHUNK), the contracts. Imported by
:mod:`sonify.render.offline` and :mod:`sonify.render.scripted`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterator, Sequence

import numpy as np

from sonify.cues import Cues
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.haptics.renderer import BeltRenderer
from sonify.haptics.schedule import BeltSchedule
from sonify.inputs.timeline import Timeline, frame_times
from sonify.pipeline import ENCODE_CHUNK
from sonify.remote.control import ControlState, RemoteControl
from sonify.session.conductor import Conductor
from sonify.session.mixer import DEFAULT_TIMEOUT_S, LOST_FADE_MS, Mixer
from sonify.session.slots import Slot
from sonify.render.trace import BleepWatch, VoiceTrace


#: the fade at the end of every offline render, as at a live stop (the mixer's fade), ms
END_FADE_MS = LOST_FADE_MS


#: blocks per chunk of a chunked render (memory: 64 blocks of 3200 stereo samples = 1.6 MB)
CHUNK_BLOCKS = 64


class ArraySink:
    """Samples kept in memory: ``audio`` (total, channels) float32. ``flush``: called by
    :meth:`finish` (a :class:`sonify.audio.chunked.ChunkedEngine`'s, whose deferred blocks are
    views of ``audio``)."""

    def __init__(self, total: int, channels: int = 2, flush: Any = None, chunk: int = 0) -> None:
        self.audio = np.zeros((total, channels), dtype=np.float32)
        self.pos = 0
        self._flush = flush
        self._chunk = chunk    # samples per chunk: flushed where a ChunkSink would write
        self._mark = 0

    def buffer(self, n: int) -> np.ndarray:
        if self._flush is not None and self.pos - self._mark + n > self._chunk:
            self.finish()
        return self.audio[self.pos:self.pos + n]

    def finish(self) -> None:
        if self._flush is not None:
            self._flush()
            self._mark = self.pos

    def push(self, block: np.ndarray) -> None:
        self.pos += len(block)

    def levels(self) -> tuple[float, float] | None:
        return None  # the sidecar measures the array


class StreamSink:
    """Samples written to a WAV as they come (a :class:`sonify.audio.wav.WavBlocks`: running peak
    and RMS, PCM clipping refused); one block of scratch memory."""

    def __init__(self, writer: Any, block: int) -> None:
        self.writer = writer
        self._scratch = np.zeros((block, writer.channels), dtype=np.float32)

    def buffer(self, n: int) -> np.ndarray:
        return self._scratch[:n]

    def push(self, block: np.ndarray) -> None:
        self.writer.write(block)

    def levels(self) -> tuple[float, float]:
        return self.writer.peak_dbfs(), self.writer.rms_dbfs()


class ChunkSink(StreamSink):
    """Samples written to a WAV a chunk (``blocks`` engine blocks) at a time: the buffers it lends
    stay in place until their chunk is written, so a :class:`sonify.audio.chunked.ChunkedEngine`
    may defer their products; ``flush`` (the engine's) runs before each write. Memory: one chunk."""

    def __init__(self, writer: Any, block: int, flush: Any, blocks: int = CHUNK_BLOCKS) -> None:
        self.writer = writer
        self._flush = flush
        self._scratch = np.zeros((block * blocks, writer.channels), dtype=np.float32)
        self.pos = 0

    def buffer(self, n: int) -> np.ndarray:
        if self.pos + n > len(self._scratch):
            self.finish()
        return self._scratch[self.pos:self.pos + n]

    def push(self, block: np.ndarray) -> None:
        self.pos += len(block)

    def finish(self) -> None:
        """Synthesise what is pending and write it (the walk calls it once more at the end)."""
        self._flush()
        if self.pos:
            self.writer.write(self._scratch[:self.pos])
            self.pos = 0


@dataclass
class Walked:
    """What the loop made: counts, events (sidecar entries), belt, snapshots, the session parts."""

    frames: int
    events: list[dict]
    schedule: BeltSchedule
    snapshots: list[tuple[DepthGrid, Cues]]
    limited_blocks: int
    conductor: Conductor
    belt_tables: list[dict] = field(default_factory=list)
    #: per snapshot: the time it stands for (``t_s``, s from the start), its frame's time
    #: (``frame_t_s``) and the bleeps heard up to then (:meth:`sonify.render.trace.BleepWatch.bleeps`)
    snapshot_info: list[dict] = field(default_factory=list)
    trace: VoiceTrace | None = None  # voice levels over the render (kept when snapshots are)


def walk(timeline: Timeline, slots: list[Slot], start: int, sink: Any, *, control: RemoteControl | None = None,
         state: ControlState | None = None, script: Any = None, snapshots: int | Sequence[float] = 0,
         timeout_s: float = DEFAULT_TIMEOUT_S) -> Walked:
    """Render ``timeline`` through ``slots`` (starting at ``start``) into ``sink``.

    ``snapshots``: a number N keeps the first frame at or after each of N evenly spaced times;
    a sequence of times (s from the start, checked by :func:`sonify.render.trace.snapshot_times`)
    keeps the frame in effect at each (the last one at or before it: what was sounding then).

    ``script`` (a :class:`sonify.remote.control.MidiScript`, with ``control``/``state``) feeds its
    messages up to each frame's time; a switch applies the target preset's whole table: encoder,
    [grid] (a scene is gridded with the current preset's), [audio] (its engine) and [belt] (the
    belt renderer is retuned to its kick, minimum on-time and update limit from that frame on).
    """
    if not timeline.duration_s > 0:
        raise ParameterError(f"duration must be > 0 s, got {timeline.duration_s}")
    mixer = Mixer(slots, start, timeout_s=timeout_s)
    state = state or ControlState(n_presets=len(slots), index=start)
    conductor = Conductor(slots, mixer, state, control, strict=True)
    sr, block = mixer.sr, mixer.block
    total = int(round(timeline.duration_s * sr))
    pos = 0
    events: list[dict] = []
    kept: list[tuple[DepthGrid, Cues]] = []
    info: list[dict] = []
    exact = not isinstance(snapshots, int)
    wanted = list(snapshots) if exact else [(i + 0.5) * timeline.duration_s / snapshots for i in range(snapshots)]
    trace = VoiceTrace(timeline.duration_s) if wanted else None
    watch = BleepWatch()
    prev: tuple[float, DepthGrid, Cues] | None = None

    def keep(at_t: float, t_frame: float, grid: DepthGrid, cues: Cues) -> None:
        kept.append((grid, cues))
        info.append({"t_s": round(at_t, 6), "frame_t_s": round(t_frame, 6), "bleeps": watch.bleeps()})

    def advance(until: int) -> None:
        nonlocal pos
        while pos < until:
            n = min(block, until - pos)
            buf = sink.buffer(n)
            mixer.render(n, buf, pos / sr)
            sink.push(buf)
            pos += n
        if mixer.log_n > 256:
            events.extend(mixer.take_events())

    plain = script is None and control is None and len(slots) == 1  # no switch can happen
    if timeline.scene is not None:  # a scene is gridded with whichever preset is current
        def frames() -> Iterator[DepthGrid]:
            times = frame_times(timeline.duration_s, timeline.fps)
            if plain:  # one [grid] throughout: a chunk of frames cast at once (Scene.grids: the same bits)
                for k in range(0, times.size, ENCODE_CHUNK):
                    g = conductor.grid_params()
                    yield from timeline.scene.grids(g.rows, g.cols, times[k:k + ENCODE_CHUNK].tolist(),
                                                    supersample=g.supersample, min_height_m=g.min_height_m)
                return
            for t in times:
                g = conductor.grid_params()
                yield timeline.scene.grid(g.rows, g.cols, float(t), supersample=g.supersample,
                                          min_height_m=g.min_height_m)
    else:
        frames = timeline.grids
    first = slots[start].resolved
    belt = BeltRenderer(first.belt if first is not None else None)
    belt_tables: list[dict] = []
    belt_from = first
    last_t = -math.inf
    # the end fades to silence over END_FADE_MS, finishing one block before the last sample
    fade_at = max(0, total - int(round(END_FADE_MS * 1e-3 * sr)) - block)
    faded = False

    def fade() -> None:
        nonlocal faded
        if not faded:
            advance(max(pos, fade_at))
            mixer.fade_out()
            faded = True

    # a plain walk (one preset, no remote) encodes ahead, a chunk at a time, when the encoder
    # offers encode_many (the same cues: docs/encoders.md); a remote's switches stay per frame
    ahead = plain and first is not None and getattr(first.encoder, "encode_many", None) is not None

    def encoded() -> Iterator[tuple[DepthGrid, Cues | None]]:
        source = iter(frames())
        if not ahead:
            yield from ((g, None) for g in source)
            return
        slot, last, held = slots[start], -math.inf, None
        while held is None:
            chunk: list[DepthGrid] = []
            for g in source:
                t = g.t - timeline.t0
                if t < last or max(0, int(round(t * sr))) >= total:  # the loop below raises or stops there
                    held = g
                    break
                last = t
                chunk.append(g)
                if len(chunk) == ENCODE_CHUNK:
                    break
            if not chunk and held is None:
                return
            cues = slot.resolved.encode_many(chunk, slot.state, conductor.budget_s)
            conductor.prepare_ahead(cues)  # their voices pooled for the engine in one go (the same bits)
            yield from zip(chunk, cues)
        yield held, None

    for grid, cues_ahead in encoded():
        t = grid.t - timeline.t0
        if t < last_t:
            raise ParameterError(f"frames out of time order: frame at {grid.t} s after {last_t + timeline.t0} s")
        last_t = t
        at = max(0, int(round(t * sr)))
        if at >= total:
            break
        if at >= fade_at:
            fade()
        while exact and prev is not None and len(kept) < len(wanted) and t > wanted[len(kept)] + 1e-9:
            keep(wanted[len(kept)], *prev)  # the frame before this one was in effect then
        advance(at)
        if script is not None:
            script.feed_until(t, control)
        conductor.step((t, grid), force=True, encoded=cues_ahead)
        current = slots[state.index].resolved
        if current is not None and current is not belt_from:  # the preset of the moment's [belt]
            belt_from = current
            if current.belt != belt.params:
                belt.retune(current.belt)
                belt_tables.append({"t": round(t, 6), "preset": current.preset.name})
        belt.feed(t, conductor.haptic)  # the belt follows the preset of the moment, like the audio
        if wanted:
            cues = conductor.cues if conductor.cues is not None else Cues(t, ())  # quiet: the grid, no voices
            trace.add(t, cues)
            if len(kept) < len(wanted) and t >= wanted[len(kept)] - watch.window_s:
                watch.feed(t, cues, first=prev is None)
            else:
                watch.clear()
            prev = (t, grid, cues)
            if not exact and len(kept) < len(wanted) and t >= wanted[len(kept)] - 1e-9:
                keep(t, t, grid, cues)
    while exact and prev is not None and len(kept) < len(wanted):
        keep(wanted[len(kept)], *prev)
    fade()
    advance(total)
    finish = getattr(sink, "finish", None)
    if finish is not None:  # a chunked sink: the last chunk's samples (and limiter counts) now
        finish()
    events.extend(mixer.take_events())
    return Walked(frames=mixer.frames, events=events, schedule=belt.finish(end_t=timeline.duration_s),
                  snapshots=kept, limited_blocks=sum(s.engine.limited_blocks for s in slots),
                  conductor=conductor, belt_tables=belt_tables, snapshot_info=info, trace=trace)
