"""Synthetic stereo renderer: left/right views of a :class:`sonify.scene.Scene` with exact disparity.

Both views are ray-cast with :meth:`Scene.cast` (the right camera at +baseline along the camera's
X axis, identical intrinsics: an ideal rectified rig, doffs = 0). Surfaces carry a texture anchored
to the *world* point they show (so the two views agree wherever a point is seen by both):
a sum of random 3-D sinusoids, each attenuated by the frequency it projects to in the image
(measured from the per-pixel world footprint), so the texture is band-limited and does not alias
at a distance or at grazing angles. Each surface label gets its own albedo; the sky is a smooth
(texture-less) gradient unless ``sky="far"`` gives it a texture anchored to direction (disparity 0).
Gaussian sensor noise is added independently to each view.

``stripes`` paints objects with vertical bars instead (fences, railings, blinds: the periodic
texture that fools a matcher): a square wave of the given period along the object's horizontal
axis, integrated over each pixel's footprint as a camera's pixel area does (so a period near
two pixels aliases like it would in a real image, no more).

Ground-truth disparity is f·B/Z in input pixels (0 where nothing is hit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sonify.errors import ParameterError
from typing import Mapping

from sonify.scene import LABEL_GROUND, LABEL_HOLE, LABEL_SKY, Scene, SceneObject
from sonify.stereo.calibration import Calibration, short_calibration


@dataclass(frozen=True)
class StereoRender:
    left: np.ndarray           # uint8 (H, W) grey
    right: np.ndarray
    disparity: np.ndarray      # float32 (H, W) exact left-view disparity in px (0 = infinitely far)
    depth: np.ndarray          # float32 (H, W) left-view depth Z in m (+inf where nothing is hit)
    label: np.ndarray          # int16 (H, W) scene labels of the left view
    height_m: np.ndarray       # float32 (H, W) world height of the left view's points (NaN for sky)
    calibration: Calibration


class _Texture:
    """World-anchored, band-limited, non-periodic texture: 3-D value noise (a hashed random lattice,
    smoothly interpolated) summed over octaves of lattice spacing 0.8 m … 2.5 cm. Each octave fades
    out where one lattice cell projects to fewer than ~3 pixels (measured from the per-pixel world
    footprint), so the texture does not alias at a distance or at grazing angles."""

    SPACINGS = (0.8, 0.4, 0.2, 0.1, 0.05, 0.025)

    def __init__(self, seed: int) -> None:
        rng = np.random.default_rng(seed)
        self.table = rng.uniform(-1.0, 1.0, 1 << 16)
        self.offsets = rng.uniform(0, 1000, (len(self.SPACINGS), 3))
        self.amp = np.array([0.5, 0.6, 0.7, 0.8, 0.8, 0.8])

    def _noise(self, p: np.ndarray) -> np.ndarray:
        i = np.floor(p).astype(np.int64)
        f = p - i
        w = f * f * (3 - 2 * f)                                  # smoothstep
        out = 0.0
        for dx in (0, 1):
            wx = w[..., 0] if dx else 1 - w[..., 0]
            for dy in (0, 1):
                wy = w[..., 1] if dy else 1 - w[..., 1]
                for dz in (0, 1):
                    wz = w[..., 2] if dz else 1 - w[..., 2]
                    h = ((i[..., 0] + dx) * 73856093) ^ ((i[..., 1] + dy) * 19349663) ^ ((i[..., 2] + dz) * 83492791)
                    out = out + wx * wy * wz * self.table[h & 0xFFFF]
        return out

    def __call__(self, points: np.ndarray, du: np.ndarray, dv: np.ndarray, cutoff: float = 0.3) -> np.ndarray:
        """Texture value (≈ −1..1) at world ``points`` (H, W, 3); ``du``/``dv`` are the world
        footprints of one pixel step (H, W, 3)."""
        foot = np.sqrt(np.linalg.norm(du, axis=2) * np.linalg.norm(dv, axis=2))   # geometric mean: keeps
        # horizontal detail on the foreshortened ground (what stereo matches), some aliasing along v
        out = np.zeros(points.shape[:2], np.float64)
        for s, off, a in zip(self.SPACINGS, self.offsets, self.amp):
            f = foot / s                                            # lattice cells per pixel
            w = np.clip((cutoff - f) / (0.5 * cutoff), 0.0, 1.0)
            if not np.any(w > 0):
                continue
            out += a * w * self._noise(points / s + off)
        return out * 1.6


def _footprint(points: np.ndarray, axis: int) -> np.ndarray:
    """World step per pixel along ``axis`` (0 rows, 1 cols): the smaller of the forward and backward
    differences, so a depth edge does not blur the texture of the surface it bounds."""
    p = points
    fwd = np.diff(p, axis=axis, append=np.take(p, [-1], axis=axis))
    bwd = np.diff(p, axis=axis, prepend=np.take(p, [0], axis=axis))
    nf, nb = np.linalg.norm(fwd, axis=2), np.linalg.norm(bwd, axis=2)
    out = np.where((nf <= nb)[..., None], fwd, bwd)
    edge = (nf == 0)[..., None]
    return np.where(edge, bwd, out)


def _stripe_axis(obj: SceneObject) -> np.ndarray:
    """The horizontal world direction along which an object's bars repeat (its face's width)."""
    if obj.kind == "wall":
        (x1, y1), (x2, y2) = obj.start_m, obj.end_m
        a = math.atan2(y2 - y1, x2 - x1)
    else:
        a = math.radians(obj.yaw_deg)
    return np.array([math.cos(a), math.sin(a), 0.0])


def _stripes(points: np.ndarray, du: np.ndarray, dv: np.ndarray, axis: np.ndarray, period: float) -> np.ndarray:
    """Square wave (±1, bars half a period wide) along ``axis``, averaged over each pixel's
    footprint: with Q the wave's integral (a triangle wave), mean = (Q(s + f/2) − Q(s − f/2)) / f."""
    s = points @ axis
    f = np.abs(du @ axis) + np.abs(dv @ axis)

    def integral(x):
        fr = x / period - np.floor(x / period)
        return period * (0.5 - np.abs(fr - 0.5))

    sharp = np.where((s / period - np.floor(s / period)) < 0.5, 1.0, -1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        avg = (integral(s + f / 2) - integral(s - f / 2)) / f
    return np.where(f > 1e-9, avg, sharp)


def render_view(scene: Scene, width: int, height: int, t: float, intrinsics, offset_m: float,
                texture: _Texture, sky: str, albedo_seed: int,
                stripes: Mapping[int, float] | None = None) -> tuple[np.ndarray, object]:
    res = scene.cast(width, height, t, intrinsics=intrinsics, offset_m=offset_m)
    pts = np.where(np.isfinite(res.depth)[..., None], res.points, 0.0)
    du, dv = _footprint(pts, 1), _footprint(pts, 0)
    tex = texture(pts, du, dv)
    label = res.label.astype(np.int64)
    rng = np.random.default_rng(albedo_seed)
    n_lab = int(label.max()) + 3
    base = rng.uniform(70, 170, n_lab)
    base[LABEL_GROUND + 2] = 120.0
    base[LABEL_HOLE + 2] = 80.0
    contrast = rng.uniform(35, 55, n_lab)
    img = base[label + 2] + contrast[label + 2] * tex
    for lab, period in (stripes or {}).items():
        on = label == lab
        if np.any(on):
            bars = _stripes(pts[on], du[on], dv[on], _stripe_axis(scene.objects[lab - 1]), float(period))
            img[on] = base[lab + 2] + 60.0 * bars
    sky_px = label == LABEL_SKY
    if np.any(sky_px):
        fx, fy, cx, cy = intrinsics
        yy = (np.arange(height)[:, None] - cy) / fy
        grad = 200.0 - 25.0 * np.clip(yy, -1, 1) + 0 * np.arange(width)[None, :]
        if sky == "far":  # texture anchored to direction: a pattern at infinity (disparity 0)
            radius = 0.05 * fx                      # pattern on a sphere: 5 cm per pixel, any image size
            rays = scene.rays(width, height, intrinsics)
            rays = rays / np.linalg.norm(rays, axis=2, keepdims=True) * radius
            step = np.full_like(rays, radius / fx / math.sqrt(3))
            grad = grad + 30.0 * texture(rays, step, step)
        img = np.where(sky_px, grad, img)
    return img, res


def render_stereo(scene: Scene, width: int = 640, height: int = 480, t: float = 0.0, *,
                  baseline_m: float = 0.063, noise_sigma: float = 2.0, seed: int = 0,
                  sky: str = "blank", texture_seed: int = 1234, textured: bool = True,
                  stripes: Mapping[int, float] | None = None) -> StereoRender:
    """Render a stereo pair of ``scene`` at time ``t``; the focal length follows the scene camera's
    horizontal field of view (square pixels). ``noise_sigma`` is the sensor noise in grey levels;
    ``textured=False`` renders every surface flat (a blank wall: only noise to match).
    ``stripes`` maps an object label (1 = the scene's first object) to a bar period in metres:
    that object shows vertical bars (±60 grey levels) along its face instead of its texture."""
    if width < 16 or height < 16:
        raise ParameterError(f"render_stereo: image size {width}x{height} is too small (>= 16x16)")
    if sky not in ("blank", "far"):
        raise ParameterError(f"sky = {sky!r} is not allowed: must be 'blank' or 'far'")
    if not baseline_m > 0:
        raise ParameterError(f"baseline_m = {baseline_m} is not allowed: must be > 0")
    for lab, period in (stripes or {}).items():
        if not (isinstance(lab, int) and 1 <= lab <= len(scene.objects)):
            raise ParameterError(f"stripes: object {lab!r} is not allowed: must be 1..{len(scene.objects)}")
        if not period > 0:
            raise ParameterError(f"stripes: period {period!r} m is not allowed: must be > 0")
    f = (width / 2.0) / math.tan(math.radians(scene.camera.hfov_deg) / 2)
    cx, cy = width / 2.0, height / 2.0           # Scene.rays convention: pixel centres at +0.5
    intr = (f, f, cx, cy)
    tex = _Texture(texture_seed)
    if not textured:
        tex.amp = np.zeros_like(tex.amp)
    left_f, res = render_view(scene, width, height, t, intr, 0.0, tex, sky, texture_seed, stripes)
    right_f, _ = render_view(scene, width, height, t, intr, baseline_m, tex, sky, texture_seed, stripes)
    rng = np.random.default_rng(seed)
    noise = max(0.0, float(noise_sigma))
    left = np.clip(left_f + rng.normal(0, noise, left_f.shape) if noise else left_f, 0, 255)
    right = np.clip(right_f + rng.normal(0, noise, right_f.shape) if noise else right_f, 0, 255)
    z = res.depth.astype(np.float64)
    with np.errstate(divide="ignore"):
        disp = np.where(np.isfinite(z), f * baseline_m / z, 0.0)
    cal = short_calibration(f, baseline_m, (width, height), cx=cx - 0.5, cy=cy - 0.5, doffs=0.0,
                            source=f"synthetic {scene.name}")
    return StereoRender(left=np.rint(left).astype(np.uint8), right=np.rint(right).astype(np.uint8),
                        disparity=disp.astype(np.float32), depth=res.depth, label=res.label,
                        height_m=np.where(np.isfinite(res.depth), res.points[..., 2], np.nan).astype(np.float32),
                        calibration=cal)


def synthetic_calibration(scene: Scene, width: int = 640, height: int = 480, baseline_m: float = 0.063) -> Calibration:
    """The short-form calibration :func:`render_stereo` renders with."""
    f = (width / 2.0) / math.tan(math.radians(scene.camera.hfov_deg) / 2)
    return short_calibration(f, baseline_m, (width, height), cx=width / 2 - 0.5, cy=height / 2 - 0.5,
                             source=f"synthetic {scene.name}")
