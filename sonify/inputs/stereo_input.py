"""A stereo INPUT opened (pair, directory of pairs, recording, side-by-side video, camera) and, for
offline renders, run through its front end into a timeline of grids.

Dependency direction: -> ``sonify.inputs.frontend``, ``sonify.inputs.timeline``,
``sonify.pipeline`` (Resolved), ``sonify.stereo`` (imported when opened), the contracts.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Iterator

import numpy as np

from sonify.errors import InputError
from sonify.files import sha256_file
from sonify.grid import DepthGrid
from sonify.inputs.frontend import calibration_for, stereo_frontend
from sonify.inputs.fusion_input import Fusion
from sonify.inputs.timeline import Timeline, _timed, grids_timeline
from sonify.pipeline import Resolved

STEREO_VIDEO = (".mp4", ".avi", ".mkv", ".mov", ".m4v", ".webm")


def _files_sha256(paths: list[Path]) -> str:
    """One sha256 over the files' own sha256 digests, in the order given."""
    h = hashlib.sha256()
    for p in paths:
        h.update(sha256_file(p).encode())
    return h.hexdigest()


def open_stereo(spec: str, resolved: Resolved, fps: float, *, right: str | None = None,
                calib: str | None = None, fusion: Fusion | None = None):
    """(source, front end, identity) for a stereo INPUT: a pair (``right`` given), a directory of
    pairs, a recording directory, a side-by-side video, or a ``camera:``/``video:``/``pairs:``/
    ``recording:`` spec. ``fusion`` (``--depth``/``--range``) is bound to the front end and the
    camera's mounting (the source's own, else the preset's [camera]) and named in the identity."""
    from sonify import stereo

    source = stereo.open_source(spec, fps=fps, right=right)
    try:
        cal = calibration_for(source, calib, spec)
        mounting = getattr(source, "mounting", None)
        fe = stereo_frontend(resolved, cal, mounting=mounting)
        if fusion is not None:
            fusion.bind(fe, mounting or (resolved.camera.height_m, resolved.camera.pitch_deg))
    except BaseException:
        source.close()
        raise
    path = Path(spec.partition(":")[2] if ":" in spec and not Path(spec).exists() else spec)
    files = [path] + ([Path(right)] if right else [])
    if path.is_dir():
        files = sorted(p for p in path.rglob("*") if p.is_file())
    identity = {"kind": "stereo", "source": source.name or spec, "path": str(path),
                "sha256": _files_sha256(files) if all(f.is_file() for f in files) else None,
                "calibration": calib}
    if fusion is not None:
        identity["fusion"] = fusion.identity()
    return source, fe, identity


def process(fe, frame, fusion: Fusion | None) -> DepthGrid:
    """The grid of one stereo frame, merged with its matched second depth source if any."""
    grid = fe.process(frame)
    if fusion is not None:
        grid = fusion.apply(grid, frame.t, frame.left.shape[:2])
    return grid


def source_times(source) -> np.ndarray | None:
    """The frame times (s) of a stereo source, known without running the front end: a directory's
    stems/timestamps, a pair's one time, a video's frames counted by grabbing them (no decoding
    into images, no front end) at its fps. None for a source that cannot tell (a camera)."""
    import math

    from sonify import stereo

    if isinstance(source, stereo.PairSource):
        return np.array([source.t])
    if isinstance(source, stereo.DirectorySource):
        return np.asarray(source.times, dtype=np.float64)
    if isinstance(source, stereo.VideoSource):
        import cv2

        cap = cv2.VideoCapture(str(source.path))
        try:
            fps = source.fps_override or cap.get(cv2.CAP_PROP_FPS) or 0.0
            if not (fps and math.isfinite(fps) and fps > 0):
                fps = 30.0   # as VideoSource.__iter__
            n = 0
            while (source.max_frames is None or n < source.max_frames) and cap.grab():
                n += 1
        finally:
            cap.release()
        return np.arange(n) / fps
    return None


def stereo_timeline(spec: str, resolved: Resolved, fps: float, duration_s: float | None, *,
                    right: str | None = None, calib: str | None = None, fusion: Fusion | None = None) -> Timeline:
    """The grids of a stereo input (each merged with ``fusion``'s matched reading), at their times.

    When the source tells its frame times up front (:func:`source_times`), the timeline streams:
    t0 and the duration come from those times and the front end runs frame by frame as the render
    pulls the grids (a fresh front end per pass), so memory does not grow with the input's length.
    A single frame, or a source that cannot tell its times, is run through the front end at once."""
    source, fe, identity = open_stereo(spec, resolved, fps, right=right, calib=calib, fusion=fusion)
    try:
        times = source_times(source)
    except BaseException:
        source.close()
        raise
    if times is not None and len(times) > 1:
        if duration_s is not None:   # the frames whose time from the first is within the duration
            times = times[:max(1, int(np.count_nonzero(times - times[0] < duration_s)))]
        return _streamed(source, fe, identity, times, resolved, calib, spec, fusion, duration_s)
    grids: list[DepthGrid] = []
    with source:
        for frame in source:
            if duration_s is not None and grids and frame.t - grids[0].t >= duration_s:
                break
            grids.append(process(fe, frame, fusion))
    if not grids:
        raise InputError(f"{spec}: the stereo input has no frames")
    identity["frames"] = len(grids)
    if fusion is not None:
        identity["fusion"] = fusion.identity()   # with the frames each source was merged into
    timeline = grids_timeline(grids, identity, fps, duration_s)
    timeline.frontend = fe
    return timeline


def _streamed(source, fe, identity: dict, times: np.ndarray, resolved: Resolved, calib: str | None, spec: str,
              fusion: Fusion | None, duration_s: float | None) -> Timeline:
    """A timeline whose ``grids()`` runs the front end over the first ``len(times)`` frames of
    ``source`` lazily. The identity's ``frames`` is known up front; its ``fusion`` entry (the frames
    each source was merged into) is refreshed as frames are processed, so it is complete when the
    pass ends (the sidecar is made after the render)."""
    n = len(times)
    identity["frames"] = n
    passes = [0]
    timeline: Timeline

    def grids() -> Iterator[DepthGrid]:
        front = fe
        if passes[0]:   # a later pass starts as the first did: a fresh front end, fresh fusion counts
            front = stereo_frontend(resolved, calibration_for(source, calib, spec),
                                    mounting=getattr(source, "mounting", None))
            if fusion is not None:
                fusion.used = {k: 0 for k in fusion.used}
                fusion.skipped = 0
                fusion.bind(front, getattr(source, "mounting", None)
                            or (resolved.camera.height_m, resolved.camera.pitch_deg))
        passes[0] += 1
        timeline.frontend = front
        k = 0
        try:
            for frame in source:
                if k >= n:
                    break
                grid = process(front, frame, fusion)
                k += 1
                if fusion is not None:
                    identity["fusion"] = fusion.identity()
                yield grid
        finally:
            source.close()
        if k < n:
            raise InputError(f"{spec}: the stereo input ended after {k} of its {n} frames")

    timeline = _timed(grids, times, identity, duration_s)
    timeline.frontend = fe
    return timeline
