"""Unknown that blocks the way, for the sound encoders (tonal, objects, scan): where it is and the
timbre it sounds with. Silence means "clear" to a walker, so an unknown that could hide something
in the way must sound; one that is sky, out of view or above the head must not.

On grids with ground evidence and a pose, the walkable-space model (:mod:`sonify.walkable`) says
what an unknown cell means: it sounds at G when the ground is seen clear only up to G (a blank
wall, a fence whose stripes the matcher cannot read), and at the nearest depth something could
stand there unseen when nothing is known; cells a modifier hid stay silent (the modifier chose
that). An unseen patch must be there in consecutive frames, as for the belts
(:meth:`sonify.walkable.Memory.confirmed`).

The unknown timbre: the cell's (or object's) pitch and a second tone a quarter tone above
(×2^(1/24), never a pitch of any 12-tone ladder), each at ``UNKNOWN_SPLIT`` of the amplitude (the
pair carries one voice's power), beating at about 3 % of the pitch (6 Hz at 200 Hz): a rough sound
no measured surface makes.

Private to the encoders package; imports only the leaves.
"""

from __future__ import annotations

import math

import numpy as np

from sonify.encoders._haptic import has_evidence
from sonify.grid import DepthGrid
from sonify.walkable import UNKNOWN, UNSEEN, Body, Footprints, Memory, footprints

UNKNOWN_RATIO = 2.0 ** (1.0 / 24.0)
UNKNOWN_SPLIT = 1.0 / math.sqrt(2.0)


def unknown_depths(grid: DepthGrid, min_height_m: float, head_height_m: float, cache: dict | None = None,
                   state: dict | None = None) -> np.ndarray:
    """Per cell (flat, float64): the depth Z (m) at which an unknown cell blocks the way between
    ``min_height_m`` and ``head_height_m`` above the ground; NaN where it does not sound (measured
    cells, sky, out of view, hidden, grids without evidence). ``state``: the stream's memory (kept
    under ``"memory"``), for the confirmation over frames."""
    out = np.full(grid.distance.size, np.nan)
    if not has_evidence(grid):
        return out
    if not np.isnan(grid.distance).any():  # nothing unknown (hidden cells are not unknown to a sound preset)
        if state is not None:
            state.setdefault("memory", Memory()).confirmed(grid, Footprints.empty())  # (its history goes on)
        return out
    fp = footprints(grid, Body(min_height_m=min_height_m, head_height_m=head_height_m), cache)
    if state is not None:
        fp = state.setdefault("memory", Memory()).confirmed(grid, fp)
    sel = np.isin(fp.kind, (UNSEEN, UNKNOWN))
    cells = fp.cell[sel]
    ok = ~grid.mask("hidden").reshape(-1)[cells]
    out[cells[ok]] = fp.depth_m[sel][ok]
    return out


def unknown_grid(grid: DepthGrid, depths: np.ndarray) -> DepthGrid:
    """``grid`` with only its sounding unknown cells, at their depths (the rest free): for
    segmenting them into objects of their own."""
    d = np.where(np.isnan(depths), np.inf, depths).reshape(grid.shape).astype(np.float32)
    return grid.replace(distance=d, confidence=np.ones(grid.shape, np.float32), masks={}, columns={})
