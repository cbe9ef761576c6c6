"""What happens to each frame of a live run: dropped when stale, its age when encoded, the counts.

Frames are dropped, never queued (issue 21): a grid whose frame is older than one frame interval
when the front end has it ready is dropped (``dropped_stale``), because the next capture is already
fresher — but never two in a row, so a front end that is slower than the camera halves the frame
rate, each grid at most one interval plus one front-end run old, instead of silencing the guidance
(which would sound the sensor-lost cue while the sensor works). Ages are seconds from the capture
(``time.perf_counter``) to the moment the stage looks at the frame.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from sonify.session.mixer import percentiles

#: Grid ages at encode kept for the stats (the last 2^16 frames: 36 minutes at 30 fps).
AGES = 1 << 16


class FrameLog:
    """Counts and ages of a live run's frames; ``interval()`` is the stale limit (s)."""

    def __init__(self, source: Any, fps: float) -> None:
        self.source, self.fps = source, fps
        self.stale = 0            # grids dropped as too old when ready
        self._stale_before = False
        self.ages = np.zeros(AGES)
        self.n = 0

    def interval(self) -> float:
        """The source's frame spacing (s): its own ``frame_interval_s`` (a camera measures it),
        else 1/--fps."""
        return float(getattr(self.source, "frame_interval_s", None) or 1.0 / self.fps)

    def fresh(self, capture_t: float) -> bool:
        """Whether a grid ready now, of a frame captured at ``capture_t``, goes on (else: counted
        as stale and dropped; never two in a row)."""
        if time.perf_counter() - capture_t > self.interval() and not self._stale_before:
            self.stale += 1
            self._stale_before = True
            return False
        self._stale_before = False
        return True

    def encoded(self, capture_t: float, now: float) -> None:
        """The pipeline took the frame captured at ``capture_t`` at ``now``."""
        self.ages[self.n % AGES] = now - capture_t
        self.n += 1

    def stats(self, source_frames: int, applied: int, at_source: int, replaced: int) -> dict[str, Any]:
        """Frames captured and dropped at each stage, and the grids' age when encoded (s)."""
        at_capture = int(getattr(self.source, "dropped_frames", 0))
        return {"source": source_frames, "applied": applied,
                "dropped": at_capture + self.stale + at_source,
                "dropped_at_capture": at_capture, "dropped_stale": self.stale, "dropped_at_source": at_source,
                "replaced_before_played": replaced, "frame_interval_s": round(self.interval(), 6),
                "age_at_encode_s": percentiles(self.ages[:min(self.n, AGES)])}
