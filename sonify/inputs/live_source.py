"""A live stereo source for ``sonify live``: (capture time, DepthGrid) pairs, paced like a camera.

Dependency direction: -> ``sonify.inputs.stereo_input``, ``sonify.pipeline`` (resolve), ``sonify.preset``.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import TYPE_CHECKING, Iterator

from sonify.grid import DepthGrid
from sonify.inputs.fusion_input import Fusion
from sonify.inputs.stereo_input import open_stereo, process
from sonify.pipeline import resolve
from sonify.preset import load_preset

if TYPE_CHECKING:
    from sonify.stereo import StereoFrame


class StereoLiveSource:
    """A live stereo source for ``sonify live``: (capture time on ``time.perf_counter``, DepthGrid)
    pairs. Cameras run as fast as frames arrive; files (video, pairs, recordings) are paced at
    their own timestamps. The front end is the starting preset's ([frontend], [grid], [camera]);
    ``fusion`` (``--depth``/``--range``) is merged into each frame's grid, matched by frame time.

    Two threads, so that frames are dropped, never queued: a capture thread (``sonify-capture``)
    reads the source as it delivers (a camera continuously, draining OpenCV's own buffer; a file
    at its frames' times) and keeps only the newest frame in one slot; the thread iterating this
    object runs the front end on whatever is newest when it is free (OpenCV's matcher releases the
    GIL, so capture, encoding and the audio go on meanwhile). A frame replaced in the slot before
    the front end took it, or read from a file after the next one was already due, is dropped and
    counted in ``dropped_frames``; it is never processed late."""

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
        self.dropped_frames = 0  # captured frames superseded before the front end took them
        #: Seconds between captured frames (the stale-grid limit of sonify.live.session): the
        #: files' own spacing, a camera's measured one (1/fps until it is known).
        self.frame_interval_s = _spacing(getattr(self.source, "times", None)) or 1.0 / fps
        self._slot: StereoFrame | None = None
        self._slot_t = 0.0
        self._ended = False
        self._cond = threading.Condition()
        self._capturing = False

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
        with self._cond:
            self._cond.notify_all()
        if not self.live or not self._capturing:
            self.source.close()   # (a camera being read is released by its capture thread)

    def _publish(self, frame: StereoFrame | None, captured: float) -> None:
        """Put ``frame`` in the slot (None: the source ended), replacing an unprocessed one."""
        with self._cond:
            if frame is None:
                self._ended = True
            else:
                if self._slot is not None:
                    self.dropped_frames += 1
                self._slot, self._slot_t = frame, captured
            self._cond.notify_all()

    def _capture(self) -> None:
        """The capture thread: the source's frames into the slot, as they are captured."""
        start = time.perf_counter()
        first = None
        last = None
        try:
            for frame in self.source:
                if self._stop.is_set():
                    return
                first = frame.t if first is None else first
                due = frame.t - first
                if self.duration_s is not None and due >= self.duration_s:
                    return
                if self.live:
                    captured = time.perf_counter()
                    if last is not None:  # a camera's spacing, smoothed (the stale limit)
                        self.frame_interval_s += 0.1 * (captured - last - self.frame_interval_s)
                    last = captured
                else:  # a file: wait for the frame's time, as a camera would deliver it
                    captured = start + due
                    wait = captured - time.perf_counter()
                    if wait > 0:
                        if self._stop.wait(wait):
                            return
                    elif -wait > self.frame_interval_s:  # read after the next one was due: too old
                        self.dropped_frames += 1
                        continue
                self._publish(frame, captured)
        except Exception as e:   # a source that fails ends like one that stops: the sensor-lost cue
            print(f"sonify: warning: the stereo source failed ({type(e).__name__}: {e})", file=sys.stderr)
        finally:
            if self.live:
                self.source.close()
            self._publish(None, 0.0)

    def _take(self) -> tuple[StereoFrame, float] | None:
        """The newest captured frame (waiting for one), or None when the source ended or closed."""
        with self._cond:
            while self._slot is None and not self._ended and not self._stop.is_set():
                self._cond.wait(0.1)
            if self._slot is None or self._stop.is_set():
                return None
            item = self._slot, self._slot_t
            self._slot = None
            return item

    def __iter__(self) -> Iterator[tuple[float, DepthGrid]]:
        capture = threading.Thread(target=self._capture, name="sonify-capture", daemon=True)
        self._capturing = True
        capture.start()
        try:
            while True:
                item = self._take()
                if item is None:
                    return
                frame, captured = item
                try:
                    grid = process(self.frontend, frame, self.fusion)
                except Exception as e:   # one bad frame must not end the walker's guidance: skip it
                    self.frame_errors += 1
                    if self.frame_errors == 1:
                        print(f"sonify: warning: frame {frame.identity or frame.t} skipped "
                              f"({type(e).__name__}: {e}); later frames still play", file=sys.stderr)
                    continue
                yield captured, grid
        finally:
            self.close()
            capture.join(timeout=2.0)


def _spacing(times) -> float | None:
    """The median spacing (s) of increasing frame times, None for fewer than two."""
    if times is None or len(times) < 2:
        return None
    import numpy as np

    d = np.diff(np.asarray(times, dtype=np.float64))
    return float(np.median(d)) if np.all(np.isfinite(d)) else None
