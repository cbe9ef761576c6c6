"""A render driven by a MIDI remote script: presets switched at the script's times through the same
session (slots, mixer, conductor) as ``sonify live``, so the WAV is what the walker would have
heard with the same presses.

Dependency direction: -> ``sonify.session.slots``, ``sonify.remote.control``,
``sonify.render.walk`` (the loop shared with plain renders), ``sonify.render.offline``,
``sonify.render.sidecar``, ``sonify.inputs.timeline``, ``sonify.pipeline``. Nothing imports this module but the CLI.
"""

from __future__ import annotations

from typing import Any

from sonify.files import sha256_file
from sonify.inputs.timeline import Timeline
from sonify.pipeline import Resolved
from sonify.remote.control import ControlState, RemoteControl
from sonify.remote.map import QUIET
from sonify.render.offline import OfflineResult, offline_block, walked
from sonify.render.sidecar import make_sidecar, timeline_calibration
from sonify.render.walk import ArraySink, StreamSink, walk
from sonify.session.slots import build_slots, session_presets


def render_offline_remote(timeline: Timeline, resolved: Resolved, script: Any, rmap: Any, *,
                          overrides: list[str] = (), snapshots: int = 0, seed: int | None = None,
                          wav: Any = None) -> OfflineResult:
    """Render the timeline with presets switched by a remote script (a :class:`sonify.remote.control.MidiScript`)
    at its times: each message takes effect at the first frame at or after it, with the live
    session's crossfade, announcement and safety cues (:mod:`sonify.session`), so the WAV is what
    the walker would have heard with the same presses. A switch applies the target preset's whole
    table, ``[belt]`` included (:func:`sonify.render.walk.walk`). ``rmap`` (a RemoteMap) lists the
    presets. ``wav``: stream the samples to that open :class:`sonify.audio.wav.WavBlocks`."""
    names, start = session_presets(resolved.preset.origin, rmap)
    block = offline_block(resolved.audio.sample_rate, timeline.fps)
    slots = build_slots(names, list(overrides), block, rmap)
    slots[start].resolved, slots[start].state = resolved, resolved.new_encoder_state()
    control = RemoteControl(rmap, len(slots))
    quiet = names.index(QUIET) if QUIET in names else None
    state = ControlState.for_map(rmap, len(slots), start, quiet)
    sr = slots[0].engine.sr
    sink = ArraySink(int(round(timeline.duration_s * sr))) if wav is None else StreamSink(wav, block)
    done = walk(timeline, slots, start, sink, control=control, state=state, script=script, snapshots=snapshots)
    rendered = walked(done, sink, [s.engine for s in slots], streamed=wav is not None)
    sidecar = make_sidecar(resolved, timeline, rendered, seed=seed, calibration=timeline_calibration(timeline))
    sidecar["remote"] = {"script": str(script.path), "sha256": sha256_file(script.path), "map": rmap.origin,
                         "presets": [{"index": s.number, "name": s.name} for s in slots],
                         "messages": dict(control.counts), "switches": done.conductor.counts["switches"],
                         "belt_tables": done.belt_tables}
    return OfflineResult(rendered=rendered, schedule=done.schedule, snapshots=done.snapshots, sidecar=sidecar)
