"""Offline rendering: a timeline of Cues through the AudioEngine into one array of samples.

The clock is the only thing that differs from live output: each frame's Cues are applied at the
sample ``round(t · sample_rate)`` of its time and the engine then renders up to the next frame,
so a WAV rendered here is what the walker would have heard. The belt schedule is made from the
same cues, its times (like the audio's) starting at 0.

Dependency direction: -> ``sonify.pipeline`` (Resolved, encode), ``sonify.inputs.timeline``
(Timeline), ``sonify.render.sidecar``, ``sonify.audio.engine``, ``sonify.haptics.renderer``, the
contracts. Never ``sonify.session`` (a render driven by a remote is :mod:`sonify.render.scripted`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Iterator

import numpy as np

from sonify.audio.engine import AudioEngine
from sonify.cues import Cues
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.haptics.renderer import BeltRenderer
from sonify.haptics.schedule import BeltSchedule
from sonify.inputs.timeline import Timeline
from sonify.pipeline import Resolved, encode
from sonify.render.sidecar import make_sidecar, timeline_calibration


@dataclass
class Rendered:
    """Samples (frames, 2) float32 at ``sample_rate``; the events played, with their times."""

    audio: np.ndarray
    sample_rate: int
    events: list[dict] = field(default_factory=list)
    frames: int = 0
    limited_blocks: int = 0
    limiter: dict | None = None  # the limiter's gain reduction (sonify.audio.limiter.limiter_stats)


@dataclass
class OfflineResult:
    """The audio, the belt schedule (``schedule.motors == 0`` when the encoder drives no belt),
    a few (grid, cues) snapshots for pictures, and the sidecar."""

    rendered: Rendered
    schedule: BeltSchedule
    snapshots: list[tuple[DepthGrid, Cues]]
    sidecar: dict[str, Any]


def render_timeline(cues: Iterable[Cues], engine: AudioEngine, duration_s: float, t0: float = 0.0) -> Rendered:
    """Render ``duration_s`` seconds; frame times are relative to ``t0``. Cues must be in time order.

    Frames after the end are ignored; before the first frame the output is silence.
    """
    if not duration_s > 0:
        raise ParameterError(f"duration must be > 0 s, got {duration_s}")
    sr = engine.sr
    total = int(round(duration_s * sr))
    audio = np.zeros((total, 2), dtype=np.float32)
    events: list[dict] = []
    pos = 0
    frames = 0
    last_t = -np.inf

    def advance(until: int) -> None:
        nonlocal pos
        while pos < until:
            n = min(engine.block, until - pos)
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
    return Rendered(audio=audio, sample_rate=sr, events=events, frames=frames,
                    limited_blocks=engine.limited_blocks, limiter=engine.limiter.stats())


def offline_block(sample_rate: int, fps: float) -> int:
    """One engine block per frame when a frame is a whole number of samples (the fast path:
    no partial blocks), else 4096."""
    per_frame = sample_rate / fps
    if abs(per_frame - round(per_frame)) < 1e-6 and 64 <= round(per_frame) <= 8192:
        return int(round(per_frame))
    return 4096


def render_with(engine: AudioEngine, timeline: Timeline, resolved: Resolved, snapshots: int = 0
                ) -> tuple[Rendered, BeltSchedule, list[tuple[DepthGrid, Cues]]]:
    """The timeline's cues through ``engine`` (as it stands: fresh, or pre-rolled by a caller) and
    the belt renderer: (audio, belt schedule, ``snapshots`` evenly spaced (grid, cues) pairs)."""
    kept: list[tuple[DepthGrid, Cues]] = []
    wanted = [timeline.t0 + (i + 0.5) * timeline.duration_s / snapshots for i in range(snapshots)]
    belt = BeltRenderer(resolved.belt)
    end = timeline.t0 + timeline.duration_s

    def cues() -> Iterator[Cues]:
        for grid, c in encode(timeline, resolved):
            if len(kept) < len(wanted) and grid.t >= wanted[len(kept)] - 1e-9:
                kept.append((grid, c))
            if c.t < end:
                belt.feed(c.t - timeline.t0, c.haptic)  # belt times, like audio, start at 0
            yield c

    rendered = render_timeline(cues(), engine, timeline.duration_s, t0=timeline.t0)
    return rendered, belt.finish(end_t=timeline.duration_s), kept


def render_offline(timeline: Timeline, resolved: Resolved, *, snapshots: int = 0,
                   seed: int | None = None) -> OfflineResult:
    """Render the timeline to audio; keep ``snapshots`` evenly spaced (grid, cues) pairs for pictures."""
    engine = AudioEngine(resolved.audio, block=offline_block(resolved.audio.sample_rate, timeline.fps))
    rendered, schedule, kept = render_with(engine, timeline, resolved, snapshots)
    sidecar = make_sidecar(resolved, timeline, rendered, seed=seed, calibration=timeline_calibration(timeline))
    return OfflineResult(rendered=rendered, schedule=schedule, snapshots=kept, sidecar=sidecar)
