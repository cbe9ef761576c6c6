"""A stereo INPUT opened (pair, directory of pairs, recording, side-by-side video, camera) and, for
offline renders, run through its front end into a timeline of grids.

Dependency direction: -> ``sonify.inputs.frontend``, ``sonify.inputs.timeline``,
``sonify.pipeline`` (Resolved), ``sonify.stereo`` (imported when opened), the contracts.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from sonify.errors import InputError
from sonify.files import sha256_file
from sonify.grid import DepthGrid
from sonify.inputs.frontend import calibration_for, stereo_frontend
from sonify.inputs.fusion_input import Fusion
from sonify.inputs.timeline import Timeline, grids_timeline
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


def stereo_timeline(spec: str, resolved: Resolved, fps: float, duration_s: float | None, *,
                    right: str | None = None, calib: str | None = None, fusion: Fusion | None = None) -> Timeline:
    """Run the front end over every frame of a stereo input (each grid merged with ``fusion``'s
    matched reading); the grids then play at their times."""
    source, fe, identity = open_stereo(spec, resolved, fps, right=right, calib=calib, fusion=fusion)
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
