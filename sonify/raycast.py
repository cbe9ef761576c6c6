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
    """``dl``: the rays already in the box frame (``d @ rot.T``), as a cache holds them. ``cx``,
    ``cy`` may be arrays (F, 1), one centre per frame: the depths come out (F, rays), each frame's
    row with the bits of its own scalar cast (the frame's origin is moved into the box frame
    exactly as a scalar cast moves it)."""
    rot = _box_rotation(yaw_deg)
    if np.ndim(cx):
        ol = np.stack([rot @ (o - np.array([x, y, 0.0])) for x, y in zip(np.ravel(cx), np.ravel(cy))])[:, None, :]
    else:
        ol = rot @ (o - np.array([cx, cy, 0.0]))
    if dl is None:
        dl = d @ rot.T
    near, far = _slab(ol, dl, np.array([-w / 2, -length / 2, z0]), np.array([w / 2, length / 2, z1]))
    return _first_hit(near, far)


def _hit_cylinder(o, d, cx, cy, r, z0, z1) -> np.ndarray:
    """``cx``, ``cy`` may be arrays (F, 1), one centre per frame: every step is elementwise, so each
    frame's row of the (F, rays) result has the bits of its own scalar cast."""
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
_BEHIND_M = 1e-6               # m: the margin of View._behind's analytic cull beyond the 5 cm one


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
            return self.keep(("hit", repr(shape)), lambda: self._hit([shape], self.blocks([shape])) or False) or None
        return self._hit([shape], self.blocks([shape]))

    def blocks_at(self, obj: Any, times: Sequence[float]) -> list[tuple[int, int, int, int] | None]:
        """Object ``obj``'s rectangle of rays at each of ``times`` (None: it meets no ray then), as
        :meth:`hit` culls it; times it is surely wholly behind the camera (:meth:`_behind`) are
        None without projecting it."""
        lo, hi = self.keep(("behind", obj), lambda: self._behind(obj))
        rest = [k for k, t in enumerate(times) if not lo < t < hi]
        if len(rest) == len(times):
            return self.blocks([_shape(obj, t) for t in times])
        out: list[tuple[int, int, int, int] | None] = [None] * len(times)
        if rest:
            for k, b in zip(rest, self.blocks([_shape(obj, times[k]) for k in rest])):
                out[k] = b
        return out

    def _behind(self, obj: Any) -> tuple[float, float]:
        """The open interval of times (s) in which every corner of a linearly moving ``obj``'s
        bounding box is more than :data:`_BEHIND_M` + 5 cm behind the camera: its camera-Z is
        linear in t, so the interval is a half-line, everything or nothing. :meth:`blocks` culls
        it there too (5 cm behind); the margin is far beyond rounding (1e-9 m at 4000 km)."""
        z0 = float(((_corners(_shape(obj, 0.0)) - self.origin) @ self.axes[2]).max())
        rate = obj.velocity_mps[0] * float(self.axes[2][0]) + obj.velocity_mps[1] * float(self.axes[2][1])  # m/s
        bound = -0.05 - _BEHIND_M - z0          # behind when rate * t < bound
        if rate == 0.0:
            return (-math.inf, math.inf) if bound > 0 else (0.0, 0.0)
        t1 = bound / rate
        return (t1, math.inf) if rate < 0 else (-math.inf, t1)

    def hits(self, obj: Any, times: Sequence[float], blocks: Sequence[tuple[int, int, int, int] | None]
             ) -> tuple[tuple[int, int, int, int], np.ndarray] | None:
        """A moving object over many frames at once, given its :meth:`blocks_at` there: (the
        rectangle covering them all, s (frames, its rays)), or None when it meets no frame.
        Outside a frame's own rectangle s is +inf, so each row is that frame's :meth:`hit`
        spread over the common rectangle, with the same bits."""
        return self._hit([_shape(obj, t) for t in times], list(blocks))

    def _hit(self, shapes: list, blocks: list) -> tuple[tuple[int, int, int, int], np.ndarray] | None:
        """The solids ``shapes`` (one object at one or more times: only the centre differs) on
        the rectangle covering their ``blocks``; s flat for one shape, (len(shapes), rays) for more."""
        met = [b for b in blocks if b is not None]
        if not met:
            return None
        r0, r1 = min(b[0] for b in met), max(b[1] for b in met)
        c0, c1 = min(b[2] for b in met), max(b[3] for b in met)
        block = r0, r1, c0, c1
        whole = (r1 - r0, c1 - c0) == (self.height, self.width)
        part = (lambda a: a) if whole else (
            lambda a: a.reshape(self.height, self.width, 3)[r0:r1, c0:c1].reshape(-1, 3))
        shape = shapes[0]
        many = len(shapes) > 1
        cx = np.array([sh[1] for sh in shapes])[:, None] if many else shape[1]
        cy = np.array([sh[2] for sh in shapes])[:, None] if many else shape[2]
        if shape[0] == "cylinder":
            s = _hit_cylinder(self.origin, part(self.d), cx, cy, *shape[3:])
        else:
            yaw = shape[7]
            dl = (self.keep(("frame", repr(yaw)), lambda: self.d @ _box_rotation(yaw).T)
                  if self.d.shape[0] <= _MAX_CACHED_RAYS else self.d @ _box_rotation(yaw).T)
            s = _hit_box(self.origin, None, cx, cy, *shape[3:], dl=part(dl))
        if many:   # +inf outside each frame's own rectangle (and on frames it cannot meet)
            rows, cols = np.arange(r0, r1)[:, None], np.arange(c0, c1)[None, :]
            own = np.stack([np.zeros((r1 - r0, c1 - c0), bool) if b is None else
                            (rows >= b[0]) & (rows < b[1]) & (cols >= b[2]) & (cols < b[3]) for b in blocks])
            s = np.where(own.reshape(len(shapes), -1), s, np.inf)
        return block, s

    def blocks(self, shapes: Sequence[tuple]) -> list[tuple[int, int, int, int] | None]:
        """The rectangle of rays (rows r0:r1, columns c0:c1) that may meet each solid of
        ``shapes`` (None: it meets none), for many frames at once."""
        corners = np.stack([_corners(sh) for sh in shapes]) if len(shapes) > 1 else _corners(shapes[0])[None]
        cam = (corners - self.origin) @ self.axes.T              # camera X, Y, Z of each corner, m (frames, 8, 3)
        z = cam[..., 2]
        behind = z.max(axis=1) < -0.05
        if behind.all():                                         # the common case of a mover gone by: cheap
            return [None] * len(shapes)
        whole = ~(z.min(axis=1) > 1e-3)
        out: list[tuple[int, int, int, int] | None] = [
            None if b else (0, self.height, 0, self.width) if w else () for b, w in zip(behind.tolist(), whole.tolist())]
        front = np.flatnonzero(~behind & ~whole)                 # every corner in front: project them
        if front.size:
            u, v = cam[front, :, 0] / z[front], cam[front, :, 1] / z[front]
            cols = _spans(self.xn, u.min(axis=1), u.max(axis=1))
            rows = _spans(self.yn, v.min(axis=1), v.max(axis=1))
            for k, r, c in zip(front, rows, cols):
                out[k] = None if r is None or c is None else r + c
        return out


def _corners(shape: tuple) -> np.ndarray:
    """The eight corners (8, 3) of the solid ``shape``'s bounding box (a box's widened by a hair), m."""
    if shape[0] == "cylinder":
        _, cx, cy, r, z0, z1 = shape
        return np.array([(x, y, z) for x in (cx - r, cx + r) for y in (cy - r, cy + r) for z in (z0, z1)])
    _, cx, cy, w, length, z0, z1, yaw = shape
    a = math.radians(yaw)
    c, s = math.cos(a), math.sin(a)
    hw, hl = w / 2 * (1 + 1e-9) + 1e-9, length / 2 * (1 + 1e-9) + 1e-9
    return np.array([(cx + c * lx - s * ly, cy + s * lx + c * ly, z)
                     for lx in (-hw, hw) for ly in (-hl, hl) for z in (z0, z1)])


def _spans(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> list[tuple[int, int] | None]:
    """Per frame, the index range of the (evenly spaced, increasing) image coordinates ``x``
    within [lo, hi] widened by two pixels, or None when none is (NaN bounds: none)."""
    step = abs(float(x[1] - x[0])) if x.size > 1 else math.inf
    inside = (x[None, :] >= (lo - 2 * step)[:, None]) & (x[None, :] <= (hi + 2 * step)[:, None])
    first, last = np.argmax(inside, axis=1), x.size - 1 - np.argmax(inside[:, ::-1], axis=1)
    return [(int(f), int(e) + 1) if any_ else None for f, e, any_ in zip(first, last, inside.any(axis=1))]
