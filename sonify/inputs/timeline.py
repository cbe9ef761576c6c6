"""Timelines: grids in time order, the span to render, and what the input was.

A scene is gridded frame by frame at the requested fps; a grid file plays its grids at their own
times (a single grid is held and re-timed). Frame times in seconds from the timeline's ``t0``.

Dependency direction: -> ``sonify.pipeline`` (the Resolved preset, for its [grid]),
``sonify.inputs.grid_stream`` and the contracts (grid, scene, files).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from sonify.files import sha256_file
from sonify.grid import DepthGrid, load_grids
from sonify.inputs.grid_stream import GridSequenceFile
from sonify.pipeline import ENCODE_CHUNK, Resolved
from sonify.scene import Scene

DEFAULT_FPS = 15.0
DEFAULT_GRID_DURATION_S = 2.0


@dataclass
class Timeline:
    """Grids in time order (lazily), the span to render, and what the input was (for the sidecar)."""

    grids: Callable[[], Iterator[DepthGrid]]
    t0: float
    duration_s: float
    identity: dict[str, Any] = field(default_factory=dict)
    scene: Scene | None = None
    fps: float = DEFAULT_FPS
    frontend: Any = None  # the stereo front end that made the grids, if any (for pictures)
    frames: list[DepthGrid] | None = None  # the input's own grids, before a single one is held


def frame_times(duration_s: float, fps: float) -> np.ndarray:
    """The frame times (s) of ``duration_s`` at ``fps``: 0, 1/fps, ... while < duration_s."""
    return np.arange(int(math.ceil(duration_s * fps - 1e-9))) / fps


def scene_timeline(scene: Scene, resolved: Resolved, fps: float, duration_s: float | None,
                   identity: dict[str, Any]) -> Timeline:
    """The scene gridded with the preset's [grid] at ``fps`` for ``duration_s`` (default: the
    scene's own duration), :data:`~sonify.pipeline.ENCODE_CHUNK` frames cast at once (the chunk an
    offline encode takes). A scene where nothing moves is gridded once and re-timed."""
    duration = scene.duration_s if duration_s is None else duration_s
    g = resolved.grid

    static = all(o.velocity_mps == (0.0, 0.0) for o in scene.objects)

    def grids() -> Iterator[DepthGrid]:
        times = frame_times(duration, fps)
        if static and times.size:  # nothing moves: one grid, re-timed
            still = scene.grid(g.rows, g.cols, float(times[0]), supersample=g.supersample, min_height_m=g.min_height_m)
            yield from (still.at_time(float(t)) for t in times)
            return
        for k in range(0, times.size, ENCODE_CHUNK):  # a chunk of frames cast at once (Scene.grids: the same bits)
            yield from scene.grids(g.rows, g.cols, times[k:k + ENCODE_CHUNK].tolist(), supersample=g.supersample,
                                   min_height_m=g.min_height_m)

    return Timeline(grids=grids, t0=0.0, duration_s=duration, identity=identity, scene=scene, fps=fps)


def grid_file_timeline(path: Path, fps: float, duration_s: float | None) -> Timeline:
    """A grid file (.npz) as a timeline; its identity records the file's sha256 and frame count.

    A sequence is streamed (:class:`~sonify.inputs.grid_stream.GridSequenceFile`: validated once as
    whole arrays, then read a block of frames at a time), so its memory does not grow with its
    length; a single grid is loaded and held."""
    identity = {"kind": "grid", "path": str(path), "sha256": sha256_file(path)}
    if not GridSequenceFile.is_sequence(path):
        grids = load_grids(path)
        identity["frames"] = len(grids)
        return grids_timeline(grids, identity, fps, duration_s)
    seq = GridSequenceFile(path)
    identity["frames"] = seq.frames
    if seq.frames == 1:
        return grids_timeline(list(seq.grids()), identity, fps, duration_s)
    return _timed(seq.grids, seq.times, identity, duration_s)


def _timed(grids: Callable[[], Iterator[DepthGrid]], times: np.ndarray, identity: dict[str, Any],
           duration_s: float | None, frames: list[DepthGrid] | None = None) -> Timeline:
    """Grids at their own ``times`` (s): t0 the first, fps from the median step, the duration to
    one step past the last frame unless given."""
    step = float(np.median(np.diff(times)))
    duration = float(times[-1] - times[0] + step) if duration_s is None else duration_s
    return Timeline(grids=grids, t0=float(times[0]), duration_s=duration, identity=identity,
                    fps=1.0 / step, frames=frames)


def grids_timeline(grids: list[DepthGrid], identity: dict[str, Any], fps: float,
                   duration_s: float | None) -> Timeline:
    """One grid: held and re-timed at ``fps`` (default 2 s). A sequence: at its own times."""
    if len(grids) == 1:
        one = grids[0]
        duration = DEFAULT_GRID_DURATION_S if duration_s is None else duration_s

        def repeat() -> Iterator[DepthGrid]:
            for t in frame_times(duration, fps):
                yield one.at_time(float(t))

        return Timeline(grids=repeat, t0=0.0, duration_s=duration, identity=identity, fps=fps, frames=grids)
    return _timed(lambda: iter(grids), np.array([g.t for g in grids]), identity, duration_s, frames=grids)
