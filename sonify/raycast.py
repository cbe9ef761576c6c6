"""Ray casting for :mod:`sonify.scene`: the intersection kernels (vectorised over rays; each
returns the depth s along the ray, metres for rays whose camera-Z component is 1, +inf for a
miss) and :class:`View`, what one camera's casts share from frame to frame.

Why a view: a scene render casts every frame with the same rays, the same ground and holes and
mostly the same objects; only the moving objects change. Keeping the rays, the ground's hits and
the still objects' hits, and casting each object only on the rays its bounding box can reach,
makes a frame cost what its moving objects cost, with the same bits as casting everything.

A leaf: imports only numpy and the standard library (the scene and its objects are duck-typed).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

LABEL_SKY = -1
LABEL_GROUND = 0
LABEL_HOLE = -2


# --- intersection kernels (vectorised over rays; each returns the depth s, +inf for a miss) ----------

def _slab(o: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit parameters of rays o + s·d through the axis-aligned box [lo, hi]."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1 = (lo - o) * inv
        t2 = (hi - o) * inv
    t1 = np.where(np.isnan(t1), -np.inf, t1)
    t2 = np.where(np.isnan(t2), np.inf, t2)
    near = np.minimum(t1, t2).max(axis=-1)
    far = np.maximum(t1, t2).min(axis=-1)
    return near, far


def _first_hit(near: np.ndarray, far: np.ndarray) -> np.ndarray:
    hit = (near <= far) & (far > 1e-9)
    return np.where(hit, np.where(near > 1e-9, near, far), np.inf)


def _hit_ground(o: np.ndarray, d: np.ndarray, holes: Sequence[Any]) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(d[:, 2] < 0, -o[2] / d[:, 2], np.inf)
    p = o + d * np.where(np.isfinite(s), s, 0.0)[:, None]
    for h in holes:
        inside = (np.abs(p[:, 0] - h.x_m) < h.width_m / 2) & (np.abs(p[:, 1] - h.y_m) < h.length_m / 2)
        s = np.where(inside, np.inf, s)
    return s


def _hit_hole(o: np.ndarray, d: np.ndarray, h: Any) -> np.ndarray:
    """Rays that enter the pit through its opening end on its floor or walls (the exit of the box)."""
    lo = np.array([h.x_m - h.width_m / 2, h.y_m - h.length_m / 2, -h.depth_m])
    hi = np.array([h.x_m + h.width_m / 2, h.y_m + h.length_m / 2, 0.0])
    with np.errstate(divide="ignore", invalid="ignore"):
        s0 = np.where(d[:, 2] < 0, -o[2] / d[:, 2], np.inf)
    p = o + d * np.where(np.isfinite(s0), s0, 0.0)[:, None]
    enters = np.isfinite(s0) & (np.abs(p[:, 0] - h.x_m) < h.width_m / 2) & (np.abs(p[:, 1] - h.y_m) < h.length_m / 2)
    near, far = _slab(o, d, lo, hi)
    return np.where(enters & (far >= s0), far, np.inf)


def _shape(obj: Any, t: float) -> tuple:
    """The solid ``obj`` is at time ``t``: ("cylinder", cx, cy, r, z0, z1) or ("box", cx, cy,
    size along its x, size along its y, z0, z1, yaw_deg); metres and degrees, world frame."""
    cx = obj.x_m + obj.velocity_mps[0] * t
    cy = obj.y_m + obj.velocity_mps[1] * t
    if obj.kind in ("pole", "person"):
        r = obj.radius_m if obj.kind == "pole" else 0.25
        height = obj.height_m if obj.kind == "pole" else 1.75
        return ("cylinder", cx, cy, r, obj.base_m, obj.base_m + height)
    if obj.kind == "wall":
        (x1, y1), (x2, y2) = obj.start_m, obj.end_m
        dx, dy = obj.velocity_mps[0] * t, obj.velocity_mps[1] * t
        cx, cy = (x1 + x2) / 2 + dx, (y1 + y2) / 2 + dy
        length = math.hypot(x2 - x1, y2 - y1)
        yaw = math.degrees(math.atan2(y2 - y1, x2 - x1))
        return ("box", cx, cy, length, obj.thickness_m, obj.base_m, obj.base_m + obj.height_m, yaw)
    return ("box", cx, cy, obj.width_m, obj.length_m, obj.base_m, obj.base_m + obj.height_m, obj.yaw_deg)


def _hit_object(o: np.ndarray, d: np.ndarray, obj: Any, t: float) -> np.ndarray:
    shape = _shape(obj, t)
    if shape[0] == "cylinder":
        return _hit_cylinder(o, d, *shape[1:])
    return _hit_box(o, d, *shape[1:])


def _box_rotation(yaw_deg: float) -> np.ndarray:
    """World -> box frame rotation about z (3x3)."""
    a = math.radians(yaw_deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def _hit_box(o, d, cx, cy, w, length, z0, z1, yaw_deg, dl: np.ndarray | None = None) -> np.ndarray:
    """``dl``: the rays already in the box frame (``d @ rot.T``), as a cache holds them."""
    rot = _box_rotation(yaw_deg)
    ol = rot @ (o - np.array([cx, cy, 0.0]))
    if dl is None:
        dl = d @ rot.T
    near, far = _slab(ol, dl, np.array([-w / 2, -length / 2, z0]), np.array([w / 2, length / 2, z1]))
    return _first_hit(near, far)


def _hit_cylinder(o, d, cx, cy, r, z0, z1) -> np.ndarray:
    ox, oy = o[0] - cx, o[1] - cy
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = 2 * (ox * d[:, 0] + oy * d[:, 1])
    c = ox * ox + oy * oy - r * r
    disc = b * b - 4 * a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        sq = np.sqrt(np.maximum(disc, 0))
        s_side = np.where((disc >= 0) & (a > 0), (-b - sq) / (2 * a), np.inf)
    z = o[2] + d[:, 2] * np.where(np.isfinite(s_side), s_side, 0)
    s_side = np.where((s_side > 1e-9) & (z >= z0) & (z <= z1), s_side, np.inf)
    out = s_side
    for zc in (z0, z1):  # caps: visible from above (top) or below (an overhang's underside)
        with np.errstate(invalid="ignore", divide="ignore"):
            s_cap = np.where(d[:, 2] != 0, (zc - o[2]) / d[:, 2], np.inf)
        px = ox + d[:, 0] * np.where(np.isfinite(s_cap), s_cap, 0)
        py = oy + d[:, 1] * np.where(np.isfinite(s_cap), s_cap, 0)
        s_cap = np.where((s_cap > 1e-9) & (px * px + py * py <= r * r), s_cap, np.inf)
        out = np.minimum(out, s_cap)
    return out


# --- per-view tables (what a frame's cast shares with the frames before it) ------------------------
_VIEWS: dict = {}
_MAX_VIEWS = 8                 # views kept: the few one render or test uses
_MAX_CACHED_RAYS = 1 << 16     # larger views (a stereo image) are rebuilt per cast: a kept box frame is 24 bytes a ray
_MAX_KEPT = 32                 # static object hits and box frames kept per view


def view(scene: Any, width: int, height: int, intrinsics: Sequence[float] | None, offset_m: float) -> "View":
    """The view of ``scene``'s camera (cached by the exact values: ``repr`` tells -0.0 from 0.0)."""
    key = (repr(scene.camera), width, height, None if intrinsics is None else repr(tuple(float(v) for v in intrinsics)),
           repr(float(offset_m)))
    view = _VIEWS.get(key)
    if view is None:
        view = View(scene, width, height, intrinsics, offset_m)
        if width * height <= _MAX_CACHED_RAYS:
            if len(_VIEWS) >= _MAX_VIEWS:
                _VIEWS.pop(next(iter(_VIEWS)))
            _VIEWS[key] = view
    return view


class View:
    """One camera's rays (``d``, flat (n, 3), camera-Z component 1) and ``origin`` (m), with what
    never changes between frames: the ground and holes' hits, the hits of objects that do not
    move, the rays in a box's frame, the evidence's ground depths.

    Culling: a ray that meets an object meets its bounding box, whose projection lies within the
    image rectangle of its eight corners' projections when all are in front of the camera; an
    object is cast only on that rectangle of rays widened by two pixels (far more than any
    rounding), every ray when a corner is not 1 mm in front, and not at all when every corner is
    5 cm or more behind the camera. Every kernel is elementwise
    per ray (the box frame's matrix product is taken over all rays and sliced), so a ray's depth
    has the same bits as when all rays are cast."""

    def __init__(self, scene: Any, width: int, height: int, intrinsics: Sequence[float] | None,
                 offset_m: float) -> None:
        self.width, self.height = width, height
        self.axes = scene.camera.axes()
        self.d = scene.rays(width, height, intrinsics).reshape(-1, 3)
        self.d.setflags(write=False)
        self.origin = np.array([0.0, 0.0, scene.camera.height_m]) + offset_m * self.axes[0]
        self.xn, self.yn = scene._tangents(width, height, intrinsics)
        self.kept: dict = {}

    def keep(self, key: Any, make) -> Any:
        """``make()``, made once per ``key`` for this view (a few dozen kept)."""
        v = self.kept.get(key)
        if v is None:
            if len(self.kept) >= _MAX_KEPT:
                self.kept.pop(next(iter(self.kept)))
            v = self.kept[key] = make()
        return v

    def ground(self, scene: Any) -> tuple[np.ndarray, np.ndarray]:
        """(depth, label) per ray of the ground and the holes alone (read-only)."""
        def make():
            n, o, d = self.d.shape[0], self.origin, self.d
            best = np.full(n, np.inf)
            label = np.full(n, LABEL_SKY, dtype=np.int16)
            if scene.ground:
                s = _hit_ground(o, d, scene.holes)
                take = s < best
                best[take], label[take] = s[take], LABEL_GROUND
                for hole in scene.holes:
                    s = _hit_hole(o, d, hole)
                    take = s < best + 1e-9
                    take &= np.isfinite(s)
                    best[take], label[take] = s[take], LABEL_HOLE
            best.setflags(write=False)
            label.setflags(write=False)
            return best, label
        return self.keep(("ground", scene.ground, repr(scene.holes)), make)

    def hit(self, i: int, obj: Any, t: float) -> tuple[tuple[int, int, int, int], np.ndarray] | None:
        """Object ``obj``'s depth s on its rectangle of rays ((r0, r1, c0, c1), flat s), or None
        when it can meet no ray. Kept for objects that do not move."""
        shape = _shape(obj, t)
        if obj.velocity_mps == (0.0, 0.0):
            return self.keep(("hit", repr(shape)), lambda: self._hit(shape) or False) or None
        return self._hit(shape)

    def _hit(self, shape: tuple) -> tuple[tuple[int, int, int, int], np.ndarray] | None:
        block = self._block(shape)
        if block is None:
            return None
        r0, r1, c0, c1 = block
        whole = (r1 - r0, c1 - c0) == (self.height, self.width)
        part = (lambda a: a) if whole else (
            lambda a: a.reshape(self.height, self.width, 3)[r0:r1, c0:c1].reshape(-1, 3))
        if shape[0] == "cylinder":
            return block, _hit_cylinder(self.origin, part(self.d), *shape[1:])
        yaw = shape[7]
        dl = (self.keep(("frame", repr(yaw)), lambda: self.d @ _box_rotation(yaw).T)
              if self.d.shape[0] <= _MAX_CACHED_RAYS else self.d @ _box_rotation(yaw).T)
        return block, _hit_box(self.origin, None, *shape[1:], dl=part(dl))

    def _block(self, shape: tuple) -> tuple[int, int, int, int] | None:
        """The rectangle of rays (rows r0:r1, columns c0:c1) that may meet the solid ``shape``."""
        if shape[0] == "cylinder":
            _, cx, cy, r, z0, z1 = shape
            xs, ys = np.array([cx - r, cx + r]), np.array([cy - r, cy + r])
            corners = np.array([(x, y, z) for x in xs for y in ys for z in (z0, z1)])
        else:
            _, cx, cy, w, length, z0, z1, yaw = shape
            a = math.radians(yaw)
            c, s = math.cos(a), math.sin(a)
            hw, hl = w / 2 * (1 + 1e-9) + 1e-9, length / 2 * (1 + 1e-9) + 1e-9
            corners = np.array([(cx + c * lx - s * ly, cy + s * lx + c * ly, z)
                                for lx in (-hw, hw) for ly in (-hl, hl) for z in (z0, z1)])
        cam = (corners - self.origin) @ self.axes.T              # camera X, Y, Z of each corner, m
        if np.all(cam[:, 2] < -0.05):
            return None
        if not np.all(cam[:, 2] > 1e-3):
            return 0, self.height, 0, self.width
        u, v = cam[:, 0] / cam[:, 2], cam[:, 1] / cam[:, 2]
        cols = _span(self.xn, u.min(), u.max())
        rows = _span(self.yn, v.min(), v.max())
        if cols is None or rows is None:
            return None
        return rows + cols


def _span(x: np.ndarray, lo: float, hi: float) -> tuple[int, int] | None:
    """The index range of the (evenly spaced) image coordinates ``x`` within [lo, hi] widened by
    two pixels, or None when none is."""
    step = abs(float(x[1] - x[0])) if x.size > 1 else math.inf
    inside = np.flatnonzero((x >= lo - 2 * step) & (x <= hi + 2 * step))
    return (int(inside[0]), int(inside[-1]) + 1) if inside.size else None
