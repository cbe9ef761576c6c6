"""One INPUT argument of ``sonify render``/``grid`` opened as a timeline, by what it names.

Dependency direction: -> ``sonify.inputs.stereo_input``, ``sonify.inputs.timeline``,
``sonify.pipeline`` (Resolved), the contracts.
"""

from __future__ import annotations

import math
from pathlib import Path

from sonify.errors import InputError, ParameterError
from sonify.files import sha256_file
from sonify.inputs.fusion_input import Fusion
from sonify.inputs.stereo_input import STEREO_VIDEO, stereo_timeline
from sonify.inputs.timeline import DEFAULT_FPS, Timeline, grid_file_timeline, scene_timeline
from sonify.pipeline import Resolved
from sonify.scene import Scene


def check_timing(fps: float, duration_s: float | None) -> None:
    """--fps (frames per second, > 0 and <= 1000) and --duration (s, > 0 and <= 24 h, or None:
    the input's own), one line each when out of range."""
    if not (math.isfinite(fps) and 0 < fps <= 1000):
        raise ParameterError(f"--fps {fps} is not allowed: must be > 0 and <= 1000")
    if duration_s is not None and not (math.isfinite(duration_s) and 0 < duration_s <= 24 * 3600):
        raise ParameterError(f"--duration {duration_s} is not allowed: must be > 0 s and <= 24 h")


def open_input(spec: str, resolved: Resolved, fps: float = DEFAULT_FPS, duration_s: float | None = None,
               *, right: str | None = None, calib: str | None = None, fusion: Fusion | None = None) -> Timeline:
    """An INPUT of ``sonify render``/``grid``: a grid file (.npz), a scene file (.toml), or a stereo
    input (a left image with ``right``, a directory of pairs or a recording, a side-by-side
    video, or a prefixed ``pairs:``/``video:``/``recording:`` spec) with ``calib``, and for a stereo
    input only, ``fusion`` (``--depth``/``--range``: :mod:`sonify.inputs.fusion_input`)."""
    check_timing(fps, duration_s)
    path = Path(spec)
    kind = spec.partition(":")[0]
    if right is not None or (not path.exists() and kind in ("pairs", "video", "recording", "camera")):
        return stereo_timeline(spec, resolved, fps, duration_s, right=right, calib=calib, fusion=fusion)
    if not path.exists():
        raise InputError(f"{spec}: no such input file")
    suffix = path.suffix.lower()
    if path.is_dir() or suffix in STEREO_VIDEO:
        return stereo_timeline(spec, resolved, fps, duration_s, calib=calib, fusion=fusion)
    if fusion is not None:
        raise InputError(f"{spec}: --depth/--range fuse with a stereo input only (pairs, a video, --left/--right)")
    if suffix == ".npz":
        return grid_file_timeline(path, fps, duration_s)
    if suffix == ".toml":
        scene = Scene.load(path)
        identity = {"kind": "scene", "path": str(path), "sha256": sha256_file(path)}
        return scene_timeline(scene, resolved, fps, duration_s, identity)
    raise InputError(f"{spec}: unknown input kind {suffix or '(no extension)'}; allowed: a grid file (.npz), "
                     "a scene file (.toml), a directory of stereo pairs, a side-by-side video, or --left/--right")
