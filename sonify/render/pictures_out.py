"""A render's two pictures (``--png OUT.png`` and ``OUT.timeline.png`` beside it) and their
sidecar entry ``pictures``: what each picture shows, in words, as its caption says.

``sidecar["pictures"]``::

    {"png": "OUT.png", "timeline_png": "OUT.timeline.png",
     "distance_scale": {"max_range_m", "ticks_m", "shading"},
     "snapshots": [snapshot facts (sonify.render.snapshot_facts), one per band, in time order],
     "timeline": {caption, duration_s, voice_groups, motors, events: [{t_s, name}], ...}}

Dependency direction: -> ``sonify.render.picture``, ``sonify.render.timeline_picture``,
``sonify.render.snapshot_facts``; reads an :class:`sonify.render.offline.OfflineResult`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sonify.render.picture import draw_snapshots
from sonify.render.picture_parts import scale_ticks
from sonify.render.snapshot_facts import snapshot_facts
from sonify.render.timeline_picture import draw_timeline


def timeline_path(png: str | Path) -> Path:
    """Where the timeline picture of ``--png OUT.png`` goes: ``OUT.timeline.png`` beside it."""
    p = Path(png)
    return p.with_name(p.stem + ".timeline.png")


def render_pictures(result: Any, resolved: Any, title: str, png_name: str,
                    timeline_name: str) -> tuple[np.ndarray, np.ndarray, dict]:
    """(snapshot image, timeline image, the sidecar's ``pictures``) of a finished render."""
    rendered, schedule = result.rendered, result.schedule
    events = rendered.events
    infos = rendered.snapshot_info or [None] * len(result.snapshots)
    facts = []
    for (grid, cues), info in zip(result.snapshots, infos):
        t = info["t_s"] if info else cues.t
        duty = schedule.duty_at(t) if schedule.motors else None
        facts.append(snapshot_facts(grid, cues, info, events, duty, schedule.layout if schedule.motors else None))
    freqs = None
    if result.snapshots:
        freqs = resolved.encoder.row_frequencies_hz(result.snapshots[0][0].rows)
    snap = draw_snapshots(result.snapshots, freqs, title=title, facts=facts)
    duration = float(result.sidecar["duration_s"])
    timeline, tl_facts = draw_timeline(rendered.trace, schedule, events, duration, title)
    max_range = float(result.snapshots[0][0].max_range_m) if result.snapshots else None
    pictures = {
        "png": png_name, "timeline_png": timeline_name,
        "distance_scale": None if max_range is None else {
            "max_range_m": max_range, "ticks_m": scale_ticks(max_range),
            "shading": "grey, bright at 0 m to dark at max_range_m; black = free, hatched = unknown"},
        "snapshots": facts,
        "timeline": tl_facts,
    }
    return snap, timeline, pictures
