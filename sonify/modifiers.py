"""Modifiers: DepthGrid -> DepthGrid filters a preset chains before its encoder (Sound of Vision's
"modifiers of the main encodings": tools that convey less than the whole scene).

In a preset, each ``[[modifier]]`` table names one and sets its parameters; they apply in the
order written, before the encoder, in every path (offline renders, live, scripted renders,
stimuli)::

    [[modifier]]
    name = "max-range"
    distance_m = 3.0

    [[modifier]]
    name = "flashlight"
    width_deg = 30.0

Unknown names, unknown keys and out-of-range values are refused in one line by ``sonify presets
check`` (and by every command that loads the preset); ``--set modifier.N.key=value`` changes the
N-th table (1-based).

"Free" versus "silent"
----------------------
A grid cell at ``+inf`` means *measured and free out to max_range_m*. The modifiers keep that
meaning true:

- ``max-range`` makes cells beyond ``distance_m`` **free**, honestly: it also lowers the grid's
  ``max_range_m`` to ``distance_m`` (and caps ``columns["ground_clear_m"]`` there), so ``+inf``
  still says exactly what is known: nothing nearer than the new range. Unknown cells stay unknown.
- ``flashlight`` and ``frontal-selector`` make the cells they leave out **silent**, not free: the
  cell becomes ``+inf`` (so every encoder, even one that knows nothing of modifiers, stops sounding
  it) *and* is flagged in ``masks["hidden"]``. A hidden cell says nothing about the world: an
  encoder that reasons about safety (free paths, "no free path" alerts) must treat hidden cells as
  unknown, never as free. A hidden cell also loses its ``hole`` flag (the modifier hides
  everything there); the ground evidence (``ground``/``sky`` masks, column arrays) is left as
  measured.

The modifiers (parameters in their dataclasses below):

- ``flashlight``: only the cells whose centre ray lies within a cone of ``width_deg`` (full
  angle) around the walking heading: the camera's heading on the ground (its optical axis with
  the pitch and roll of the grid's pose taken out), not the tilted optical axis, so a chest camera
  pitched 10 degrees down still hears a sign at head height ahead. Without a pose: the optical axis.
- ``frontal-selector``: only the nearest object (:mod:`sonify.objects`) that is straight ahead: one
  with a cell whose centre ray's azimuth on the ground lies within ``±ahead_deg`` of the walking
  heading (plus half a column); nothing when none is.
- ``max-range``: obstacles beyond ``distance_m`` are dropped (free within the shorter range).

Dependency direction: a leaf-like module: imports :mod:`sonify.grid`, :mod:`sonify.objects`,
:mod:`sonify.walkable` (the ground frame), :mod:`sonify.params`, :mod:`sonify.errors` only; :mod:`sonify.pipeline` builds the chain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping, Sequence

import numpy as np

from sonify.errors import ParameterError, did_you_mean
from sonify.grid import DepthGrid
from sonify.objects import ObjectParams, label_objects
from sonify.params import build, param, to_table
from sonify.walkable.space import ground_axes

#: The mask naming the cells a modifier silenced (not free: see the module docstring).
HIDDEN = "hidden"


def hide(grid: DepthGrid, hidden: np.ndarray) -> DepthGrid:
    """``grid`` with the cells of ``hidden`` silenced: distance +inf, ``masks["hidden"]`` set (or
    extended), their ``hole`` flag cleared."""
    if not hidden.any():
        return grid
    d = np.where(hidden, np.float32(np.inf), grid.distance)
    masks = dict(grid.masks)
    masks[HIDDEN] = grid.mask(HIDDEN) | hidden
    if "hole" in masks:
        masks["hole"] = masks["hole"] & ~hidden
    return grid.replace(distance=d, masks=masks)


class Modifier:
    """One modifier: ``name``, ``description``, ``Params`` and ``apply(grid) -> DepthGrid`` (pure:
    the same grid always gives the same result; no memory between frames)."""

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    Params: ClassVar[type]

    def __init__(self, params: Any = None) -> None:
        self.params = params if params is not None else self.Params()

    def apply(self, grid: DepthGrid) -> DepthGrid:
        raise NotImplementedError

    def as_json(self) -> dict[str, Any]:
        return {"name": self.name, **to_table(self.params)}


@dataclass(frozen=True)
class FlashlightParams:
    width_deg: float = param(30.0, gt=0, max=180, doc="full angle of the cone around the walking heading, degrees")


class Flashlight(Modifier):
    name = "flashlight"
    description = "only the cells within a central cone (a beam that follows the head)"
    Params = FlashlightParams

    def apply(self, grid: DepthGrid) -> DepthGrid:
        _, fwd, _ = heading_rays(grid)
        off_heading = np.degrees(np.arccos(np.clip(fwd, -1.0, 1.0)))
        return hide(grid, off_heading > self.params.width_deg / 2.0)


def heading_rays(grid: DepthGrid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each cell's centre ray as a unit vector in the ground frame: (right, along the walking
    heading, up) components, (rows, cols) each, from the grid's pose (NaN pitch or roll = level)."""
    right, fwd, up = ground_axes(grid.camera_pitch_deg, grid.camera_roll_deg)
    tx = math.tan(math.radians(grid.hfov_deg) / 2) * ((np.arange(grid.cols) + 0.5) / grid.cols * 2 - 1)
    ty = math.tan(math.radians(grid.vfov_deg) / 2) * ((np.arange(grid.rows) + 0.5) / grid.rows * 2 - 1)
    X, Y = np.meshgrid(tx, ty)
    v = np.stack([X, Y, np.ones_like(X)], axis=-1)
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    return v @ right, v @ fwd, v @ up


@dataclass(frozen=True)
class FrontalSelectorParams:
    ahead_deg: float = param(5.0, min=0, max=90, doc="'straight ahead': columns overlapping +-this azimuth, degrees")
    rel_tol: float = param(0.25, min=0, max=2, doc="objects: neighbouring cells within this fraction of distance are one object")
    abs_tol_m: float = param(0.15, min=0, max=5, doc="objects: plus this absolute distance step, m")


class FrontalSelector(Modifier):
    name = "frontal-selector"
    description = "only the nearest object straight ahead"
    Params = FrontalSelectorParams

    def apply(self, grid: DepthGrid) -> DepthGrid:
        p = self.params
        labels, n = label_objects(grid, ObjectParams(rel_tol=p.rel_tol, abs_tol_m=p.abs_tol_m))
        r, f, _ = heading_rays(grid)
        azimuth = np.degrees(np.arctan2(r, f))
        ahead = np.abs(azimuth) <= p.ahead_deg + 0.5 * grid.hfov_deg / grid.cols
        seen = labels[ahead]
        seen = seen[seen > 0]
        keep = int(seen.min()) if seen.size else 0   # labels run nearest first
        return hide(grid, labels != keep if keep else np.ones(grid.shape, bool))


@dataclass(frozen=True)
class MaxRangeParams:
    distance_m: float = param(3.0, gt=0, max=100, doc="obstacles beyond this depth are dropped; the grid's range becomes this, m")


class MaxRange(Modifier):
    name = "max-range"
    description = "obstacles beyond a distance dropped (free within the shorter range)"
    Params = MaxRangeParams

    def apply(self, grid: DepthGrid) -> DepthGrid:
        r = float(self.params.distance_m)
        if r >= grid.max_range_m and not np.any(grid.distance > r):
            return grid
        with np.errstate(invalid="ignore"):
            beyond = grid.distance > r
        d = np.where(beyond, np.float32(np.inf), grid.distance)
        masks = dict(grid.masks)
        if "hole" in masks:
            masks["hole"] = masks["hole"] & ~beyond
        columns = dict(grid.columns)
        new_range = min(grid.max_range_m, r)
        if "ground_clear_m" in columns:
            columns["ground_clear_m"] = np.minimum(columns["ground_clear_m"], np.float32(new_range))
        return grid.replace(distance=d, masks=masks, columns=columns, max_range_m=new_range)


#: Modifier name -> class.
MODIFIERS: dict[str, type[Modifier]] = {m.name: m for m in (Flashlight, FrontalSelector, MaxRange)}


def build_chain(tables: Sequence[Mapping[str, Any]], where: str) -> tuple[Modifier, ...]:
    """The modifiers of a preset's ``[[modifier]]`` tables, in order; one-line errors naming
    ``where``, the table's number and the key."""
    chain = []
    for i, table in enumerate(tables, 1):
        at = f"{where} [[modifier]] #{i}"
        if not isinstance(table, Mapping):
            raise ParameterError(f"{at}: must be a table with name = one of {', '.join(MODIFIERS)}")
        rest = dict(table)
        name = rest.pop("name", None)
        if name not in MODIFIERS:
            raise ParameterError(f"{at}: name = {name!r} is not allowed{did_you_mean(name or '', MODIFIERS)}: must be "
                                 f"one of {', '.join(MODIFIERS)}")
        cls = MODIFIERS[name]
        chain.append(cls(build(cls.Params, rest, f"{at} ({name})")))
    return tuple(chain)


def apply_chain(chain: Sequence[Modifier], grid: DepthGrid) -> DepthGrid:
    """``grid`` through every modifier of ``chain`` in order."""
    for m in chain:
        grid = m.apply(grid)
    return grid
