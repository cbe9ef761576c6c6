"""Frame sources for ``sonify live``: iterators of ``(capture_time_s, DepthGrid)`` paced by the wall clock.

``capture_time_s`` is ``time.perf_counter()`` seconds of the capture (what the sensor-timeout and
latency figures are measured from). A source ends cleanly when it has no more frames; ``close()``
(from another thread) ends it early.

Kinds (``--source KIND:TARGET``): ``scene:FILE`` (a scene gridded at the source's own times, paced
by the wall clock, with the current preset's [grid]), ``recording:FILE`` (a grid ``.npz``: a
sequence plays at its own timestamps, a single grid repeats at ``--fps``), and the stereo sources
``camera:N``/``camera:L,R``, ``video:FILE`` (side by side), ``pairs:DIR`` and ``recording:DIR``
(saved stereo frames), which run the starting preset's stereo front end
(:class:`sonify.inputs.live_source.StereoLiveSource`, ``--calib``).
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterator

from sonify.errors import InputError, ParameterError
from sonify.files import sha256_file
from sonify.grid import DepthGrid, load_grids
from sonify.scene import Scene

SOURCE_KINDS = ("camera", "video", "pairs", "scene", "recording")
#: Frames per second of a scene source and of a single repeated grid: the same default as
#: ``sonify render`` (sonify.inputs.timeline.DEFAULT_FPS), so live and offline grid a scene alike.
DEFAULT_FPS = 15.0


class _Paced:
    """Base of file sources: frames at their own times, paced by the wall clock; a frame that is
    already late when its turn comes is skipped in favour of the newest one that is due."""

    identity: dict[str, Any]

    def __init__(self, clock: Callable[[], float] = time.perf_counter) -> None:
        self.clock = clock
        self._stop = threading.Event()

    def close(self) -> None:
        self._stop.set()

    def _count(self) -> int:
        raise NotImplementedError

    def _time(self, i: int) -> float:  # frame i's time relative to the start
        raise NotImplementedError

    def _due(self, elapsed: float, i: int) -> int:
        """The newest frame due at ``elapsed`` (at least ``i``)."""
        n = self._count()
        while i + 1 < n and self._time(i + 1) <= elapsed:
            i += 1
        return i

    def _frame(self, i: int, t: float) -> DepthGrid:
        raise NotImplementedError

    def __iter__(self) -> Iterator[tuple[float, DepthGrid]]:
        start = self.clock()
        n = self._count()
        i = 0
        while i < n and not self._stop.is_set():
            wait = start + self._time(i) - self.clock()
            if wait > 0:
                if self._stop.wait(wait):
                    return
            else:
                i = self._due(self.clock() - start, i)
            t = self._time(i)
            yield start + t, self._frame(i, t)
            i += 1


class _Regular(_Paced):
    """Frames every 1/fps for duration_s (None: until closed)."""

    fps: float
    duration_s: float | None

    def _count(self) -> int:
        return int(math.ceil(self.duration_s * self.fps - 1e-9)) if self.duration_s else 2 ** 62

    def _time(self, i: int) -> float:
        return i / self.fps

    def _due(self, elapsed: float, i: int) -> int:
        return max(i, min(self._count() - 1, int(elapsed * self.fps + 1e-9)))


class SceneSource(_Regular):
    """``scene:FILE``: the scene's exact grid at ``fps``, gridded with ``grid_params()`` (the
    current preset's [grid]) for ``duration_s`` (default: the scene's own)."""

    def __init__(self, path: str | Path, grid_params: Callable[[], Any], fps: float = DEFAULT_FPS,
                 duration_s: float | None = None, clock: Callable[[], float] = time.perf_counter) -> None:
        super().__init__(clock)
        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: no such scene file")
        self.scene = Scene.load(path)
        self.grid_params, self.fps = grid_params, fps
        self.duration_s = self.scene.duration_s if duration_s is None else duration_s
        self.identity = {"kind": "scene", "path": str(path), "sha256": sha256_file(path), "fps": fps}

    def _frame(self, i: int, t: float) -> DepthGrid:
        g = self.grid_params()
        return self.scene.grid(g.rows, g.cols, t, supersample=g.supersample, min_height_m=g.min_height_m)


class RecordingSource(_Regular):
    """``recording:FILE``: a grid ``.npz``; a sequence at its own timestamps (relative to the
    first), a single grid repeated at ``fps`` for ``duration_s`` (default: until stopped)."""

    def __init__(self, path: str | Path, fps: float = DEFAULT_FPS, duration_s: float | None = None,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        super().__init__(clock)
        path = Path(path)
        if path.suffix.lower() != ".npz":
            raise InputError(f"{path}: a recording is a grid file (.npz)")
        from sonify.limits import check_grid_file

        check_grid_file(path)  # the budget render applies, from the header, before loading
        self.grids = load_grids(path)
        self.fps, self.duration_s = fps, duration_s
        self.identity = {"kind": "recording", "path": str(path), "sha256": sha256_file(path),
                         "frames": len(self.grids)}

    def _count(self) -> int:
        return len(self.grids) if len(self.grids) > 1 else super()._count()

    def _time(self, i: int) -> float:
        return self.grids[i].t - self.grids[0].t if len(self.grids) > 1 else i / self.fps

    def _due(self, elapsed: float, i: int) -> int:
        return _Paced._due(self, elapsed, i) if len(self.grids) > 1 else super()._due(elapsed, i)

    def _frame(self, i: int, t: float) -> DepthGrid:
        return self.grids[i] if len(self.grids) > 1 else self.grids[0].replace(t=t)


def parse_source(spec: str) -> tuple[str, str]:
    """``KIND:TARGET`` of a ``--source`` spec, or a one-line ParameterError naming the kinds."""
    kind, sep, target = spec.partition(":")
    if not sep or kind not in SOURCE_KINDS or not target:
        raise ParameterError(f"--source {spec!r} is not allowed: must be one of "
                             + ", ".join(f"{k}:..." for k in SOURCE_KINDS) + " (e.g. camera:0, scene:street.toml)")
    return kind, target


def open_source(spec: str, grid_params: Callable[[], Any], fps: float = DEFAULT_FPS,
                duration_s: float | None = None, *, preset: str = "visual-system", overrides: Any = (),
                calib: str | None = None):
    """The frame source named by a ``--source`` spec (see the module docstring). Stereo sources
    (``camera:``, ``video:``, ``pairs:``, ``recording:DIR``) run the front end of ``preset``."""
    kind, target = parse_source(spec)
    if kind == "scene":
        return SceneSource(target, grid_params, fps, duration_s)
    if kind == "recording" and not Path(target).is_dir():
        return RecordingSource(target, fps, duration_s)
    from sonify.inputs.live_source import StereoLiveSource

    return StereoLiveSource(spec, preset, list(overrides), calib, fps, duration_s)
