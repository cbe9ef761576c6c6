"""Stereo calibration: chessboard detection, calibrate/stereoCalibrate, rectification, JSON files.

A :class:`Calibration` is what the front end needs to turn a raw stereo pair into metres:

- the **short form** for pairs that are already rectified (Middlebury, the synthetic renderer)::

      {"focal_px": f, "baseline_m": B, "cx": cx, "cy": cy, "doffs": doffs, "image_size": [w, h]}

  with Z = f·B/(d + doffs), d the disparity in pixels of the (rectified) input images;
- the **full form** written by :func:`calibrate`: K1, D1, K2, D2, R, T, image_size, rms_px and the
  rectification products R1, R2, P1, P2, Q (lengths in metres, matrices as nested lists). The
  rectified focal length, baseline and principal point are read from P1/P2.

Pixel convention: OpenCV's (pixel centres at integer coordinates).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import cv2
import numpy as np

from sonify.errors import InputError, ParameterError

SHORT_KEYS = ("focal_px", "baseline_m", "cx", "cy", "doffs", "image_size")
FULL_KEYS = ("K1", "D1", "K2", "D2", "R", "T", "image_size", "rms_px", "R1", "R2", "P1", "P2", "Q")
MIN_VIEWS = 5
#: a calibration result is refused unless each camera's horizontal view lies within these degrees,
#: the stereo reprojection error is at most MAX_RMS_PX and the baseline within these metres
PLAUSIBLE_HFOV_DEG = (10.0, 170.0)
MAX_RMS_PX = 2.0
PLAUSIBLE_BASELINE_M = (0.005, 5.0)


@dataclass(frozen=True, eq=False)
class Calibration:
    """Rectified stereo geometry (+ the raw calibration and rectification maps for the full form).

    ``image_size`` is (width, height) of the *input* images. ``focal_px``, ``cx``, ``cy`` and
    ``doffs`` are in rectified input pixels; ``baseline_m`` in metres.
    """

    image_size: tuple[int, int]
    focal_px: float
    baseline_m: float
    cx: float
    cy: float
    doffs: float = 0.0
    full: dict[str, Any] | None = None      # K1 ... Q as numpy arrays, rms_px as float
    source: str = ""                         # the file it came from (for messages)
    _maps: list = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        w, h = (int(v) for v in self.image_size)
        if w < 1 or h < 1:
            raise ParameterError(f"calibration image_size must be positive [width, height], got {self.image_size}")
        object.__setattr__(self, "image_size", (w, h))
        for name in ("focal_px", "baseline_m"):
            v, most = float(getattr(self, name)), (1e6 if name == "focal_px" else 100.0)  # px, m
            if not (math.isfinite(v) and 0 < v <= most):
                raise ParameterError(f"calibration {name} must be a positive number <= {most:g}, got {v!r}")
        for name in ("cx", "cy", "doffs"):
            if not math.isfinite(float(getattr(self, name))):
                raise ParameterError(f"calibration {name} must be a finite number")

    # --- derived --------------------------------------------------------------------------------
    @property
    def rectified(self) -> bool:
        """True for the short form: the input pairs are already rectified (no remapping)."""
        return self.full is None

    @property
    def rms_px(self) -> float | None:
        return None if self.full is None else float(self.full["rms_px"])

    @property
    def hfov_deg(self) -> float:
        return math.degrees(2 * math.atan(self.image_size[0] / 2 / self.focal_px))

    @property
    def vfov_deg(self) -> float:
        return math.degrees(2 * math.atan(self.image_size[1] / 2 / self.focal_px))

    def depth(self, disparity_px: np.ndarray | float) -> np.ndarray:
        """Z = f·B/(d + doffs) in metres for input-resolution disparities (inf where d + doffs <= 0)."""
        d = np.asarray(disparity_px, dtype=np.float64) + self.doffs
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(d > 0, self.focal_px * self.baseline_m / d, np.inf)

    def disparity(self, depth_m: np.ndarray | float) -> np.ndarray:
        """The input-resolution disparity of depth ``depth_m`` (the inverse of :meth:`depth`)."""
        z = np.asarray(depth_m, dtype=np.float64)
        with np.errstate(divide="ignore"):
            return self.focal_px * self.baseline_m / z - self.doffs

    def summary(self) -> str:
        """One line for the CLI: focal length, baseline, and for a calibration its errors."""
        w, h = self.image_size
        text = (f"{w}x{h}, focal {self.focal_px:.1f} px, baseline {self.baseline_m * 1000:.1f} mm, "
                f"principal point ({self.cx:.1f}, {self.cy:.1f}), doffs {self.doffs:.2f} px")
        if self.full is not None:
            text += f", stereo reprojection error {self.rms_px:.3f} px"
            if "views_used" in self.full:
                text += (f" (left {self.full['rms_left_px']:.3f}, right {self.full['rms_right_px']:.3f} px; "
                         f"{self.full['views_used']} views)")
        return text

    def name(self) -> str:
        return self.source or "calibration"

    def check_size(self, width: int, height: int, what: str) -> None:
        """InputError if images of ``what`` are not the size this calibration was made for."""
        if (int(width), int(height)) != self.image_size:
            raise InputError(f"{what}: images are {width}x{height} but {self.name()} is for "
                             f"{self.image_size[0]}x{self.image_size[1]} images")

    # --- rectification --------------------------------------------------------------------------
    def maps(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(left map x, left map y, right map x, right map y) for cv2.remap, float32 (CV_32FC1).

        Float maps, not OpenCV's fixed-point CV_16SC2 pair: measured here at 640 x 480 (uint8,
        INTER_LINEAR, one thread) the remap takes ~0.83 ms against ~1.07, and lands closer to the
        exact bilinear interpolation (RMS 0.29 against 0.31 grey levels on a distorted, rotated
        rig; identical on an ideal one); they take 8 bytes a pixel instead of 6."""
        if self.full is None:
            raise ParameterError("an already-rectified (short form) calibration has no rectification maps")
        if not self._maps:
            f = self.full
            size = self.image_size
            m1 = cv2.initUndistortRectifyMap(f["K1"], f["D1"], f["R1"], f["P1"], size, cv2.CV_32FC1)
            m2 = cv2.initUndistortRectifyMap(f["K2"], f["D2"], f["R2"], f["P2"], size, cv2.CV_32FC1)
            self._maps.extend([m1[0], m1[1], m2[0], m2[1]])
        return tuple(self._maps)  # type: ignore[return-value]

    def maps_for(self, width: int, height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Rectification maps for the raw images *already resized* to width×height (INTER_AREA):
        resize first, then rectify at the small size, which costs (small/input)² of a full remap.
        The output is the rectified image at width×height (pixel centres as in cv2.resize)."""
        if self.full is None:
            raise ParameterError("an already-rectified (short form) calibration has no rectification maps")
        key = (int(width), int(height))
        if key == self.image_size:
            return self.maps()
        cache = self._maps_by_size if hasattr(self, "_maps_by_size") else None
        if cache is None:
            cache = {}
            object.__setattr__(self, "_maps_by_size", cache)
        if key not in cache:
            w, h = self.image_size
            sx, sy = width / w, height / h
            S = np.array([[sx, 0, 0.5 * sx - 0.5], [0, sy, 0.5 * sy - 0.5], [0, 0, 1.0]])
            f = self.full
            m = []
            for K, D, R, P in ((f["K1"], f["D1"], f["R1"], f["P1"]), (f["K2"], f["D2"], f["R2"], f["P2"])):
                a, b = cv2.initUndistortRectifyMap(S @ K, D, R, S @ P, key, cv2.CV_32FC1)
                m.extend([a, b])
            cache[key] = tuple(m)
        return cache[key]

    def rectify_small(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rectify images that were resized from the input size (see :meth:`maps_for`)."""
        if self.full is None:
            return left, right
        l1, l2, r1, r2 = self.maps_for(left.shape[1], left.shape[0])
        return (cv2.remap(left, l1, l2, cv2.INTER_LINEAR), cv2.remap(right, r1, r2, cv2.INTER_LINEAR))

    def rectify(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rectified (left, right); the short form returns the images unchanged."""
        if self.full is None:
            return left, right
        l1, l2, r1, r2 = self.maps()
        return (cv2.remap(left, l1, l2, cv2.INTER_LINEAR), cv2.remap(right, r1, r2, cv2.INTER_LINEAR))

    # --- files ----------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        if self.full is None:
            return {"focal_px": float(self.focal_px), "baseline_m": float(self.baseline_m),
                    "cx": float(self.cx), "cy": float(self.cy), "doffs": float(self.doffs),
                    "image_size": list(self.image_size)}
        out: dict[str, Any] = {}
        for k in FULL_KEYS:
            v = self.full[k] if k in self.full else None
            if k == "image_size":
                out[k] = list(self.image_size)
            elif k == "rms_px":
                out[k] = float(v)
            else:
                out[k] = np.asarray(v, dtype=np.float64).tolist()
        return out

    def save(self, path: str | os.PathLike) -> None:
        """Write the JSON file atomically (temporary name, then rename)."""
        from sonify.files import atomic_paths  # a unique temporary, renamed into place (or removed)

        with atomic_paths(path) as (tmp,), open(tmp, "w", encoding="utf-8") as f:
            json.dump(self.to_dict(), f, indent=1)
            f.write("\n")

    def scaled(self, sx: float, sy: float | None = None) -> "Calibration":
        """The short-form geometry of the rectified images resized by (sx, sy) (INTER_AREA-style
        pixel-centre mapping). Only meaningful when sx == sy for the focal length; the front end
        uses :class:`stereo.geometry.MatchGeometry` for anisotropic scales."""
        sy = sx if sy is None else sy
        w, h = self.image_size
        return Calibration(image_size=(round(w * sx), round(h * sy)), focal_px=self.focal_px * sx,
                           baseline_m=self.baseline_m, cx=(self.cx + 0.5) * sx - 0.5,
                           cy=(self.cy + 0.5) * sy - 0.5, doffs=self.doffs * sx, source=self.source)


def short_calibration(focal_px: float, baseline_m: float, image_size: Sequence[int], cx: float | None = None,
                      cy: float | None = None, doffs: float = 0.0, source: str = "") -> Calibration:
    """A short-form (already rectified) calibration; cx, cy default to the image centre."""
    w, h = int(image_size[0]), int(image_size[1])
    return Calibration(image_size=(w, h), focal_px=float(focal_px), baseline_m=float(baseline_m),
                       cx=(w - 1) / 2 if cx is None else float(cx), cy=(h - 1) / 2 if cy is None else float(cy),
                       doffs=float(doffs), source=source)


def ideal_full_calibration(cal: Calibration) -> Calibration:
    """The full-form calibration of the ideal rig a short-form one describes (identical cameras, no
    distortion, parallel axes), through cv2.stereoRectify: the same geometry via the remap path."""
    K = np.array([[cal.focal_px, 0, cal.cx], [0, cal.focal_px, cal.cy], [0, 0, 1.0]])
    d0 = np.zeros((1, 5))
    t = np.array([[-cal.baseline_m], [0.0], [0.0]])
    r1, r2, p1, p2, q, _, _ = cv2.stereoRectify(K, d0, K, d0, cal.image_size, np.eye(3), t,
                                                flags=cv2.CALIB_ZERO_DISPARITY, alpha=-1)
    data = {"K1": K, "D1": d0, "K2": K, "D2": d0, "R": np.eye(3), "T": t, "image_size": list(cal.image_size),
            "rms_px": 0.0, "R1": r1, "R2": r2, "P1": p1, "P2": p2, "Q": q}
    return from_dict({k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in data.items()},
                     where=(cal.source or "calibration") + " (ideal full form)")


def _matrix(data: dict, key: str, shape: tuple[int, ...] | None, where: str) -> np.ndarray:
    try:
        a = np.asarray(data[key], dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{where}: {key} must be a matrix of numbers (nested lists)") from None
    if shape is not None and a.shape != shape and not (key in ("D1", "D2") and a.size in (4, 5, 8, 12, 14)):
        raise InputError(f"{where}: {key} has shape {list(a.shape)}, expected {list(shape)}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{where}: {key} holds non-finite numbers")
    return a


def from_dict(data: Any, where: str = "calibration") -> Calibration:
    """Build a Calibration from either JSON form; InputError names ``where`` and the bad key."""
    if not isinstance(data, dict):
        raise InputError(f"{where}: a calibration file holds a JSON object, got {type(data).__name__}")
    size = data.get("image_size")
    if (not isinstance(size, (list, tuple)) or len(size) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size)):
        raise InputError(f"{where}: image_size must be [width, height] in pixels, got {size!r}")
    keys = set(data)
    if "P1" in keys or "K1" in keys:
        missing = [k for k in FULL_KEYS if k not in keys]
        if missing:
            raise InputError(f"{where}: a full calibration needs {', '.join(FULL_KEYS)}; missing {', '.join(missing)}")
        extra = sorted(keys - set(FULL_KEYS))
        if extra:
            raise InputError(f"{where}: unknown key {extra[0]!r} in a full calibration; allowed: {', '.join(FULL_KEYS)}")
        shapes = {"K1": (3, 3), "K2": (3, 3), "D1": None, "D2": None, "R": (3, 3), "T": (3, 1),
                  "R1": (3, 3), "R2": (3, 3), "P1": (3, 4), "P2": (3, 4), "Q": (4, 4)}
        full: dict[str, Any] = {}
        for k, shape in shapes.items():
            a = _matrix(data, k, shape if k != "T" else None, where)
            if k == "T":
                if a.size != 3:
                    raise InputError(f"{where}: T must hold 3 numbers (metres), got {a.size}")
                a = a.reshape(3, 1)
            if k in ("D1", "D2"):
                a = a.reshape(1, -1)
            full[k] = a
        for k in ("K1", "K2"):  # camera matrices are inverted when rectifying: a singular one cannot be
            K = full[k]
            if not (K[0, 0] > 0 and K[1, 1] > 0) or abs(np.linalg.det(K)) < 1e-9 * abs(K[0, 0] * K[1, 1]) \
                    or np.linalg.cond(K) > 1e12:
                raise InputError(f"{where}: {k} is not allowed: a camera matrix needs focal lengths > 0 and "
                                 "must be invertible (it is singular)")
        for k in ("R", "R1", "R2"):
            if abs(abs(np.linalg.det(full[k])) - 1.0) > 1e-3:
                raise InputError(f"{where}: {k} is not allowed: a rotation matrix must have determinant 1, "
                                 f"got {np.linalg.det(full[k]):.4g}")
        rms = data["rms_px"]
        if isinstance(rms, bool) or not isinstance(rms, (int, float)) or not math.isfinite(rms) or rms < 0:
            raise InputError(f"{where}: rms_px must be a non-negative number, got {rms!r}")
        full["rms_px"] = float(rms)
        p1, p2 = full["P1"], full["P2"]
        f = p1[0, 0]
        if not f > 0:
            raise InputError(f"{where}: P1 has a non-positive focal length {f}")
        baseline = -p2[0, 3] / p2[0, 0]
        if abs(baseline) <= 0:
            raise InputError(f"{where}: P2 gives a zero baseline; is it a stereo rectification?")
        if baseline < 0:
            raise InputError(f"{where}: P2 puts the right camera to the left (baseline {baseline:.4f} m); "
                             "swap --left and --right")
        if abs(p1[1, 2] - p2[1, 2]) > 0.5 or abs(p1[0, 0] - p2[0, 0]) > 1e-6 * f:
            raise InputError(f"{where}: P1 and P2 are not a horizontal stereo rectification (different f or cy)")
        return Calibration(image_size=(size[0], size[1]), focal_px=float(f), baseline_m=float(baseline),
                           cx=float(p1[0, 2]), cy=float(p1[1, 2]), doffs=float(p2[0, 2] - p1[0, 2]),
                           full=full, source=where)
    missing = [k for k in SHORT_KEYS if k not in keys]
    if missing:
        raise InputError(f"{where}: a calibration needs either {', '.join(SHORT_KEYS)} (already rectified pairs) "
                         f"or the full form ({', '.join(FULL_KEYS)}); missing {', '.join(missing)}")
    extra = sorted(keys - set(SHORT_KEYS))
    if extra:
        raise InputError(f"{where}: unknown key {extra[0]!r}; allowed: {', '.join(SHORT_KEYS)}")
    vals = {}
    for k in ("focal_px", "baseline_m", "cx", "cy", "doffs"):
        v = data[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{where}: {k} = {v!r} is not allowed: must be a number")
        vals[k] = float(v)
    for k in ("focal_px", "baseline_m"):
        if vals[k] <= 0:
            raise InputError(f"{where}: {k} = {vals[k]} is not allowed: must be > 0 ({'metres' if k == 'baseline_m' else 'pixels'})")
    return Calibration(image_size=(size[0], size[1]), source=where, **vals)


def load_calibration(path: str | os.PathLike) -> Calibration:
    """Read a calibration JSON file (either form); InputError names the file and the problem."""
    from sonify.files import read_json  # a regular file (a FIFO would block), nested at most 32 deep

    path = Path(path)
    data = read_json(path, "calibration file")
    return from_dict(data, where=str(path))


# --- calibrating from chessboard views ---------------------------------------------------------------

def board_points(pattern: tuple[int, int], square_m: float) -> np.ndarray:
    """The board's inner corners in board coordinates (metres, z = 0), OpenCV's corner order."""
    cols, rows = pattern
    g = np.zeros((rows * cols, 3), np.float32)
    g[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square_m
    return g


def _read_grey(path: str | os.PathLike) -> np.ndarray:
    from sonify.stereo.imageio import decode_image

    p = Path(path)
    img = decode_image(p, cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"{p}: not an image file OpenCV can read")
    return img


def find_corners(grey: np.ndarray, pattern: tuple[int, int]) -> np.ndarray | None:
    """Sub-pixel inner corners (N, 1, 2) float32 of a ``pattern`` = (cols, rows) chessboard, or None."""
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, corners = cv2.findChessboardCorners(grey, pattern, flags=flags)
    if not ok:
        return None
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    corners = cv2.cornerSubPix(grey, corners, (5, 5), (-1, -1), crit)
    return corners.reshape(-1, 1, 2).astype(np.float32)


def calibrate(left_paths: Sequence[str | os.PathLike], right_paths: Sequence[str | os.PathLike],
              pattern: tuple[int, int] = (9, 6), square_mm: float = 25.0, *,
              min_views: int = MIN_VIEWS, on_pair: Callable[[int], None] | None = None) -> Calibration:
    """Calibrate a stereo rig from chessboard views, paired in the order given.

    ``pattern`` = (columns, rows) of *inner* corners; ``square_mm`` the square size. Each camera is
    calibrated alone (cv2.calibrateCamera), then the pair with fixed intrinsics (stereoCalibrate),
    then rectified (stereoRectify, zero disparity at infinity, alpha 0). The returned calibration's
    ``rms_px`` is the stereo reprojection error. Refuses (InputError) unequal lists, unreadable or
    mismatched images, and fewer than ``min_views`` pairs in which the pattern is found in both.
    ``on_pair(n)``, if given, is called after the n-th pair is searched (for a caller's progress:
    finding the corners is the slow part, about a second a pair at full resolution).
    """
    left_paths, right_paths = list(left_paths), list(right_paths)
    if len(pattern) != 2 or min(pattern) < 2:
        raise ParameterError(f"pattern must be (columns, rows) of inner corners, each >= 2, got {pattern}")
    pattern = (int(pattern[0]), int(pattern[1]))
    if not (square_mm > 0 and math.isfinite(square_mm)):
        raise ParameterError(f"square_mm = {square_mm} is not allowed: must be > 0")
    if not left_paths or len(left_paths) != len(right_paths):
        raise InputError(f"calibrate: need the same number of left and right images, got "
                         f"{len(left_paths)} left and {len(right_paths)} right")
    obj = board_points(pattern, square_mm / 1000.0)
    size = None
    obj_pts, left_pts, right_pts, failed = [], [], [], []
    for n, (lp, rp) in enumerate(zip(left_paths, right_paths), 1):
        gl, gr = _read_grey(lp), _read_grey(rp)
        if gl.shape != gr.shape:
            raise InputError(f"{rp}: is {gr.shape[1]}x{gr.shape[0]} but its left view {lp} is {gl.shape[1]}x{gl.shape[0]}")
        if size is None:
            size = (gl.shape[1], gl.shape[0])
        elif size != (gl.shape[1], gl.shape[0]):
            raise InputError(f"{lp}: is {gl.shape[1]}x{gl.shape[0]} but the first view is {size[0]}x{size[1]}")
        cl, cr = find_corners(gl, pattern), find_corners(gr, pattern)
        if on_pair is not None:
            on_pair(n)
        if cl is None or cr is None:
            failed.append(str(lp if cl is None else rp))
            continue
        obj_pts.append(obj)
        left_pts.append(cl)
        right_pts.append(cr)
    pat = f"{pattern[0]}x{pattern[1]}"
    if not obj_pts:
        raise InputError(f"calibrate: a {pat} chessboard (inner corners, columns x rows) was found in none of the "
                         f"{len(left_paths)} pairs (e.g. {failed[0]}); check --pattern and the images")
    if len(obj_pts) < min_views:
        shown = ", ".join(failed[:3]) + (" ..." if len(failed) > 3 else "")
        raise InputError(f"calibrate: only {len(obj_pts)} of {len(left_paths)} pairs show the {pat} chessboard in both "
                         f"views; need at least {min_views} (not found in: {shown})")
    rms1, k1, d1, _, _ = cv2.calibrateCamera(obj_pts, left_pts, size, None, None)
    rms2, k2, d2, _, _ = cv2.calibrateCamera(obj_pts, right_pts, size, None, None)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-6)
    rms, k1, d1, k2, d2, r, t, _, _ = cv2.stereoCalibrate(
        obj_pts, left_pts, right_pts, k1, d1, k2, d2, size, criteria=crit, flags=cv2.CALIB_FIX_INTRINSIC)
    r1, r2, p1, p2, q, _, _ = cv2.stereoRectify(k1, d1, k2, d2, size, r, t, flags=cv2.CALIB_ZERO_DISPARITY, alpha=0)
    data = {"K1": k1, "D1": d1, "K2": k2, "D2": d2, "R": r, "T": t, "image_size": list(size), "rms_px": float(rms),
            "R1": r1, "R2": r2, "P1": p1, "P2": p2, "Q": q}
    data = {k: (np.asarray(v).tolist() if isinstance(v, np.ndarray) else v) for k, v in data.items()}
    check_plausible(k1, k2, t, float(rms), size, len(obj_pts))
    cal = from_dict(data, where="calibrate")
    cal.full["views_used"] = len(obj_pts)  # type: ignore[index]
    cal.full["rms_left_px"], cal.full["rms_right_px"] = float(rms1), float(rms2)  # type: ignore[index]
    return cal


def check_plausible(k1, k2, t, rms_px: float, size: tuple[int, int], views: int) -> None:
    """Refuse (one-line InputError, nothing written) a stereo calibration no real rig gives: a
    focal length whose horizontal view is outside :data:`PLAUSIBLE_HFOV_DEG` (a 600 px camera
    "calibrated" to 13 550 px: the boards did not constrain it), a reprojection error above
    :data:`MAX_RMS_PX`, or a baseline outside :data:`PLAUSIBLE_BASELINE_M`. The message says what
    to do (views that tilt the board and reach the image's corners)."""
    advice = f"({views} views: tilt the board and move it into the image corners, then calibrate again)"
    w = float(size[0])
    for name, k in (("left", k1), ("right", k2)):
        f = float(np.asarray(k)[0][0])
        hfov = 2.0 * math.degrees(math.atan(w / 2.0 / f)) if f > 0 else 0.0
        if not PLAUSIBLE_HFOV_DEG[0] <= hfov <= PLAUSIBLE_HFOV_DEG[1]:
            raise InputError(f"calibrate: the {name} focal length came out {f:.0f} px, a {hfov:.1f} degree view for "
                             f"{int(w)} px wide images (plausible: {PLAUSIBLE_HFOV_DEG[0]:g}-{PLAUSIBLE_HFOV_DEG[1]:g} "
                             f"degrees) {advice}; nothing written")
    if not rms_px <= MAX_RMS_PX:
        raise InputError(f"calibrate: reprojection error {rms_px:.2f} px (at most {MAX_RMS_PX:g}) {advice}; "
                         "nothing written")
    b = float(np.linalg.norm(np.asarray(t, np.float64)))
    if not PLAUSIBLE_BASELINE_M[0] <= b <= PLAUSIBLE_BASELINE_M[1]:
        raise InputError(f"calibrate: the baseline came out {b * 1000:.1f} mm (plausible: "
                         f"{PLAUSIBLE_BASELINE_M[0] * 1000:g} mm to {PLAUSIBLE_BASELINE_M[1]:g} m) {advice}; "
                         "nothing written")
