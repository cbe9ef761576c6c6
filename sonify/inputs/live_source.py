"""A live stereo source for ``sonify live``: (capture time, DepthGrid) pairs, paced like a camera.

Dependency direction: -> ``sonify.inputs.stereo_input``, ``sonify.pipeline`` (resolve), ``sonify.preset``.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Iterator

from sonify.grid import DepthGrid
from sonify.inputs.fusion_input import Fusion
from sonify.inputs.stereo_input import open_stereo, process
from sonify.pipeline import resolve
from sonify.preset import load_preset


class StereoLiveSource:
    """A live stereo source for ``sonify live``: (capture time on ``time.perf_counter``, DepthGrid)
    pairs. Cameras run as fast as frames arrive; files (video, pairs, recordings) are paced at
    their own timestamps. The front end is the starting preset's ([frontend], [grid], [camera]);
    ``fusion`` (``--depth``/``--range``) is merged into each frame's grid, matched by frame time."""

    def __init__(self, spec: str, preset: str, overrides: list[str], calib: str | None, fps: float,
                 duration_s: float | None = None, fusion: Fusion | None = None) -> None:
        resolved = resolve(load_preset(preset).with_overrides(overrides))
        self.fusion = fusion
        if fusion is not None:
            fusion.strict = False      # live: a bad depth frame is skipped and counted, the sound goes on
        self.source, self.frontend, self._identity = open_stereo(spec, resolved, fps, calib=calib, fusion=fusion)
        self.live = spec.startswith("camera:")
        if self.live:
            self.source.open()  # a missing camera is reported before the audio starts
        self.duration_s = duration_s
        self._stop = threading.Event()
        self.frame_errors = 0   # frames the front end could not process (skipped, counted, in the identity)

    @property
    def identity(self) -> dict:
        """What the sidecar records; with fusion, the frames each source was merged into so far."""
        if self.fusion is not None:
            self._identity["fusion"] = self.fusion.identity()
        if self.frame_errors:
            self._identity["frames_skipped"] = self.frame_errors
        return self._identity

    def close(self) -> None:
        self._stop.set()
        self.source.close()

    def __iter__(self) -> Iterator[tuple[float, DepthGrid]]:
        start = time.perf_counter()
        first = None
        for frame in self.source:
            if self._stop.is_set():
                return
            first = frame.t if first is None else first
            due = frame.t - first
            if self.duration_s is not None and due >= self.duration_s:
                return
            if self.live:
                captured = time.perf_counter()
            else:  # a file: wait for the frame's time, as a camera would deliver it
                captured = start + due
                wait = captured - time.perf_counter()
                if wait > 0 and self._stop.wait(wait):
                    return
            try:
                grid = process(self.frontend, frame, self.fusion)
            except Exception as e:   # one bad frame must not end the walker's guidance: skip it
                self.frame_errors += 1
                if self.frame_errors == 1:
                    print(f"sonify: warning: frame {frame.identity or frame.t} skipped "
                          f"({type(e).__name__}: {e}); later frames still play", file=sys.stderr)
                continue
            yield captured, grid
