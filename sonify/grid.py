"""The DepthGrid: the one contract between sensing (stereo front end, scenes) and encoding.

Units and conventions
---------------------
- ``distance`` is float32 (rows, cols) in metres, **depth along the camera's optical axis** (the Z
  a stereo camera measures, Z = f·B/(d + doffs)); row 0 is the top of the view, column 0 the left.
  A finite value is the nearest obstacle seen in that cell; ``+inf`` means measured and free out to
  ``max_range_m``; ``NaN`` means unknown (texture-less, blind strip, occluded).
  **Unknown is never free**: consumers must treat NaN as "could be anything".
- ``confidence`` (rows, cols) in 0..1: the fraction of valid measurements behind the cell.
- ``hfov_deg`` / ``vfov_deg``: the full field of view the grid spans (pinhole camera).
- ``t``: time of the frame in seconds. ``max_range_m``: how far "free" reaches.
- ``masks``: optional named boolean (rows, cols) arrays, e.g. ``"hole"`` for a negative obstacle
  (ground expected but far deeper). A hole cell also carries a finite distance (the hazard is
  there), so an encoder that does not know about masks still warns.
- ``columns``: optional named float32 (cols,) arrays, one value per grid column.
- ``camera_height_m``, ``camera_pitch_deg`` (down), ``camera_roll_deg`` (clockwise as the wearer
  sees it): the pose the grid was made with, NaN = unknown (the stereo front end: its tracked
  ground plane, else its mounting prior; a scene: its camera).

Ground evidence (what tells a texture-less *near* surface from empty sky; both producers, the
stereo front end and :meth:`sonify.scene.Scene.grid`, fill it with the same definitions):

- ``masks["ground"]``: the ground was seen in the cell: at least ``GROUND_FRACTION`` of its pixels
  are ground within ``max_range_m``.
- ``columns["ground_clear_m"]``: per column, the depth Z (m, like ``distance``) out to which the
  ground is seen continuous and clear of obstacles, walking up the column from the bottom of the
  view (:func:`ground_clear`): free space bounded by visible ground. ``max_range_m`` = clear to the
  end of range; NaN = no ground seen (or an obstacle before any ground).
- ``masks["sky"]``: cells that are not obstacles (unknown or free) whose rays never meet the ground
  within ``max_range_m`` (above the horizon, :meth:`DepthGrid.ground_depth_m`) while the ground
  below them is seen clear to at least ``SKY_CLEAR_FRACTION``·``max_range_m``: evidence of
  "nothing there" rather than a texture-less near surface (a blank wall at 1–2 m is never sky:
  the ground below it is seen only to its base). It cannot exclude an overhang.
- ``masks["blind"]``: cells the sensor cannot observe down to its nearest range (a stereo pixel at
  column u cannot see disparities > u): something nearer may be there unseen. The stereo front end
  also gives ``columns["observable_m"]``, the nearest depth every pixel of the column can observe.
- ``masks["too_near"]``: cells whose rays meet the ground nearer than the sensor can match (the
  stereo front end's disparity range ends at its ``min_range_m``: a shoe camera's first half
  metre). Whatever they see is nearer still and cannot be measured: like the edge of the field
  of view, not an obstacle and not a hole.
- :meth:`DepthGrid.height_span_m`: each cell's bottom and top height above the ground at its
  distance (or any depth), from the pose: "what stands in the path between a minimum height and
  head height" from the grid alone.

Encoders: an obstacle cell is what it says; a free cell is free; an unknown cell is free only
with evidence — ``sky`` (nothing there), or its column's ``ground_clear_m`` beyond the distance
that matters to the encoder together with a height span above the head; never when ``blind``.

Files: ``.npz`` with arrays ``distance``, ``confidence``, scalars ``hfov_deg``, ``vfov_deg``, ``t``,
``max_range_m``, ``camera_height_m``, ``camera_pitch_deg``, ``camera_roll_deg``, one
``mask_<name>`` array per mask and one ``col_<name>`` array per column array. A sequence has a
leading time axis on the arrays and ``t`` and the pose as 1-D arrays. Always loaded with
``allow_pickle=False``.

A leaf module: it imports nothing of ours but :mod:`sonify.errors` and :mod:`sonify.evidence`
(the ground-evidence walk, re-exported here).
"""

from __future__ import annotations

import math
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from sonify.errors import InputError, ParameterError
from sonify.evidence import (CLEAR_BLOCK_FRACTION, CLEAR_ROW_FRACTION, GROUND_FRACTION,  # noqa: F401 (re-exported)
                             SKY_CLEAR_FRACTION, ground_clear, sky_mask)

_MASK_PREFIX = "mask_"
_COL_PREFIX = "col_"
_POSE = ("camera_height_m", "camera_pitch_deg", "camera_roll_deg")


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class DepthGrid:
    """One frame of coarse depth: see the module docstring for units and the NaN/inf semantics."""

    distance: np.ndarray
    confidence: np.ndarray
    hfov_deg: float
    vfov_deg: float
    t: float = 0.0
    max_range_m: float = 10.0
    masks: Mapping[str, np.ndarray] = field(default_factory=dict)
    columns: Mapping[str, np.ndarray] = field(default_factory=dict)
    camera_height_m: float = math.nan
    camera_pitch_deg: float = math.nan
    camera_roll_deg: float = math.nan

    def __post_init__(self) -> None:
        d = np.asarray(self.distance)
        if d.ndim != 2 or d.shape[0] < 1 or d.shape[1] < 1:
            raise ParameterError(f"DepthGrid distance must be a 2-D (rows, cols) array, got shape {d.shape}")
        if not np.issubdtype(d.dtype, np.floating):
            raise ParameterError(f"DepthGrid distance must be floating point metres, got dtype {d.dtype}")
        d = d.astype(np.float32)
        finite = np.isfinite(d)
        if np.any(d[finite] <= 0) or np.any(np.isneginf(d)):
            raise ParameterError("DepthGrid distance must be > 0 m where finite (+inf = free, NaN = unknown)")
        c = np.asarray(self.confidence)
        if c.shape != d.shape:
            raise ParameterError(f"DepthGrid confidence shape {c.shape} differs from distance shape {d.shape}")
        if not np.issubdtype(c.dtype, np.number) or c.dtype == np.bool_:
            raise ParameterError(f"DepthGrid confidence must be numeric 0..1, got dtype {c.dtype}")
        c = c.astype(np.float32)
        if not np.all(np.isfinite(c)) or np.any(c < 0) or np.any(c > 1):
            raise ParameterError("DepthGrid confidence must be within 0..1 everywhere")
        for name, value in (("hfov_deg", self.hfov_deg), ("vfov_deg", self.vfov_deg)):
            if not (isinstance(value, (int, float, np.floating, np.integer)) and 0 < float(value) < 180):
                raise ParameterError(f"DepthGrid {name} must be in (0, 180) degrees, got {value!r}")
        if not (math.isfinite(float(self.max_range_m)) and float(self.max_range_m) > 0):
            raise ParameterError(f"DepthGrid max_range_m must be a positive number, got {self.max_range_m!r}")
        if not math.isfinite(float(self.t)):
            raise ParameterError(f"DepthGrid t must be a finite time in seconds, got {self.t!r}")
        masks = {}
        for name, m in dict(self.masks).items():
            m = np.asarray(m)
            if m.shape != d.shape or m.dtype != np.bool_:
                raise ParameterError(f"DepthGrid mask {name!r} must be a boolean array of shape {d.shape}")
            masks[str(name)] = _readonly(m)
        columns = {}
        for name, a in dict(self.columns).items():
            a = np.asarray(a)
            if a.shape != (d.shape[1],) or not np.issubdtype(a.dtype, np.floating):
                raise ParameterError(f"DepthGrid column array {name!r} must be floating point of shape ({d.shape[1]},)")
            a = a.astype(np.float32)
            if np.any(np.isinf(a) & (a < 0)):
                raise ParameterError(f"DepthGrid column array {name!r} must not hold -inf")
            columns[str(name)] = _readonly(a)
        gc = columns.get("ground_clear_m")
        if gc is not None and np.any(~np.isnan(gc) & ~((gc > 0) & (gc <= np.float32(self.max_range_m) * 1.0001))):
            raise ParameterError("DepthGrid columns['ground_clear_m'] must be NaN or in (0, max_range_m] metres")
        pose = []
        for name in _POSE:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or math.isinf(float(v)):
                raise ParameterError(f"DepthGrid {name} must be a finite number or NaN (unknown), got {v!r}")
            pose.append(float(v))
        if not (math.isnan(pose[0]) or pose[0] > 0):
            raise ParameterError(f"DepthGrid camera_height_m must be > 0 m (or NaN), got {pose[0]!r}")
        object.__setattr__(self, "distance", _readonly(d))
        object.__setattr__(self, "confidence", _readonly(c))
        object.__setattr__(self, "hfov_deg", float(self.hfov_deg))
        object.__setattr__(self, "vfov_deg", float(self.vfov_deg))
        object.__setattr__(self, "t", float(self.t))
        object.__setattr__(self, "max_range_m", float(self.max_range_m))
        object.__setattr__(self, "masks", masks)
        object.__setattr__(self, "columns", columns)
        for name, v in zip(_POSE, pose):
            object.__setattr__(self, name, v)

    # --- shape and geometry -------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.distance.shape  # type: ignore[return-value]

    @property
    def rows(self) -> int:
        return self.distance.shape[0]

    @property
    def cols(self) -> int:
        return self.distance.shape[1]

    def azimuths_deg(self) -> np.ndarray:
        """Azimuth of each column's centre ray in degrees, negative = left (pinhole camera)."""
        return cell_angles_deg(self.cols, self.hfov_deg)

    def elevations_deg(self) -> np.ndarray:
        """Elevation of each row's centre ray in degrees relative to the optical axis, positive = up."""
        return -cell_angles_deg(self.rows, self.vfov_deg)

    @property
    def pose(self) -> dict[str, float]:
        """The camera pose scalars (NaN = unknown) by name."""
        return {k: getattr(self, k) for k in _POSE}

    def _cell_corners(self) -> np.ndarray:
        return cell_corner_k(self.rows, self.cols, self.hfov_deg, self.vfov_deg, self.camera_pitch_deg,
                             self.camera_roll_deg)

    def height_span_m(self, depth: np.ndarray | float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(bottom, top) height in metres above the ground of each cell's rays at depth Z (the
        cell's ``distance`` by default, or a scalar / (rows, cols) array of depths), both
        (rows, cols) float64. NaN where the depth is not finite or the pose is unknown."""
        z = self.distance.astype(np.float64) if depth is None else np.broadcast_to(
            np.asarray(depth, dtype=np.float64), self.shape)
        k = self._cell_corners()
        with np.errstate(invalid="ignore"):
            h = self.camera_height_m + np.where(np.isfinite(z), z, np.nan)[..., None] * k
        return h.min(axis=-1), h.max(axis=-1)

    def ground_depth_m(self) -> np.ndarray:
        """Per cell (rows, cols): the depth Z (m) at which the nearest of its rays meets the ground
        plane, +inf when none does (the cell lies wholly above the horizon); NaN if the pose is
        unknown. A cell whose ground depth exceeds ``max_range_m`` sees no ground within range."""
        return ground_depth(self._cell_corners().min(axis=-1), self.camera_height_m)

    # --- the three kinds of cell ----------------------------------------------------------------
    @property
    def unknown(self) -> np.ndarray:
        return np.isnan(self.distance)

    @property
    def free(self) -> np.ndarray:
        return np.isposinf(self.distance)

    @property
    def obstacle(self) -> np.ndarray:
        return np.isfinite(self.distance)

    def mask(self, name: str) -> np.ndarray:
        """The named mask, or all-False when this grid has none of that name."""
        m = self.masks.get(name)
        return m if m is not None else np.zeros(self.shape, dtype=bool)

    def replace(self, **changes) -> "DepthGrid":
        fields = dict(distance=self.distance, confidence=self.confidence, hfov_deg=self.hfov_deg,
                      vfov_deg=self.vfov_deg, t=self.t, max_range_m=self.max_range_m, masks=self.masks,
                      columns=self.columns, **self.pose)
        fields.update(changes)
        return DepthGrid(**fields)

    def at_time(self, t: float) -> "DepthGrid":
        """The same (already checked, read-only) grid at another time: no copy, no re-check."""
        if not math.isfinite(float(t)):
            raise ParameterError(f"DepthGrid t must be a finite time in seconds, got {t!r}")
        g = object.__new__(DepthGrid)
        for name in ("distance", "confidence", "hfov_deg", "vfov_deg", "max_range_m", "masks", "columns") + _POSE:
            object.__setattr__(g, name, getattr(self, name))
        object.__setattr__(g, "t", float(t))
        return g

    @staticmethod
    def trusted(distance, confidence, hfov_deg, vfov_deg, t, max_range_m, masks, columns,
                camera_height_m, camera_pitch_deg, camera_roll_deg) -> "DepthGrid":
        """A grid built without ``__post_init__``, for a sequence already validated as a whole (as
        :mod:`sonify.inputs.grid_stream` does). The caller guarantees everything ``__post_init__``
        checks and the types it would make: read-only float32 arrays (masks bool), Python floats."""
        g = object.__new__(DepthGrid)
        for name, v in zip(("distance", "confidence", "hfov_deg", "vfov_deg", "t", "max_range_m", "masks",
                            "columns") + _POSE, (distance, confidence, hfov_deg, vfov_deg, t, max_range_m, masks,
                                                 columns, camera_height_m, camera_pitch_deg, camera_roll_deg)):
            object.__setattr__(g, name, v)
        return g

    def same_as(self, other: "DepthGrid") -> bool:
        """Exact equality of every array and scalar (NaN equal to NaN)."""
        return (self.shape == other.shape
                and np.array_equal(self.distance, other.distance, equal_nan=True)
                and np.array_equal(self.confidence, other.confidence)
                and (self.hfov_deg, self.vfov_deg, self.t, self.max_range_m)
                == (other.hfov_deg, other.vfov_deg, other.t, other.max_range_m)
                and sorted(self.masks) == sorted(other.masks)
                and all(np.array_equal(self.masks[k], other.masks[k]) for k in self.masks)
                and sorted(self.columns) == sorted(other.columns)
                and all(np.array_equal(self.columns[k], other.columns[k], equal_nan=True) for k in self.columns)
                and np.array_equal(np.array(list(self.pose.values())), np.array(list(other.pose.values())),
                                   equal_nan=True))

    # --- files ------------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """Write one grid as ``.npz`` atomically (a temporary name, then a rename)."""
        save_grids(path, [self])

    @staticmethod
    def load(path: str | os.PathLike) -> "DepthGrid":
        """Read a one-grid ``.npz``; a sequence file is refused (use :func:`load_grids`)."""
        grids = load_grids(path)
        if len(grids) != 1:
            raise InputError(f"{path}: holds a sequence of {len(grids)} grids, expected one")
        return grids[0]


def cell_corner_k(rows: int, cols: int, hfov_deg: float, vfov_deg: float, pitch_deg: float,
                  roll_deg: float) -> np.ndarray:
    """k = up·(x, y, 1) at each cell's four corners (rows, cols, 4): a point at depth Z on that
    ray is h + Z·k above the ground (x, y: tangent-space image coordinates, y down)."""
    up = camera_up(pitch_deg, roll_deg)
    xe = np.linspace(-1.0, 1.0, cols + 1) * math.tan(math.radians(hfov_deg) / 2)
    ye = np.linspace(-1.0, 1.0, rows + 1) * math.tan(math.radians(vfov_deg) / 2)
    k = up[0] * xe[None, :] + up[1] * ye[:, None] + up[2]          # (rows + 1, cols + 1)
    return np.stack([k[:-1, :-1], k[:-1, 1:], k[1:, :-1], k[1:, 1:]], axis=-1)


def cell_angles_deg(n: int, fov_deg: float) -> np.ndarray:
    """Angles of the centre rays of ``n`` equal cells across a pinhole view of ``fov_deg``.

    Cells are equal in image (tangent) space, so the angles are atan of the cell centres' image
    coordinates; the result runs from negative (left/top) to positive (right/bottom).
    """
    x = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    return np.degrees(np.arctan(x * math.tan(math.radians(fov_deg) / 2.0)))


def camera_up(pitch_deg: float, roll_deg: float) -> np.ndarray:
    """World 'up' in camera coordinates (X right, Y down, Z forward) for a camera pitched down by
    ``pitch_deg`` and rolled by ``roll_deg`` (as :class:`sonify.scene.Camera`); NaN if unknown."""
    p, r = math.radians(pitch_deg), math.radians(roll_deg)
    return np.array([-math.sin(r) * math.cos(p), -math.cos(r) * math.cos(p), -math.sin(p)])


def ground_depth(k: np.ndarray, height_m: float) -> np.ndarray:
    """Depth Z (m) at which rays with up-component ``k`` (= up·(x, y, 1), see
    :meth:`DepthGrid.height_span_m`) meet the ground ``height_m`` below the camera: −h/k where the
    ray descends (k < 0), +inf where it never meets it; NaN where k or the height is NaN."""
    k = np.asarray(k, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(k < 0, -height_m / k, np.inf)
    return np.where(np.isnan(k) | math.isnan(height_m), np.nan, z)


def save_grids(path: str | os.PathLike, grids: Sequence[DepthGrid]) -> None:
    """Write one grid (scalars) or a sequence (leading time axis, ``t`` array) as ``.npz``.

    All grids of a sequence share shape, fov, max range and mask names. Written to a temporary
    name in the same folder and renamed, so a reader never sees half a file.
    """
    grids = list(grids)
    if not grids:
        raise ParameterError("save_grids: no grids to write")
    first = grids[0]
    for g in grids[1:]:
        if (g.shape, g.hfov_deg, g.vfov_deg, g.max_range_m, sorted(g.masks), sorted(g.columns)) != (
                first.shape, first.hfov_deg, first.vfov_deg, first.max_range_m, sorted(first.masks),
                sorted(first.columns)):
            raise ParameterError("save_grids: a sequence's grids must share shape, fov, max range, masks and columns")
    if len(grids) == 1:
        arrays = dict(distance=first.distance, confidence=first.confidence, t=np.float64(first.t))
        for k, m in first.masks.items():
            arrays[_MASK_PREFIX + k] = m
        for k, a in first.columns.items():
            arrays[_COL_PREFIX + k] = a
        for k in _POSE:
            arrays[k] = np.float64(getattr(first, k))
    else:
        arrays = dict(distance=np.stack([g.distance for g in grids]),
                      confidence=np.stack([g.confidence for g in grids]),
                      t=np.array([g.t for g in grids], dtype=np.float64))
        for k in first.masks:
            arrays[_MASK_PREFIX + k] = np.stack([g.masks[k] for g in grids])
        for k in first.columns:
            arrays[_COL_PREFIX + k] = np.stack([g.columns[k] for g in grids])
        for k in _POSE:
            arrays[k] = np.array([getattr(g, k) for g in grids], dtype=np.float64)
    arrays.update(hfov_deg=np.float64(first.hfov_deg), vfov_deg=np.float64(first.vfov_deg),
                  max_range_m=np.float64(first.max_range_m))
    from sonify.files import atomic_paths  # a unique temporary, renamed into place (or removed)

    with atomic_paths(path) as (tmp,), open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)


#: dtype kinds a grid file's arrays may hold: bool, integers, floats (never text, bytes, complex or dates)
NUMERIC_KINDS = "biuf"


def check_array_type(path: str | os.PathLike, name: str, dtype: np.dtype) -> None:
    """One-line InputError unless array ``name`` of grid file ``path`` holds numbers."""
    if dtype.kind not in NUMERIC_KINDS:
        raise InputError(f"{path}: array {name} has dtype {dtype}; a grid file holds only numbers")


def load_grids(path: str | os.PathLike) -> list[DepthGrid]:
    """Read a grid file (one grid or a sequence) into a list of grids, validating everything.

    Raises :class:`InputError` naming the file and what is wrong: missing, not an npz, missing
    arrays, wrong dtype or shape, times not increasing.
    """
    path = Path(path)
    from sonify.reading import open_regular

    with open_regular(path, "grid file") as f:
        try:
            with np.load(f, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError, zipfile.BadZipFile, EOFError, zlib.error) as e:
            raise InputError(f"{path}: not a readable .npz grid file ({e.__class__.__name__}: {e})") from None
    for k, v in data.items():
        check_array_type(path, k, v.dtype)
    missing = [k for k in ("distance", "confidence", "hfov_deg", "vfov_deg") if k not in data]
    if missing:
        raise InputError(f"{path}: missing array(s) {', '.join(missing)}; a grid file needs "
                         "distance, confidence, hfov_deg, vfov_deg (and t, max_range_m)")
    d, c = data["distance"], data["confidence"]
    allowed = {"distance", "confidence", "hfov_deg", "vfov_deg", "t", "max_range_m", *_POSE}
    unknown = [k for k in data if k not in allowed and not k.startswith((_MASK_PREFIX, _COL_PREFIX))]
    if unknown:
        raise InputError(f"{path}: unknown array(s) {', '.join(sorted(unknown))}")
    if not np.issubdtype(d.dtype, np.floating):
        raise InputError(f"{path}: distance has dtype {d.dtype}; expected float32 metres")
    if d.ndim not in (2, 3):
        raise InputError(f"{path}: distance has shape {d.shape}; expected (rows, cols) or (frames, rows, cols)")
    try:
        scalars = {k: float(np.asarray(data[k]).reshape(())) for k in ("hfov_deg", "vfov_deg")}
        scalars["max_range_m"] = float(np.asarray(data.get("max_range_m", 10.0)).reshape(()))
    except (TypeError, ValueError):
        raise InputError(f"{path}: hfov_deg, vfov_deg and max_range_m must be scalars") from None
    masks = {k[len(_MASK_PREFIX):]: v for k, v in data.items() if k.startswith(_MASK_PREFIX)}
    columns = {k[len(_COL_PREFIX):]: v for k, v in data.items() if k.startswith(_COL_PREFIX)}
    t = np.asarray(data.get("t", 0.0), dtype=np.float64)
    try:
        pose = {k: np.asarray(data.get(k, math.nan), dtype=np.float64) for k in _POSE}
    except (TypeError, ValueError):
        raise InputError(f"{path}: {', '.join(_POSE)} must be numbers") from None
    if d.ndim == 2:
        if t.size != 1:
            raise InputError(f"{path}: a single grid needs a scalar t, got shape {t.shape}")
        if any(v.size != 1 for v in pose.values()):
            raise InputError(f"{path}: a single grid needs scalar camera pose values")
        frames = [(d, c, t.reshape(()), masks, columns, {k: float(v.reshape(())) for k, v in pose.items()})]
    else:
        n = d.shape[0]
        if t.shape != (n,):
            raise InputError(f"{path}: a sequence of {n} grids needs a t array of shape ({n},), got {t.shape}")
        if n > 1 and np.any(np.diff(t) <= 0):
            raise InputError(f"{path}: sequence times t must increase strictly")
        if c.shape != d.shape or any(m.shape != d.shape for m in masks.values()):
            raise InputError(f"{path}: confidence/masks must have the shape of distance {d.shape}")
        if any(a.ndim != 2 or a.shape[0] != n for a in columns.values()):
            raise InputError(f"{path}: column arrays of a sequence need shape ({n}, cols)")
        pose = {k: (np.full(n, float(v)) if v.size == 1 else v) for k, v in pose.items()}
        if any(v.shape != (n,) for v in pose.values()):
            raise InputError(f"{path}: camera pose arrays of a sequence of {n} grids need shape ({n},)")
        frames = [(d[i], c[i], t[i], {k: m[i] for k, m in masks.items()}, {k: a[i] for k, a in columns.items()},
                   {k: float(v[i]) for k, v in pose.items()}) for i in range(n)]
    grids = []
    for di, ci, ti, mi, coli, posei in frames:
        try:
            grids.append(DepthGrid(distance=di, confidence=ci, t=float(ti), masks=mi, columns=coli, **posei,
                                   **scalars))
        except ParameterError as e:
            raise InputError(f"{path}: {e}") from None
    return grids

