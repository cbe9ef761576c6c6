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

Files: ``.npz`` with arrays ``distance``, ``confidence``, scalars ``hfov_deg``, ``vfov_deg``, ``t``,
``max_range_m`` and one ``mask_<name>`` array per mask. A sequence has a leading time axis on the
arrays and ``t`` as a 1-D array. Always loaded with ``allow_pickle=False``.

A leaf module: it imports nothing of ours but :mod:`sonify.errors`.
"""

from __future__ import annotations

import math
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from sonify.errors import InputError, ParameterError

_MASK_PREFIX = "mask_"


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
        object.__setattr__(self, "distance", _readonly(d))
        object.__setattr__(self, "confidence", _readonly(c))
        object.__setattr__(self, "hfov_deg", float(self.hfov_deg))
        object.__setattr__(self, "vfov_deg", float(self.vfov_deg))
        object.__setattr__(self, "t", float(self.t))
        object.__setattr__(self, "max_range_m", float(self.max_range_m))
        object.__setattr__(self, "masks", masks)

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
                      vfov_deg=self.vfov_deg, t=self.t, max_range_m=self.max_range_m, masks=self.masks)
        fields.update(changes)
        return DepthGrid(**fields)

    def at_time(self, t: float) -> "DepthGrid":
        """The same (already checked, read-only) grid at another time: no copy, no re-check."""
        if not math.isfinite(float(t)):
            raise ParameterError(f"DepthGrid t must be a finite time in seconds, got {t!r}")
        g = object.__new__(DepthGrid)
        for name in ("distance", "confidence", "hfov_deg", "vfov_deg", "max_range_m", "masks"):
            object.__setattr__(g, name, getattr(self, name))
        object.__setattr__(g, "t", float(t))
        return g

    def same_as(self, other: "DepthGrid") -> bool:
        """Exact equality of every array and scalar (NaN equal to NaN)."""
        return (self.shape == other.shape
                and np.array_equal(self.distance, other.distance, equal_nan=True)
                and np.array_equal(self.confidence, other.confidence)
                and (self.hfov_deg, self.vfov_deg, self.t, self.max_range_m)
                == (other.hfov_deg, other.vfov_deg, other.t, other.max_range_m)
                and sorted(self.masks) == sorted(other.masks)
                and all(np.array_equal(self.masks[k], other.masks[k]) for k in self.masks))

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


def cell_angles_deg(n: int, fov_deg: float) -> np.ndarray:
    """Angles of the centre rays of ``n`` equal cells across a pinhole view of ``fov_deg``.

    Cells are equal in image (tangent) space, so the angles are atan of the cell centres' image
    coordinates; the result runs from negative (left/top) to positive (right/bottom).
    """
    x = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    return np.degrees(np.arctan(x * math.tan(math.radians(fov_deg) / 2.0)))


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
        if (g.shape, g.hfov_deg, g.vfov_deg, g.max_range_m, sorted(g.masks)) != (
                first.shape, first.hfov_deg, first.vfov_deg, first.max_range_m, sorted(first.masks)):
            raise ParameterError("save_grids: a sequence's grids must share shape, fov, max range and masks")
    if len(grids) == 1:
        arrays = dict(distance=first.distance, confidence=first.confidence, t=np.float64(first.t))
        for k, m in first.masks.items():
            arrays[_MASK_PREFIX + k] = m
    else:
        arrays = dict(distance=np.stack([g.distance for g in grids]),
                      confidence=np.stack([g.confidence for g in grids]),
                      t=np.array([g.t for g in grids], dtype=np.float64))
        for k in first.masks:
            arrays[_MASK_PREFIX + k] = np.stack([g.masks[k] for g in grids])
    arrays.update(hfov_deg=np.float64(first.hfov_deg), vfov_deg=np.float64(first.vfov_deg),
                  max_range_m=np.float64(first.max_range_m))
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def load_grids(path: str | os.PathLike) -> list[DepthGrid]:
    """Read a grid file (one grid or a sequence) into a list of grids, validating everything.

    Raises :class:`InputError` naming the file and what is wrong: missing, not an npz, missing
    arrays, wrong dtype or shape, times not increasing.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such grid file")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise InputError(f"{path}: not a readable .npz grid file ({e.__class__.__name__}: {e})") from None
    missing = [k for k in ("distance", "confidence", "hfov_deg", "vfov_deg") if k not in data]
    if missing:
        raise InputError(f"{path}: missing array(s) {', '.join(missing)}; a grid file needs "
                         "distance, confidence, hfov_deg, vfov_deg (and t, max_range_m)")
    d, c = data["distance"], data["confidence"]
    allowed = {"distance", "confidence", "hfov_deg", "vfov_deg", "t", "max_range_m"}
    unknown = [k for k in data if k not in allowed and not k.startswith(_MASK_PREFIX)]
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
    t = np.asarray(data.get("t", 0.0), dtype=np.float64)
    if d.ndim == 2:
        frames = [(d, c, t.reshape(()) if t.size == 1 else t, masks)]
        if t.size != 1:
            raise InputError(f"{path}: a single grid needs a scalar t, got shape {t.shape}")
    else:
        n = d.shape[0]
        if t.shape != (n,):
            raise InputError(f"{path}: a sequence of {n} grids needs a t array of shape ({n},), got {t.shape}")
        if n > 1 and np.any(np.diff(t) <= 0):
            raise InputError(f"{path}: sequence times t must increase strictly")
        if c.shape != d.shape or any(m.shape != d.shape for m in masks.values()):
            raise InputError(f"{path}: confidence/masks must have the shape of distance {d.shape}")
        frames = [(d[i], c[i], t[i], {k: m[i] for k, m in masks.items()}) for i in range(n)]
    grids = []
    for di, ci, ti, mi in frames:
        try:
            grids.append(DepthGrid(distance=di, confidence=ci, t=float(ti), masks=mi, **scalars))
        except ParameterError as e:
            raise InputError(f"{path}: {e}") from None
    return grids

