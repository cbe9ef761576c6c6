"""A render driven by a MIDI remote script: presets switched at the script's times through the same
session (slots, mixer, conductor) as ``sonify live``, so the WAV is what the walker would have
heard with the same presses.

Dependency direction: -> ``sonify.session`` (slots, mixer, conductor), ``sonify.remote.control``,
``sonify.render.offline``, ``sonify.render.sidecar``, ``sonify.inputs.timeline``,
``sonify.pipeline``. Nothing imports this module but the CLI.
"""

from __future__ import annotations

from typing import Any, Iterator

import numpy as np

from sonify.cues import Cues
from sonify.files import sha256_file
from sonify.grid import DepthGrid
from sonify.haptics.renderer import BeltRenderer
from sonify.inputs.timeline import Timeline, frame_times
from sonify.pipeline import Resolved
from sonify.remote.control import ControlState, RemoteControl
from sonify.remote.map import QUIET
from sonify.render.offline import OfflineResult, Rendered, offline_block
from sonify.audio.limiter import limiter_stats
from sonify.render.sidecar import make_sidecar
from sonify.session.conductor import Conductor
from sonify.session.mixer import Mixer
from sonify.session.slots import build_slots, session_presets


def render_offline_remote(timeline: Timeline, resolved: Resolved, script: Any, rmap: Any, *,
                          overrides: list[str] = (), snapshots: int = 0, seed: int | None = None) -> OfflineResult:
    """Render the timeline with presets switched by a remote script (a :class:`sonify.remote.control.MidiScript`)
    at its times: each message takes effect at the first frame at or after it, with the live
    session's crossfade, announcement and safety cues (:mod:`sonify.session`), so the WAV is what
    the walker would have heard with the same presses. ``rmap`` (a RemoteMap) lists the presets."""
    names, start = session_presets(resolved.preset.origin, rmap)
    block = offline_block(resolved.audio.sample_rate, timeline.fps)
    slots = build_slots(names, list(overrides), block, rmap)
    slots[start].resolved, slots[start].state = resolved, resolved.new_encoder_state()
    mixer = Mixer(slots, start)
    control = RemoteControl(rmap, len(slots))
    quiet = names.index(QUIET) if QUIET in names else None
    state = ControlState.for_map(rmap, len(slots), start, quiet)
    conductor = Conductor(slots, mixer, state, control)
    sr = mixer.sr
    total = int(round(timeline.duration_s * sr))
    audio = np.zeros((total, 2), dtype=np.float32)
    pos = 0
    kept: list[tuple[DepthGrid, Cues]] = []
    wanted = [(i + 0.5) * timeline.duration_s / snapshots for i in range(snapshots)]

    def advance(until: int) -> None:
        nonlocal pos
        while pos < until:
            n = min(block, until - pos)
            mixer.render(n, audio[pos:pos + n], pos / sr)
            pos += n

    if timeline.scene is not None:  # a scene is gridded with whichever preset is current
        def frames() -> Iterator[DepthGrid]:
            for t in frame_times(timeline.duration_s, timeline.fps):
                g = conductor.grid_params()
                yield timeline.scene.grid(g.rows, g.cols, float(t), supersample=g.supersample,
                                          min_height_m=g.min_height_m)
    else:
        frames = timeline.grids
    belt = BeltRenderer(resolved.belt)
    for grid in frames():
        t = grid.t - timeline.t0
        first = max(0, int(round(t * sr)))
        if first >= total:
            break
        advance(first)
        script.feed_until(t, control)
        conductor.step((t, grid), force=True)
        belt.feed(t, conductor.haptic)  # the belt follows the preset of the moment, like the audio
        slot = slots[state.index]
        if len(kept) < len(wanted) and t >= wanted[len(kept)] - 1e-9:  # quiet: the grid, no voices
            kept.append((grid, Cues(t, ()) if slot.resolved is None else
                         slot.resolved.encode(grid, slot.resolved.new_encoder_state())))
    advance(total)
    rendered = Rendered(audio=audio, sample_rate=sr, events=mixer.events(), frames=mixer.frames,
                        limited_blocks=sum(s.engine.limited_blocks for s in slots),
                        limiter=limiter_stats(s.engine.limiter for s in slots))
    sidecar = make_sidecar(resolved, timeline, rendered, seed=seed)
    sidecar["remote"] = {"script": str(script.path), "sha256": sha256_file(script.path), "map": rmap.origin,
                         "presets": [{"index": s.number, "name": s.name} for s in slots],
                         "messages": dict(control.counts), "switches": conductor.counts["switches"]}
    return OfflineResult(rendered=rendered, schedule=belt.finish(end_t=timeline.duration_s), snapshots=kept,
                         sidecar=sidecar)
