"""A grid sequence file (.npz) read frame block by frame block: validated once as whole arrays,
then played through :meth:`sonify.grid.DepthGrid.trusted` (no per-frame re-validation), so that
an hour-long walk never sits in memory and no frame is checked twice.

What is checked, once per array (in blocks of :data:`BLOCK_FRAMES` frames), is exactly what
``DepthGrid.__post_init__`` checks of one frame: distance floating point, > 0 where finite, no
-inf; confidence numeric, finite, 0..1; masks boolean of the grid's shape; column arrays floating
point of shape (frames, cols), no -inf, ``ground_clear_m`` NaN or in (0, max_range_m]; the pose
finite or NaN, the height > 0; fov in (0, 180) degrees, max range > 0, times finite and strictly
increasing. A file that fails is refused before anything renders (one line, naming the file).

A single grid (2-D arrays) is not streamed: :func:`sonify.grid.load_grids` reads it.

Memory: the ``t`` array (8 bytes per frame) plus one block of frames per array.

Dependency direction: -> the contracts (grid, errors) only.
"""

from __future__ import annotations

import math
import os
import zipfile
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from sonify.errors import InputError
from sonify.grid import DepthGrid, check_array_type
from sonify.reading import regular_file

#: frames read (and validated) at once per array
BLOCK_FRAMES = 512
_POSE = ("camera_height_m", "camera_pitch_deg", "camera_roll_deg")
_REQUIRED = ("distance", "confidence", "hfov_deg", "vfov_deg")


class _Member:
    """One ``name.npy`` member of the zip: its header, and its rows read in blocks."""

    def __init__(self, z: zipfile.ZipFile, name: str, path: Path) -> None:
        self.z, self.name, self.path = z, name, path
        with z.open(name + ".npy") as f:
            self.shape, self.dtype = self._header(f)
        check_array_type(path, name, self.dtype)

    def _header(self, f) -> tuple[tuple[int, ...], np.dtype]:
        try:
            version = np.lib.format.read_magic(f)
            read = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}
            if version not in read:
                raise ValueError(f"npy format version {version} is not supported")
            shape, fortran, dtype = read[version](f)
        except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
            raise InputError(f"{self.path}: array {self.name} is not a readable .npy ({e})") from None
        if dtype.hasobject:
            raise InputError(f"{self.path}: array {self.name} holds Python objects (refused)")
        if fortran and len(shape) > 1:
            raise InputError(f"{self.path}: array {self.name} is Fortran-ordered; expected C order")
        return tuple(shape), dtype

    def whole(self) -> np.ndarray:
        """A small array (a scalar, ``t``, the pose) read at once (an empty one too)."""
        if self.shape and self.shape[0] == 0:
            return np.zeros(self.shape, self.dtype)
        return next(self.blocks(max(1, self.shape[0] if self.shape else 1)))

    def blocks(self, frames: int) -> Iterator[np.ndarray]:
        """The array's rows (along the first axis) ``frames`` at a time."""
        per = int(np.prod(self.shape[1:], dtype=np.int64)) if self.shape else 1
        total = self.shape[0] if self.shape else 1
        item = self.dtype.itemsize
        with self.z.open(self.name + ".npy") as f:
            self._header(f)
            for k0 in range(0, total, frames):
                n = min(frames, total - k0)
                raw = f.read(n * per * item)
                if len(raw) != n * per * item:
                    raise InputError(f"{self.path}: array {self.name} is truncated")
                a = np.frombuffer(raw, dtype=self.dtype)
                yield a.reshape((n,) + self.shape[1:]) if self.shape else a.reshape(())


def _fail(path: Path, what: str) -> InputError:
    return InputError(f"{path}: {what}")


class GridSequenceFile:
    """A sequence file: ``times`` (s), ``frames``, and :meth:`grids` (a fresh pass each call)."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        regular_file(self.path, "grid file")  # a FIFO or a device would block the zip reader
        try:
            self._z = zipfile.ZipFile(self.path)
            names = [n[:-4] for n in self._z.namelist() if n.endswith(".npy")]
            if len(names) != len(self._z.namelist()):
                raise InputError(f"{self.path}: not a grid file: it holds files other than .npy arrays")
            self.members = {n: _Member(self._z, n, self.path) for n in names}
        except (OSError, zipfile.BadZipFile, EOFError) as e:
            raise InputError(f"{self.path}: not a readable .npz grid file ({e.__class__.__name__}: {e})") from None
        self._check_layout()
        self._validate()

    @staticmethod
    def is_sequence(path: str | os.PathLike) -> bool:
        """True when ``path`` is a zip whose ``distance`` array is 3-D (frames, rows, cols)."""
        try:
            regular_file(path, "grid file")
            with zipfile.ZipFile(path) as z:
                if "distance.npy" not in z.namelist():
                    return False
                m = _Member(z, "distance", Path(path))
                return len(m.shape) == 3
        except (OSError, zipfile.BadZipFile, EOFError, InputError, KeyError):
            return False  # load_grids then says what is wrong

    def _check_layout(self) -> None:
        p, m = self.path, self.members
        missing = [k for k in _REQUIRED if k not in m]
        if missing:
            raise _fail(p, f"missing array(s) {', '.join(missing)}; a grid file needs distance, confidence, "
                           "hfov_deg, vfov_deg (and t, max_range_m)")
        allowed = {*_REQUIRED, "t", "max_range_m", *_POSE}
        unknown = [k for k in m if k not in allowed and not k.startswith(("mask_", "col_"))]
        if unknown:
            raise _fail(p, f"unknown array(s) {', '.join(sorted(unknown))}")
        d = m["distance"]
        if not np.issubdtype(d.dtype, np.floating):
            raise _fail(p, f"distance has dtype {d.dtype}; expected float32 metres")
        if len(d.shape) != 3 or min(d.shape) < 1:
            raise _fail(p, f"distance has shape {d.shape}; expected (frames, rows, cols)")
        self.frames, self.rows, self.cols = d.shape
        if m["confidence"].shape != d.shape or any(m[k].shape != d.shape for k in m if k.startswith("mask_")):
            raise _fail(p, f"confidence/masks must have the shape of distance {d.shape}")
        if any(m[k].shape != (self.frames, self.cols) for k in m if k.startswith("col_")):
            raise _fail(p, f"column arrays of a sequence need shape ({self.frames}, cols)")

    def _scalar(self, name: str, default: float) -> float:
        if name not in self.members:
            return default
        a = self.members[name].whole()
        if a.size != 1 or not np.issubdtype(a.dtype, np.number):
            raise _fail(self.path, "hfov_deg, vfov_deg and max_range_m must be scalars")
        return float(a.reshape(()))

    def _validate(self) -> None:
        """Every rule of ``DepthGrid.__post_init__``, over whole arrays, once."""
        p, n = self.path, self.frames
        self.hfov_deg, self.vfov_deg = self._scalar("hfov_deg", 0.0), self._scalar("vfov_deg", 0.0)
        self.max_range_m = self._scalar("max_range_m", 10.0)
        for name in ("hfov_deg", "vfov_deg"):
            if not 0 < getattr(self, name) < 180:
                raise _fail(p, f"DepthGrid {name} must be in (0, 180) degrees, got {getattr(self, name)!r}")
        if not (math.isfinite(self.max_range_m) and self.max_range_m > 0):
            raise _fail(p, f"DepthGrid max_range_m must be a positive number, got {self.max_range_m!r}")
        t = np.asarray(self.members["t"].whole(), dtype=np.float64) if "t" in self.members else np.zeros(1)
        if t.shape != (n,):
            raise _fail(p, f"a sequence of {n} grids needs a t array of shape ({n},), got {t.shape}")
        if not np.all(np.isfinite(t)):
            raise _fail(p, "DepthGrid t must be a finite time in seconds")
        if n > 1 and np.any(np.diff(t) <= 0):
            raise _fail(p, "sequence times t must increase strictly")
        self.times = t
        self.pose: dict[str, np.ndarray] = {}
        for name in _POSE:
            if name not in self.members:
                self.pose[name] = np.full(n, math.nan)
                continue
            v = self.members[name].whole()
            if not np.issubdtype(v.dtype, np.number) or v.dtype == np.bool_:
                raise _fail(p, f"{', '.join(_POSE)} must be numbers")
            v = np.asarray(v, dtype=np.float64)
            v = np.full(n, float(v.reshape(()))) if v.size == 1 else v
            if v.shape != (n,):
                raise _fail(p, f"camera pose arrays of a sequence of {n} grids need shape ({n},)")
            if np.any(np.isinf(v)):
                raise _fail(p, f"DepthGrid {name} must be a finite number or NaN (unknown)")
            self.pose[name] = v
        h = self.pose["camera_height_m"]
        if np.any(~np.isnan(h) & ~(h > 0)):
            raise _fail(p, "DepthGrid camera_height_m must be > 0 m (or NaN)")
        c = self.members["confidence"]
        if not np.issubdtype(c.dtype, np.number) or c.dtype == np.bool_:
            raise _fail(p, f"DepthGrid confidence must be numeric 0..1, got dtype {c.dtype}")
        for k, m in self.members.items():
            if k.startswith("mask_") and m.dtype != np.bool_:
                raise _fail(p, f"DepthGrid mask {k[5:]!r} must be a boolean array of shape {(self.rows, self.cols)}")
            if k.startswith("col_") and not np.issubdtype(m.dtype, np.floating):
                raise _fail(p, f"DepthGrid column array {k[4:]!r} must be floating point of shape ({self.cols},)")
        for block in self._blocks():
            d, conf, cols = block["distance"], block["confidence"], {k[4:]: v for k, v in block.items()
                                                                     if k.startswith("col_")}
            finite = np.isfinite(d)
            if np.any(d[finite] <= 0) or np.any(np.isneginf(d)):
                raise _fail(p, "DepthGrid distance must be > 0 m where finite (+inf = free, NaN = unknown)")
            if not np.all(np.isfinite(conf)) or np.any(conf < 0) or np.any(conf > 1):
                raise _fail(p, "DepthGrid confidence must be within 0..1 everywhere")
            for name, a in cols.items():
                if np.any(np.isneginf(a)):
                    raise _fail(p, f"DepthGrid column array {name!r} must not hold -inf")
            gc = cols.get("ground_clear_m")
            if gc is not None and np.any(~np.isnan(gc) & ~((gc > 0) & (gc <= np.float32(self.max_range_m) * 1.0001))):
                raise _fail(p, "DepthGrid columns['ground_clear_m'] must be NaN or in (0, max_range_m] metres")

    def _blocks(self) -> Iterator[dict[str, np.ndarray]]:
        """Blocks of every per-frame array, float32 (masks bool), read-only."""
        names = ["distance", "confidence"] + sorted(k for k in self.members if k.startswith(("mask_", "col_")))
        streams = [self.members[k].blocks(BLOCK_FRAMES) for k in names]
        for parts in zip(*streams):
            out = {}
            for k, a in zip(names, parts):
                a = np.array(a, dtype=np.bool_ if k.startswith("mask_") else np.float32)
                a.setflags(write=False)
                out[k] = a
            yield out

    def grids(self) -> Iterator[DepthGrid]:
        """The frames in time order, built through the trusted path (validated in ``__init__``)."""
        k = 0
        pose = self.pose
        for block in self._blocks():
            d, c = block["distance"], block["confidence"]
            masks = {k2[5:]: v for k2, v in block.items() if k2.startswith("mask_")}
            cols = {k2[4:]: v for k2, v in block.items() if k2.startswith("col_")}
            for i in range(len(d)):
                yield DepthGrid.trusted(
                    d[i], c[i], self.hfov_deg, self.vfov_deg, float(self.times[k]), self.max_range_m,
                    {n: m[i] for n, m in masks.items()}, {n: a[i] for n, a in cols.items()},
                    float(pose["camera_height_m"][k]), float(pose["camera_pitch_deg"][k]),
                    float(pose["camera_roll_deg"][k]))
                k += 1

    def identity(self) -> dict[str, Any]:
        return {"frames": self.frames, "rows": self.rows, "cols": self.cols}
