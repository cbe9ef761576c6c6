"""Offline rendering: a timeline of Cues through the AudioEngine into one array of samples.

The clock is the only thing that differs from live output: each frame's Cues are applied at the
sample ``round(t · sample_rate)`` of its time and the engine then renders up to the next frame,
so a WAV rendered here is what the walker would have heard.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

from sonify.cues import Cues
from sonify.errors import ParameterError
from sonify.audio.engine import AudioEngine


@dataclass
class Rendered:
    """Samples (frames, 2) float32 at ``sample_rate``; the events played, with their times."""

    audio: np.ndarray
    sample_rate: int
    events: list[dict] = field(default_factory=list)
    frames: int = 0
    limited_blocks: int = 0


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
                    limited_blocks=engine.limited_blocks)
