"""A second depth source given beside a stereo input (``--depth DIR``, ``--range FILE.csv``), matched
to the stereo frames by time and merged into each frame's grid by :mod:`sonify.stereo.fusion`.

File formats:

- **depth directory** (a depth camera, like Sound of Vision's structure sensor): one depth frame per
  file, ``<stem>.png`` (16-bit grey, millimetres, 0 = no reading) or ``<stem>.npy`` (float32 2-D,
  metres, 0/NaN = no reading, +inf = nothing within the sensor's range), in natural stem order; the
  times come from ``timestamps.csv`` (``stem,t_s``, the same form as a pairs directory), else
  frame i is at i / fps. Each frame is assumed **registered to the left camera** (the same view,
  pixel for pixel, as the rectified left image): a frame of another size is scaled to it, and must
  have the left image's aspect ratio (within 1 %). The readings of the ground (less than the front
  end's ground tolerance above the plane given by the camera's height and pitch) count as free.
- **range CSV** (a single-beam sonar, like LeChal's): a header ``t_s,range_m,azimuth_deg,
  elevation_deg,beam_deg`` then one reading a row: its time (s), the distance (m; empty, ``none`` or
  ``inf`` = no echo = free out to the sensor's range), the beam axis (degrees, azimuth
  right-positive, elevation up-positive, 0,0 = the camera's optical axis) and the beam's full cone
  angle (degrees, 0 < beam < 180). Times must increase strictly.

Time matching: the times share the stereo input's clock (its frame times, from its own
``timestamps.csv`` or index / fps). A stereo frame at t takes the latest depth frame / reading with
time in [t - tolerance, t] (default tolerance 0.2 s); when there is none, that frame's grid is the
stereo grid alone, never merged with a stale or future reading.

Merge rule, for both (``rule="nearest"`` of :func:`sonify.stereo.fusion.fuse`): a cell one source
could not measure takes the other's reading (the depth camera fills what texture-less surfaces hide
from stereo); where both measured, the nearer wins, so an echo or a depth reading nearer than what
stereo reports is believed, and "free" from the second source never clears an obstacle stereo sees
(a depth frame's cell is free when under 10 % of its readings are near, e.g. the low edge of a box).

Dependency direction: -> ``sonify.stereo`` (fusion, imported when used), the contracts.
"""

from __future__ import annotations

import bisect
import hashlib
import csv
import io
import math
import sys
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sonify.errors import InputError, ParameterError
from sonify.files import read_text, sha256_file
from sonify.grid import DepthGrid

#: Seconds a depth frame or a range reading stays usable after its time (default of --fusion-tolerance).
DEFAULT_TOLERANCE_S = 0.2
RANGE_COLUMNS = ("t_s", "range_m", "azimuth_deg", "elevation_deg", "beam_deg")
DEPTH_EXTS = (".png", ".npy")
NO_ECHO = ("", "none", "inf", "+inf")


def _natural_key(stem: str):
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", stem)]


def _number(text: str, where: str, name: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"{where}: {name} = {text!r} is not a number") from None
    if not math.isfinite(v):
        raise InputError(f"{where}: {name} = {text!r} must be finite")
    return v


def _read_rows(path: Path) -> list[list[str]]:
    text = read_text(path, "CSV file")
    try:
        return list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as e:
        raise InputError(f"{path}: cannot read ({e.__class__.__name__})") from None


def _increasing(times: list[float], path: Path) -> None:
    if any(b <= a for a, b in zip(times, times[1:])):
        raise InputError(f"{path}: times must increase strictly")


class _Timed:
    """Readings at increasing ``times`` (s); :meth:`index_at` the latest within the tolerance."""

    times: list[float]

    def index_at(self, t: float, tolerance_s: float) -> int | None:
        i = bisect.bisect_right(self.times, t + 1e-9) - 1
        if i < 0 or t - self.times[i] > tolerance_s + 1e-9:
            return None
        return i


class DepthFrames(_Timed):
    """A depth directory (see the module docstring): files by stem, times, frames read on demand."""

    def __init__(self, directory: str, fps: float) -> None:
        d = Path(directory)
        if not d.exists():
            raise InputError(f"{d}: no such --depth directory")
        if not d.is_dir():
            raise InputError(f"{d}: --depth must be a directory of depth frames (<stem>.png or <stem>.npy)")
        files: dict[str, Path] = {}
        for p in d.iterdir():
            if p.suffix.lower() in DEPTH_EXTS and p.is_file():
                if p.stem in files:
                    raise InputError(f"{d}: stem {p.stem!r} has two depth frames ({files[p.stem].name}, {p.name})")
                files[p.stem] = p
        if not files:
            raise InputError(f"{d}: no depth frames found; expected <stem>.png (16-bit, mm) or <stem>.npy (float32, m)")
        self.directory = d
        self.stems = sorted(files, key=_natural_key)
        self.files = [files[s] for s in self.stems]
        ts = d / "timestamps.csv"
        if ts.exists():
            self.times = self._timestamps(ts)
        else:
            self.times = [i / fps for i in range(len(self.stems))]
        self._cache: tuple[int, np.ndarray] | None = None

    def _timestamps(self, path: Path) -> list[float]:
        out: dict[str, float] = {}
        for i, row in enumerate(_read_rows(path), 1):
            if not row or (i == 1 and row[0].strip().lower() == "stem"):
                continue
            if len(row) != 2:
                raise InputError(f"{path}:{i}: expected 'stem,t_s', got {','.join(row)!r}")
            out[row[0].strip()] = _number(row[1], f"{path}:{i}", "t_s")
        missing = [s for s in self.stems if s not in out]
        if missing:
            raise InputError(f"{path}: no time for depth frame {missing[0]!r} ({len(missing)} missing)")
        times = [out[s] for s in self.stems]
        _increasing(times, path)
        return times

    def frame(self, i: int) -> np.ndarray:
        """Depth frame ``i`` in metres (float32; NaN = no reading)."""
        if self._cache is not None and self._cache[0] == i:
            return self._cache[1]
        p = self.files[i]
        if p.suffix.lower() == ".npy":
            from sonify.reading import open_regular

            try:
                with open_regular(p, ".npy depth frame") as f:
                    z = np.load(f, allow_pickle=False)
            except (OSError, ValueError) as e:
                raise InputError(f"{p}: not a readable .npy depth frame ({e.__class__.__name__})") from None
            if z.ndim != 2 or z.dtype.kind != "f":
                raise InputError(f"{p}: a .npy depth frame must be a 2-D float array in metres, got {z.dtype} {z.shape}")
            z = z.astype(np.float32)
        else:
            import cv2

            from sonify.stereo.imageio import decode_image

            img = decode_image(p, cv2.IMREAD_UNCHANGED, "PNG depth frame")
            if img is None:
                raise InputError(f"{p}: not a readable PNG depth frame")
            if img.ndim != 2 or img.dtype != np.uint16:
                raise InputError(f"{p}: a PNG depth frame must be 16-bit single-channel millimetres, got "
                                 f"{img.dtype} with {1 if img.ndim == 2 else img.shape[2]} channels")
            z = img.astype(np.float32) / 1000.0
        z = np.where(z > 0, z, np.float32(np.nan)).astype(np.float32)
        self._cache = (i, z)
        return z

    def identity(self) -> dict[str, Any]:
        h = hashlib.sha256()  # over the frames' own sha256 digests in stem order, then timestamps.csv
        for p in self.files + ([self.directory / "timestamps.csv"] if (self.directory / "timestamps.csv").is_file() else []):
            h.update(sha256_file(p).encode())
        return {"kind": "depth", "path": str(self.directory), "sha256": h.hexdigest(), "frames": len(self.files)}


@dataclass(frozen=True)
class RangeReading:
    t_s: float
    range_m: float | None      # None = no echo
    azimuth_deg: float
    elevation_deg: float
    beam_deg: float


class RangeReadings(_Timed):
    """A range CSV (see the module docstring), checked row by row (errors name the line)."""

    def __init__(self, path: str) -> None:
        p = Path(path)
        if not p.exists():
            raise InputError(f"{p}: no such --range file")
        rows = _read_rows(p)
        header = [c.strip().lower() for c in rows[0]] if rows else []
        if header != list(RANGE_COLUMNS):
            raise InputError(f"{p}:1: expected the header {','.join(RANGE_COLUMNS)}, got {','.join(header)!r}")
        self.path = p
        self.readings: list[RangeReading] = []
        for i, row in enumerate(rows[1:], 2):
            if not row:
                continue
            where = f"{p}:{i}"
            if len(row) != len(RANGE_COLUMNS):
                raise InputError(f"{where}: expected {len(RANGE_COLUMNS)} values ({','.join(RANGE_COLUMNS)}), "
                                 f"got {','.join(row)!r}")
            t, az, el, beam = (_number(row[k], where, RANGE_COLUMNS[k]) for k in (0, 2, 3, 4))
            r = None if row[1].strip().lower() in NO_ECHO else _number(row[1], where, "range_m")
            if r is not None and r <= 0:
                raise InputError(f"{where}: range_m = {row[1]!r} must be > 0 m (empty = no echo)")
            if not 0 < beam < 180:
                raise InputError(f"{where}: beam_deg = {row[4]!r} must be in (0, 180)")
            if not (-90 < az < 90 and -90 < el < 90):
                raise InputError(f"{where}: the beam axis (azimuth {az}, elevation {el}) must point forward (|angle| < 90)")
            self.readings.append(RangeReading(t, r, az, el, beam))
        if not self.readings:
            raise InputError(f"{p}: no range readings")
        self.times = [r.t_s for r in self.readings]
        _increasing(self.times, p)

    def identity(self) -> dict[str, Any]:
        return {"kind": "range", "path": str(self.path), "sha256": sha256_file(self.path), "readings": len(self.readings)}


class Fusion:
    """The second depth source(s) of a stereo input, applied frame by frame (:meth:`apply`) once
    :meth:`bind` gave it the stereo front end (its calibration and ground tolerance) and the
    camera's mounting (height_m, pitch_deg); ``used`` counts the frames each source was merged into."""

    def __init__(self, depth: DepthFrames | None, ranges: RangeReadings | None, *, tolerance_s: float) -> None:
        self.depth, self.ranges = depth, ranges
        self.tolerance_s = tolerance_s
        self.calibration: Any = None
        self.mounting = (0.0, 0.0)
        self.ground_tolerance_m = 0.0
        self.used = {"depth": 0, "range": 0}
        #: offline (True): a bad depth frame is an InputError, one line, exit 2. Live (False): the
        #: frame is merged without it and counted in ``skipped`` (one warning line the first time),
        #: so one unreadable depth frame never stops the walker's sound.
        self.strict = True
        self.skipped = 0

    def bind(self, frontend: Any, mounting: tuple[float, float]) -> "Fusion":
        """Use ``frontend``'s calibration and ground tolerance, and the camera ``mounting``."""
        self.calibration = frontend.calibration
        self.ground_tolerance_m = float(frontend.params.ground_tolerance_m)
        self.mounting = (float(mounting[0]), float(mounting[1]))
        return self

    def apply(self, grid: DepthGrid, t: float, left_shape: tuple[int, int]) -> DepthGrid:
        """``grid`` (the stereo grid of the frame at ``t``, left image of ``left_shape`` = (h, w))
        merged with the depth frame / range reading matched to ``t`` (module docstring)."""
        from sonify.stereo import fusion

        if self.depth is not None:
            try:
                grid = self._apply_depth(grid, t, left_shape)
            except InputError as e:
                if self.strict:
                    raise
                if not self.skipped:
                    print(f"sonify: warning: {e}; this frame plays without the depth camera", file=sys.stderr)
                self.skipped += 1
        if self.ranges is not None:
            i = self.ranges.index_at(t, self.tolerance_s)
            if i is not None:
                r = self.ranges.readings[i]
                grid = fusion.fuse_range(grid, r.range_m, azimuth_deg=r.azimuth_deg, elevation_deg=r.elevation_deg,
                                         beam_deg=r.beam_deg, prefer="stereo", rule="nearest")
                self.used["range"] += 1
        return grid

    def _apply_depth(self, grid: DepthGrid, t: float, left_shape: tuple[int, int]) -> DepthGrid:
        """``grid`` merged with the depth frame matched to ``t`` (unchanged when none is)."""
        from sonify.stereo import fusion

        i = self.depth.index_at(t, self.tolerance_s)
        if i is None:
            return grid
        z = self.depth.frame(i)
        h, w = left_shape
        zh, zw = z.shape
        if abs(zw / zh - w / h) > 0.01 * (w / h):
            raise InputError(f"{self.depth.files[i]}: depth frame is {zw}x{zh} but the left image is {w}x{h} "
                             "(a registered depth frame must have the left image's aspect ratio)")
        cal = self.calibration
        k = zh / cal.image_size[1]   # the calibration's intrinsics at the depth frame's size
        z = fusion.drop_ground(z, cal.focal_px * k, (cal.cy + 0.5) * k - 0.5,
                               self.mounting[0], self.mounting[1], self.ground_tolerance_m)
        grid = fusion.fuse_depth_image(grid, z, prefer="depth", rule="nearest")
        self.used["depth"] += 1
        return grid

    def identity(self) -> list[dict[str, Any]]:
        """What the sidecar records: each source's kind, path, sha256, and the frames it was used for."""
        out = []
        for src, key in ((self.depth, "depth"), (self.ranges, "range")):
            if src is not None:
                out.append(dict(src.identity(), tolerance_s=self.tolerance_s, frames_fused=self.used[key]))
        if self.depth is not None and self.skipped:
            out[0]["frames_skipped"] = self.skipped
        return out


def open_fusion(depth: str | None, range_csv: str | None, fps: float,
                tolerance_s: float | None = None) -> Fusion | None:
    """The Fusion of ``--depth``/``--range`` (None when neither is given), its files checked now:
    every file error is one line before any frame is processed. ``fps``: the times of a depth
    directory without timestamps.csv (frame i at i / fps, as a pairs directory)."""
    if depth is None and range_csv is None:
        return None
    tol = DEFAULT_TOLERANCE_S if tolerance_s is None else tolerance_s
    if not (math.isfinite(tol) and 0 <= tol <= 10):
        raise ParameterError(f"--fusion-tolerance {tol} is not allowed: must be 0..10 s")
    frames = DepthFrames(depth, fps) if depth is not None else None
    ranges = RangeReadings(range_csv) if range_csv is not None else None
    return Fusion(frames, ranges, tolerance_s=tol)
