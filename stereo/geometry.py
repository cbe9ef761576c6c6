"""Disparity ↔ metres, at the matching resolution.

The matcher works on the rectified images resized by (sx, sy) (INTER_AREA). A disparity ``d_m``
measured there is ``d_m / sx`` input pixels, so

    Z = f·B / (d_m/sx + doffs) = fx_m·B / (d_m + doffs_m),   fx_m = f·sx, doffs_m = doffs·sx.

``D = d_m + doffs_m`` (the *effective* disparity, in match pixels) is what the ground plane and the
grid work with: Z = fx_m·B / D. Pixel centres follow OpenCV (integer coordinates); resizing maps
an input coordinate x to (x + 0.5)·sx − 0.5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sonify.stereo.calibration import Calibration


@dataclass(frozen=True)
class MatchGeometry:
    """The rectified pinhole geometry of the images the matcher sees."""

    width: int
    height: int
    fx: float          # focal length in match pixels, horizontal
    fy: float          # ... vertical
    cx: float
    cy: float
    doffs: float       # principal-point offset (right − left) in match pixels
    baseline_m: float
    sx: float
    sy: float

    @staticmethod
    def from_calibration(cal: Calibration, width: int, height: int) -> "MatchGeometry":
        w, h = cal.image_size
        sx, sy = width / w, height / h
        return MatchGeometry(width=int(width), height=int(height), fx=cal.focal_px * sx, fy=cal.focal_px * sy,
                             cx=(cal.cx + 0.5) * sx - 0.5, cy=(cal.cy + 0.5) * sy - 0.5, doffs=cal.doffs * sx,
                             baseline_m=cal.baseline_m, sx=sx, sy=sy)

    @property
    def fb(self) -> float:
        """fx·B: effective disparity (match px) × depth (m)."""
        return self.fx * self.baseline_m

    def effective(self, d_match: np.ndarray) -> np.ndarray:
        """D = d + doffs (match pixels)."""
        return np.asarray(d_match, dtype=np.float32) + np.float32(self.doffs)

    def depth(self, d_match: np.ndarray | float) -> np.ndarray:
        """Z (m) of match-resolution disparities; +inf where d + doffs <= 0, NaN stays NaN."""
        D = np.asarray(d_match, dtype=np.float64) + self.doffs
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(D > 0, self.fb / D, np.where(np.isnan(D), np.nan, np.inf))

    def depth_from_effective(self, D: np.ndarray | float) -> np.ndarray:
        D = np.asarray(D, dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(D > 0, self.fb / D, np.where(np.isnan(D), np.nan, np.inf))

    def effective_of_depth(self, z_m: float) -> float:
        """The effective disparity D of depth z (0 for +inf)."""
        return 0.0 if math.isinf(z_m) else self.fb / z_m

    def disparity_of_depth(self, z_m: float) -> float:
        """The match-resolution disparity d of depth z."""
        return self.effective_of_depth(z_m) - self.doffs

    @property
    def hfov_deg(self) -> float:
        return math.degrees(2 * math.atan(self.width / 2 / self.fx))

    @property
    def vfov_deg(self) -> float:
        return math.degrees(2 * math.atan(self.height / 2 / self.fy))

    # --- the ground plane in (u, v, D) -------------------------------------------------------------
    def ground_plane(self, height_m: float, pitch_deg: float, roll_deg: float = 0.0) -> np.ndarray:
        """Coefficients (a, b, c) of the flat ground D = a·(u − cx) + b·(v − cy) + c seen by a camera
        ``height_m`` above it, pitched down ``pitch_deg`` and rolled ``roll_deg`` (clockwise as the
        wearer sees it, as in :class:`sonify.scene.Camera`)."""
        return plane_from_down(self, down_vector(pitch_deg, roll_deg), height_m)


def down_vector(pitch_deg: float, roll_deg: float = 0.0) -> np.ndarray:
    """World 'down' in camera coordinates (X right, Y down, Z forward) for a pitched, rolled camera."""
    p, r = math.radians(pitch_deg), math.radians(roll_deg)
    # camera axes in world (see sonify.scene.Camera.axes); down_world = (0, 0, -1)
    fwd = np.array([0.0, math.cos(p), -math.sin(p)])
    dn = np.array([0.0, -math.sin(p), -math.cos(p)])
    right = np.array([1.0, 0.0, 0.0])
    x = math.cos(r) * right + math.sin(r) * dn
    y = -math.sin(r) * right + math.cos(r) * dn
    world_down = np.array([0.0, 0.0, -1.0])
    return np.array([x @ world_down, y @ world_down, fwd @ world_down])


def plane_from_down(g: MatchGeometry, n: np.ndarray, height_m: float) -> np.ndarray:
    """A ground plane n·X = h (n = unit down vector in camera coordinates) as (a, b, c) in (u, v, D).

    A point X = Z·((u − cx)/fx, (v − cy)/fy, 1) on the plane has 1/Z = n·(x̂)/h, so
    D = fx·B/Z = (B/h)·(n_x·(u − cx) + n_y·(fx/fy)·(v − cy) + n_z·fx).
    """
    k = g.baseline_m / height_m
    return np.array([k * n[0], k * n[1] * g.fx / g.fy, k * n[2] * g.fx])


def plane_pose(g: MatchGeometry, abc: np.ndarray) -> tuple[float, float, float]:
    """(height_m, pitch_deg, roll_deg) of the camera above the plane D = a·u' + b·v' + c.

    Arrays of planes (…, 3) give arrays. Planes with a non-positive vertical slope (a wall, a
    ceiling) give NaN height.
    """
    abc = np.asarray(abc, dtype=np.float64)
    if abc.size == 3 and abc.shape[-1] == 3:   # one plane (the common case): scalar math, no array overhead
        one = _plane_pose1(g, *abc.ravel().tolist())
        if one is not None:
            if abc.ndim == 1:
                return tuple(np.float64(x) for x in one)   # type: ignore[return-value]
            return tuple(np.full(abc.shape[:-1], x) for x in one)   # type: ignore[return-value]
    nx = abc[..., 0]
    ny = abc[..., 1] * g.fy / g.fx
    nz = abc[..., 2] / g.fx
    norm = np.sqrt(nx * nx + ny * ny + nz * nz)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = g.baseline_m / norm
        nx, ny, nz = nx / norm, ny / norm, nz / norm
        pitch = np.degrees(np.arcsin(np.clip(nz, -1, 1)))
        roll = np.degrees(np.arctan2(nx, ny))
    h = np.where(ny > 0, h, np.nan)
    return h, pitch, roll


def _plane_pose1(g: MatchGeometry, a: float, b: float, c: float) -> tuple[float, float, float] | None:
    """:func:`plane_pose` of one finite plane in scalar math (None: degenerate, use the array form)."""
    nx, ny, nz = a, b * g.fy / g.fx, c / g.fx
    norm = math.sqrt(nx * nx + ny * ny + nz * nz)
    if not (math.isfinite(norm) and norm > 0):
        return None
    h = g.baseline_m / norm
    nx, ny, nz = nx / norm, ny / norm, nz / norm
    pitch = math.degrees(math.asin(min(1.0, max(-1.0, nz))))
    roll = math.degrees(math.atan2(nx, ny))
    return (h if ny > 0 else math.nan), pitch, roll
