"""The JSON sidecar written next to every WAV: software, preset, input identity (with its sha256),
seed, calibration, levels (dBFS, 3 decimals; None when silent) and the events played.

Dependency direction: -> ``sonify.pipeline`` (Resolved), ``sonify.inputs.timeline`` (Timeline),
``sonify.audio.wav`` (levels). It reads a :class:`sonify.render.offline.Rendered` without
importing ``sonify.render.offline`` (which imports this module).
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

import sonify
from sonify.audio.wav import peak_dbfs, rms_dbfs
from sonify.inputs.timeline import Timeline
from sonify.pipeline import Resolved


class RenderedAudio(Protocol):
    """What the sidecar reads of a render (a :class:`sonify.render.offline.Rendered`)."""

    audio: np.ndarray | None
    sample_rate: int
    events: list[dict]
    frames: int
    limited_blocks: int
    channels: int
    levels: tuple[float, float] | None


def timeline_calibration(timeline: Timeline) -> dict[str, Any] | None:
    """The stereo calibration behind a timeline's grids, for the sidecar (None for grids/scenes)."""
    fe = timeline.frontend
    return None if fe is None else fe.calibration.to_dict()


def _finite_or_none(x: float) -> float | None:
    return round(x, 3) if math.isfinite(x) else None


def levels_dbfs(rendered: RenderedAudio) -> tuple[float, float]:
    """(peak, RMS) dBFS: measured on ``rendered.audio`` when it is in memory, else the levels the
    stream kept as it wrote (the same numbers: the peak exactly, the RMS to float64 rounding)."""
    if rendered.audio is not None:
        return peak_dbfs(rendered.audio), rms_dbfs(rendered.audio)
    if rendered.levels is None:
        raise ValueError("a streamed render without levels")
    return rendered.levels


def _encoder_package(name: str) -> dict[str, str]:
    """The installed distribution providing encoder ``name`` and its version (importlib.metadata)."""
    from sonify.encoders.registry import origin

    o = origin(name)
    return {"name": o.distribution, "version": o.version}


def make_sidecar(resolved: Resolved, timeline: Timeline, rendered: RenderedAudio, *, seed: int | None,
                 subtype: str = "FLOAT", calibration: Any = None) -> dict[str, Any]:
    """The sidecar of ``rendered`` (made from ``timeline`` with ``resolved``), as a JSON-ready dict."""
    peak, rms = levels_dbfs(rendered)
    channels = int(rendered.audio.shape[1]) if rendered.audio is not None else rendered.channels
    return {
        "software": {"name": "sonify", "version": sonify.__version__},
        "preset": resolved.as_json(),
        "encoder": resolved.preset.encoder,
        "encoder_package": _encoder_package(resolved.preset.encoder),
        "sample_rate": rendered.sample_rate,
        "channels": channels,
        "subtype": subtype,
        "duration_s": round(timeline.duration_s, 6),
        "frames": rendered.frames,
        "input": timeline.identity,
        "seed": seed,
        "calibration": calibration,
        "peak_dbfs": _finite_or_none(peak),
        "rms_dbfs": _finite_or_none(rms),
        "limited_blocks": rendered.limited_blocks,
        "limiter": getattr(rendered, "limiter", None),
        "oscillator_limit": getattr(rendered, "oscillator_limit", None),
        "events": rendered.events,
    }
