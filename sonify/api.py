"""sonify's Python API: render an input to arrays in a script, with a preset and overrides, as
``sonify render`` does, for experiments that build their stimuli in Python (see docs/api.md).

``render(input, preset, overrides)`` returns the samples (float32, (n, 2), full scale 1.0), the
belt schedule and the events that ``sonify render`` would have written to its WAV, belt CSV and
sidecar: both go through :func:`resolve_preset`, :func:`open_timeline` and
:func:`sonify.render.offline.render_offline`, the CLI streaming the samples to its WAV, this
module keeping them in memory (the same samples: the sinks only store them).

``input`` is what ``sonify render`` takes as INPUT (a scene ``.toml``, a grid ``.npz``, a folder
of stereo pairs, a recording, a side-by-side video, ``pairs:DIR``...), a ``(left, right)`` pair of
image paths (``--left``/``--right``), a :class:`~sonify.grid.DepthGrid` (held and re-timed at
``fps``, 2 s by default, as a single-grid file is), a list of DepthGrids (played at their own
times, which must increase strictly), or a :class:`~sonify.scene.Scene`.

Dependency direction: -> ``sonify.pipeline``, ``sonify.preset``, ``sonify.inputs``,
``sonify.render.offline``, ``sonify.limits`` and the contracts; the CLI's ``render`` imports this
module, never the reverse.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Iterable, Sequence, Union

import numpy as np

from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.haptics.schedule import BeltSchedule
from sonify.inputs.open import check_timing, open_input
from sonify.inputs.timeline import DEFAULT_FPS, Timeline, grids_timeline, scene_timeline
from sonify.limits import check_input_file, check_timeline
from sonify.pipeline import Resolved, resolve
from sonify.preset import ENCODER_PREFIX, load_preset
from sonify.render.offline import render_offline
from sonify.scene import Scene

__all__ = ["DEFAULT_PRESET", "Result", "demo_scene", "open_timeline", "render", "resolve_preset"]

#: The preset ``sonify render`` uses without --preset or --encoder.
DEFAULT_PRESET = "visual-system"

PathLike = Union[str, "os.PathLike[str]"]
Input = Union[PathLike, tuple, DepthGrid, Sequence[DepthGrid], Scene]


@dataclass
class Result:
    """One render in memory: what ``sonify render`` writes, as arrays."""

    #: float32 (samples, 2): left, right; full scale 1.0, never above the preset's
    #: ``[audio] ceiling_dbfs``; what the CLI's FLOAT WAV holds, sample for sample
    audio: np.ndarray
    #: Hz (the preset's ``[audio] sample_rate``)
    sample_rate: int
    #: the belt schedule (:class:`sonify.haptics.schedule.BeltSchedule`: ``rows()`` are
    #: (t_s, motor, duty) as the --belt CSV, ``duty_at(t)``, ``motors``); None when the preset's
    #: encoder drives no belt
    belt: BeltSchedule | None
    #: the events played, each a dict ``{"name", "t" (s from the render's start), "data"}``
    #: (alerts, no_depth, and the session's sensor_lost/sensor_resumed)
    events: list[dict]
    #: the JSON sidecar ``sonify render`` writes beside its WAV (``subtype`` FLOAT)
    sidecar: dict[str, Any]
    #: the preset as resolved: its encoder and every section's parameters
    resolved: Resolved

    @property
    def duration_s(self) -> float:
        """The audio's length, s."""
        return self.audio.shape[0] / self.sample_rate


def demo_scene() -> Path:
    """The street scene ``sonify demo`` renders (package data ``sonify/data/demo-street.toml``): a
    scene file to try the API on without an input of one's own."""
    return Path(str(resources.files("sonify") / "data" / "demo-street.toml"))


def resolve_preset(preset: PathLike | None = None, overrides: Iterable[str] = (), *,
                   encoder: str | None = None) -> Resolved:
    """``preset`` (a shipped or plug-in preset's name, or a preset file; None: ``visual-system``)
    with ``overrides`` (``"section.key=value"`` strings, as ``--set``), every section checked; or,
    with ``encoder`` instead, that registered encoder with its defaults and no preset file
    (``--encoder``). A mistake is one :class:`~sonify.errors.ParameterError` line."""
    if isinstance(overrides, str):
        overrides = [overrides]
    if encoder is not None:
        if preset is not None:
            raise ParameterError(f"give a preset ({preset}) or an encoder ({encoder}), not both")
        spec: PathLike = ENCODER_PREFIX + encoder
    else:
        spec = DEFAULT_PRESET if preset is None else preset
    return resolve(load_preset(spec).with_overrides(list(overrides)))


def _digest(grids: Sequence[DepthGrid]) -> str:
    """sha256 of the grids' arrays and fields (what a sidecar records of an in-memory input)."""
    h = hashlib.sha256()
    for g in grids:
        h.update(np.ascontiguousarray(g.distance, dtype=np.float32).tobytes())
        h.update(np.ascontiguousarray(g.confidence, dtype=np.float32).tobytes())
        h.update(repr((g.shape, g.hfov_deg, g.vfov_deg, g.t, g.max_range_m, sorted(g.masks))).encode())
        for name in sorted(g.masks):
            h.update(np.ascontiguousarray(g.masks[name], dtype=bool).tobytes())
    return h.hexdigest()


def _grids_input(grids: Sequence[DepthGrid], fps: float, duration: float | None) -> Timeline:
    grids = list(grids)
    if not grids:
        raise ParameterError("an empty list of grids: give at least one DepthGrid")
    bad = next((i for i, g in enumerate(grids) if not isinstance(g, DepthGrid)), None)
    if bad is not None:
        raise ParameterError(f"grid {bad} of the list is a {type(grids[bad]).__name__}, not a DepthGrid")
    if any(g.shape != grids[0].shape for g in grids):
        raise ParameterError(f"the grids differ in shape; a sequence keeps one shape ({grids[0].shape})")
    times = np.array([g.t for g in grids], dtype=np.float64)
    if not np.all(np.isfinite(times)) or (len(grids) > 1 and np.any(np.diff(times) <= 0)):
        raise ParameterError("the grids' times t (s) must be finite and increase strictly")
    identity = {"kind": "grids", "source": "python", "frames": len(grids), "sha256": _digest(grids)}
    return grids_timeline(grids, identity, fps, duration)


def open_timeline(input: Input, resolved: Resolved, *, fps: float | None = None, duration: float | None = None,
                  calib: PathLike | None = None, fusion: Any = None, png: bool = False) -> Timeline:
    """``input`` (see the module docstring) as the timeline ``sonify render`` plays: ``fps``
    frames per second for scenes and single grids (None: 15), ``duration`` s (None: the input's
    own), ``calib`` the stereo calibration of a stereo input, ``fusion`` a second depth source
    (:func:`sonify.inputs.fusion_input.open_fusion`); its sizes checked against the budgets
    (:mod:`sonify.limits`; ``png``: also a picture's) before anything is allocated."""
    fps = DEFAULT_FPS if fps is None else float(fps)
    duration = None if duration is None else float(duration)
    calib = None if calib is None else os.fspath(calib)
    if isinstance(input, (str, os.PathLike)) or (
            isinstance(input, tuple) and len(input) == 2 and all(isinstance(x, (str, os.PathLike)) for x in input)):
        spec, right = (os.fspath(input), None) if not isinstance(input, tuple) else map(os.fspath, input)
        check_input_file(spec)
        timeline = open_input(spec, resolved, fps=fps, duration_s=duration, right=right, calib=calib, fusion=fusion)
    else:
        check_timing(fps, duration)
        if fusion is not None:
            raise ParameterError("fusion needs a stereo input (pairs, a video, a left/right pair)")
        if isinstance(input, Scene):
            timeline = scene_timeline(input, resolved, fps, duration, {"kind": "scene", "source": "python",
                                                                       "name": input.name})
        elif isinstance(input, DepthGrid):
            timeline = _grids_input([input], fps, duration)
        elif isinstance(input, (list, tuple)):
            timeline = _grids_input(input, fps, duration)
        else:
            raise ParameterError(f"cannot render a {type(input).__name__}: give a path (scene .toml, grid .npz, "
                                 "pairs folder, video), a (left, right) pair of images, a DepthGrid, a list of "
                                 "DepthGrids or a Scene")
    check_timeline(timeline, resolved, png)
    return timeline


def render(input: Input, preset: PathLike | None = None, overrides: Iterable[str] = (), *,
           encoder: str | None = None, fps: float | None = None, duration: float | None = None,
           calib: PathLike | None = None, seed: int | None = None) -> Result:
    """Render ``input`` with ``preset`` and ``overrides`` (or ``encoder`` with its defaults) to
    arrays: the samples, belt schedule, events and sidecar of ``sonify render INPUT --preset
    PRESET --set OVERRIDE ... [--fps FPS] [--duration S] [--calib CALIB] [--seed SEED]``, with the
    same defaults (visual-system, 15 fps, the input's own duration). ``seed`` is recorded in the
    sidecar. Errors a user can make are one-line :class:`~sonify.errors.SonifyError` s."""
    resolved = resolve_preset(preset, overrides, encoder=encoder)
    timeline = open_timeline(input, resolved, fps=fps, duration=duration, calib=calib)
    out = render_offline(timeline, resolved, seed=seed)
    schedule = out.schedule if out.schedule.motors else None
    return Result(audio=out.rendered.audio, sample_rate=out.rendered.sample_rate, belt=schedule,
                  events=list(out.rendered.events), sidecar=out.sidecar, resolved=resolved)
