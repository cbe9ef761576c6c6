"""``sonify live --record-grids OUT.npz``: the grids the pipeline encoded (the ones perceived: a
frame dropped as stale at the source is not in it), each at its capture time in seconds on the
session's clock (0 = the first audio callback, the start of ``--record``'s WAV). The file is a grid
sequence (:func:`sonify.grid.save_grids`), so ``sonify render OUT.npz`` and ``sonify live --source
recording:OUT.npz`` replay it; an offline render starts at its first frame, which is at
``t[0]`` seconds of the live recording.

The grids are held in memory (a 12x16 grid is about 2 kB: an hour at 30 fps about 200 MB) up to
the grid file's budget (:data:`sonify.limits.MAX_GRID_VALUES` per array, as ``sonify render``
reads it back); beyond it, and for a grid of another shape (a preset switch to another [grid]),
frames are left out and counted. Written once, at the end, under a temporary name then renamed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sonify.grid import DepthGrid, save_grids
from sonify.limits import MAX_GRID_VALUES


class GridRecorder:
    """:meth:`add` from the pipeline thread, :meth:`finish` from the main thread after it stopped."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.grids: list[DepthGrid] = []
        self.left_out = {"shape": 0, "budget": 0}

    def add(self, t_s: float, grid: DepthGrid) -> None:
        """Keep ``grid`` at ``t_s`` (seconds on the session clock; times only increase)."""
        if self.grids:
            first = self.grids[0]
            if (grid.shape, grid.hfov_deg, grid.vfov_deg, grid.max_range_m, sorted(grid.masks),
                    sorted(grid.columns)) != (first.shape, first.hfov_deg, first.vfov_deg, first.max_range_m,
                                              sorted(first.masks), sorted(first.columns)):
                self.left_out["shape"] += 1
                return
            if t_s <= self.grids[-1].t:
                t_s = self.grids[-1].t + 1e-6
        if (len(self.grids) + 1) * grid.shape[0] * grid.shape[1] > MAX_GRID_VALUES:
            self.left_out["budget"] += 1
            return
        self.grids.append(grid.at_time(t_s))

    def finish(self) -> Path | None:
        """Write the file (None, nothing written, when no frame was perceived)."""
        if not self.grids:
            return None
        save_grids(self.path, self.grids)
        return self.path

    def stats(self) -> dict[str, Any]:
        return {"frames": len(self.grids), "first_t_s": round(self.grids[0].t, 6) if self.grids else None,
                "left_out": dict(self.left_out)}
