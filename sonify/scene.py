"""A small scene model that yields the exact DepthGrid by geometry: the tests' ground truth.

World frame, metres: x to the right, y straight ahead, z up; the ground is the plane z = 0 and the
camera stands at (0, 0, height_m), looking along +y, pitched down by ``pitch_deg`` and rolled by
``roll_deg`` (positive = clockwise as the wearer sees it). Camera frame as in OpenCV: X right,
Y down, Z forward; depth = Z, the distance a stereo camera measures.

Objects: ``box`` (an upright box, optionally yawed), ``pole`` (a vertical cylinder), ``wall`` (a
thick segment between two ground points), ``person`` (a 0.5 m wide, 1.75 m tall cylinder). Any
object may move linearly (``velocity_mps`` = [vx, vy]). ``hole`` entries cut rectangular pits into
the ground (a negative obstacle: a kerb down, a trench).

:meth:`Scene.grid` returns what a perfect front end would: ground removed as safe (+inf), every
obstacle the nearest depth in its cell, holes finite and flagged in ``masks["hole"]``, points
lower than ``min_height_m`` above the ground ignored (LeChal counts only obstacles > 15 cm), the
camera pose, and the exact ground evidence of :mod:`sonify.grid` (``masks["ground"]``,
``masks["sky"]``, ``masks["blind"]`` (never: a perfect sensor), ``columns["ground_clear_m"]``).
:meth:`Scene.cast` gives per-pixel depth, labels and world points for the synthetic stereo renderer.

A leaf module: imports only the other leaves (grid, params, errors).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from sonify.errors import ParameterError
from sonify.grid import GROUND_FRACTION, DepthGrid, ground_clear, sky_mask
from sonify.params import build, param, read_toml

LABEL_SKY = -1
LABEL_GROUND = 0
LABEL_HOLE = -2


@dataclass(frozen=True)
class Camera:
    """Mounting and optics: height above ground (m), pitch down and roll (deg), field of view."""

    height_m: float = param(1.2, gt=0, max=5, doc="camera height above the ground")
    pitch_deg: float = param(10.0, min=-45, max=80, doc="downward tilt of the optical axis")
    roll_deg: float = param(0.0, min=-45, max=45, doc="roll, positive = clockwise as the wearer sees it")
    hfov_deg: float = param(60.0, gt=1, lt=170)
    vfov_deg: float = param(45.0, gt=1, lt=170)
    max_range_m: float = param(8.0, gt=0, max=100, doc="free beyond this depth")

    def axes(self) -> np.ndarray:
        """Rows: the camera's X (right), Y (down), Z (forward) axes in world coordinates."""
        p, r = math.radians(self.pitch_deg), math.radians(self.roll_deg)
        fwd = np.array([0.0, math.cos(p), -math.sin(p)])
        down = np.array([0.0, -math.sin(p), -math.cos(p)])
        right = np.array([1.0, 0.0, 0.0])
        x = math.cos(r) * right + math.sin(r) * down
        y = -math.sin(r) * right + math.cos(r) * down
        return np.stack([x, y, fwd])


@dataclass(frozen=True)
class SceneObject:
    """One obstacle. Which fields matter depends on ``kind``; positions are at t = 0."""

    kind: str = param("box", choices=("box", "pole", "wall", "person"))
    name: str = param("")
    x_m: float = param(0.0, min=-1000, max=1000, doc="centre, to the right")
    y_m: float = param(3.0, min=-1000, max=1000, doc="centre, ahead")
    width_m: float = param(0.5, gt=0, max=100, doc="box: size along x before yaw")
    length_m: float = param(0.5, gt=0, max=100, doc="box: size along y before yaw")
    height_m: float = param(1.0, gt=0, max=100)
    base_m: float = param(0.0, min=0, max=100, doc="height of the lower face above ground (overhangs)")
    yaw_deg: float = param(0.0, min=-360, max=360)
    radius_m: float = param(0.1, gt=0, max=50, doc="pole radius")
    start_m: tuple[float, ...] = param((0.0, 0.0), length=2, min=-1000, max=1000, doc="wall start [x, y]")
    end_m: tuple[float, ...] = param((0.0, 0.0), length=2, min=-1000, max=1000, doc="wall end [x, y]")
    thickness_m: float = param(0.2, gt=0, max=10, doc="wall thickness")
    velocity_mps: tuple[float, ...] = param((0.0, 0.0), length=2, min=-50, max=50, doc="[vx, vy]")

    def validate(self) -> None:
        if self.kind == "wall" and self.start_m == self.end_m:
            raise ParameterError("a wall needs start_m and end_m at different points")


@dataclass(frozen=True)
class Hole:
    """A rectangular pit in the ground, centred at (x_m, y_m), ``depth_m`` deep."""

    x_m: float = param(0.0, min=-1000, max=1000)
    y_m: float = param(3.0, min=-1000, max=1000)
    width_m: float = param(1.0, gt=0, max=100)
    length_m: float = param(0.5, gt=0, max=100)
    depth_m: float = param(0.3, gt=0, max=100)


@dataclass(frozen=True)
class CastResult:
    """Per-pixel ray cast: depth Z (m, +inf where nothing is hit), labels, world hit points.

    Labels: -1 sky, 0 ground, -2 hole (pit floor or walls), 1..N the scene's objects in order.
    """

    depth: np.ndarray
    label: np.ndarray
    points: np.ndarray


@dataclass(frozen=True)
class Scene:
    camera: Camera = field(default_factory=Camera)
    objects: tuple[SceneObject, ...] = ()
    holes: tuple[Hole, ...] = ()
    ground: bool = True
    name: str = "scene"
    duration_s: float = 5.0

    # --- construction ---------------------------------------------------------------------------
    @staticmethod
    def from_table(table: Mapping[str, Any], where: str = "scene") -> "Scene":
        allowed = {"scene", "camera", "ground", "object", "hole"}
        unknown = sorted(set(table) - allowed)
        if unknown:
            raise ParameterError(f"{where}: unknown table {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}")
        head = dict(table.get("scene", {}))
        name = head.pop("name", "scene")
        duration = head.pop("duration_s", 5.0)
        if head:
            raise ParameterError(f"{where} [scene]: unknown key {sorted(head)[0]!r}; allowed keys: duration_s, name")
        if not isinstance(name, str):
            raise ParameterError(f"{where} [scene]: name = {name!r} is not allowed: must be a string")
        if isinstance(duration, bool) or not isinstance(duration, (int, float)) or not 0 < duration <= 3600:
            raise ParameterError(f"{where} [scene]: duration_s = {duration!r} is not allowed: must be > 0 and <= 3600")
        ground = dict(table.get("ground", {}))
        present = ground.pop("present", True)
        if ground or not isinstance(present, bool):
            raise ParameterError(f"{where} [ground]: only 'present = true/false' is allowed")
        for key in ("scene", "camera", "ground"):  # e.g. camera = 5 instead of a [camera] table
            if not isinstance(table.get(key, {}), Mapping):
                raise ParameterError(f"{where}: '{key}' must be a table ([{key}]), not {type(table[key]).__name__}")
        for key in ("object", "hole"):
            if not isinstance(table.get(key, []), list) or not all(isinstance(o, Mapping) for o in table.get(key, [])):
                raise ParameterError(f"{where}: '{key}' must be an array of tables ([[{key}]])")
        camera = build(Camera, table.get("camera", {}), f"{where} [camera]")
        objects = tuple(build(SceneObject, o, f"{where} [[object]] #{i + 1}")
                        for i, o in enumerate(table.get("object", [])))
        holes = tuple(build(Hole, h, f"{where} [[hole]] #{i + 1}") for i, h in enumerate(table.get("hole", [])))
        return Scene(camera=camera, objects=objects, holes=holes, ground=present, name=name,
                     duration_s=float(duration))

    @staticmethod
    def load(path: str | Path) -> "Scene":
        """Read a scene file (TOML); errors name the file, the table and the key."""
        return Scene.from_table(read_toml(path), where=str(path))

    # --- ray casting ------------------------------------------------------------------------------
    def rays(self, width: int, height: int, intrinsics: Sequence[float] | None = None) -> np.ndarray:
        """World directions (height, width, 3) scaled so that each ray's camera-Z component is 1.

        ``intrinsics`` = (fx, fy, cx, cy) in pixels; by default from the camera's fov, centred.
        """
        if intrinsics is None:
            fx = (width / 2.0) / math.tan(math.radians(self.camera.hfov_deg) / 2)
            fy = (height / 2.0) / math.tan(math.radians(self.camera.vfov_deg) / 2)
            cx, cy = width / 2.0, height / 2.0
        else:
            fx, fy, cx, cy = (float(v) for v in intrinsics)
        xn = (np.arange(width) + 0.5 - cx) / fx
        yn = (np.arange(height) + 0.5 - cy) / fy
        ax = self.camera.axes()
        return (xn[None, :, None] * ax[0] + yn[:, None, None] * ax[1] + ax[2]).astype(np.float64)

    def cast(self, width: int, height: int, t: float = 0.0, *, intrinsics: Sequence[float] | None = None,
             offset_m: float = 0.0) -> CastResult:
        """Cast one ray per pixel at time ``t``; ``offset_m`` moves the camera along its X axis
        (the right camera of a stereo rig sits at +baseline)."""
        d = self.rays(width, height, intrinsics).reshape(-1, 3)
        origin = np.array([0.0, 0.0, self.camera.height_m]) + offset_m * self.camera.axes()[0]
        n = d.shape[0]
        best = np.full(n, np.inf)
        label = np.full(n, LABEL_SKY, dtype=np.int16)
        if self.ground:
            s = _hit_ground(origin, d, self.holes)
            take = s < best
            best[take], label[take] = s[take], LABEL_GROUND
            for hole in self.holes:
                s = _hit_hole(origin, d, hole)
                take = s < best + 1e-9
                take &= np.isfinite(s)
                best[take], label[take] = s[take], LABEL_HOLE
        for i, obj in enumerate(self.objects):
            s = _hit_object(origin, d, obj, t)
            take = s < best
            best[take], label[take] = s[take], i + 1
        points = origin + d * np.where(np.isfinite(best), best, 0.0)[:, None]
        return CastResult(depth=best.reshape(height, width).astype(np.float32),
                          label=label.reshape(height, width),
                          points=points.reshape(height, width, 3))

    def grid(self, rows: int, cols: int, t: float = 0.0, *, supersample: int = 6,
             min_height_m: float = 0.0) -> DepthGrid:
        """The exact DepthGrid at time ``t``: ground safe, obstacles nearest per cell, holes flagged.

        Each cell is sampled by ``supersample``² rays; points of objects lower than
        ``min_height_m`` above the ground count as ground (safe).
        """
        if rows < 1 or cols < 1 or supersample < 1:
            raise ParameterError(f"Scene.grid: rows, cols and supersample must be >= 1, got {rows}, {cols}, {supersample}")
        res = self.cast(cols * supersample, rows * supersample, t)
        z = res.depth.astype(np.float64)
        far = z > self.camera.max_range_m
        obstacle = (res.label > 0) & (res.points[..., 2] >= min_height_m) & ~far
        hole = (res.label == LABEL_HOLE) & ~far
        hazard = np.where(obstacle | hole, z, np.inf)
        cells = hazard.reshape(rows, supersample, cols, supersample).min(axis=(1, 3))
        hole_cells = hole.reshape(rows, supersample, cols, supersample).any(axis=(1, 3))
        cam = self.camera
        base = DepthGrid(distance=cells.astype(np.float32), confidence=np.ones((rows, cols), np.float32),
                         hfov_deg=cam.hfov_deg, vfov_deg=cam.vfov_deg, t=t, max_range_m=cam.max_range_m,
                         camera_height_m=cam.height_m, camera_pitch_deg=cam.pitch_deg, camera_roll_deg=cam.roll_deg)
        masks, columns = self._evidence(res, obstacle | hole, far, rows, cols, supersample)
        masks["hole"] = hole_cells
        masks["sky"] = sky_mask(base.distance, base.ground_depth_m(), columns["ground_clear_m"], cam.max_range_m)
        return base.replace(masks=masks, columns=columns)

    def _evidence(self, res: CastResult, hazard: np.ndarray, far: np.ndarray, rows: int, cols: int,
                  ss: int) -> tuple[dict, dict]:
        """The exact ground evidence (see :mod:`sonify.grid`): ``masks["ground"]`` (ground rays
        within range, and object points too low to count), ``masks["blind"]`` (none: a perfect
        sensor sees everything), ``columns["ground_clear_m"]`` (the walk up each column over the
        supersampled ray rows, the ground depth of each row at the column centre)."""
        ground = ~hazard & ~far & (res.label >= LABEL_GROUND)
        frac = ground.reshape(rows, ss, cols, ss).mean(axis=(1, 3))
        rays = self.rays(cols * ss, rows * ss)
        k = rays[..., 2]                                    # height change per metre of depth along each ray
        with np.errstate(divide="ignore"):
            ray_ground = np.where(k < 0, -self.camera.height_m / k, np.inf)
        beyond = far & (ray_ground > self.camera.max_range_m)
        row_k = k.reshape(rows * ss, cols, ss).mean(axis=2)   # linear in x: the column centre's value
        with np.errstate(divide="ignore"):
            row_depth = np.where(row_k < 0, -self.camera.height_m / row_k, np.inf)
        per_row = lambda m: m.reshape(rows * ss, cols, ss).mean(axis=2)   # noqa: E731
        clear = ground_clear(per_row(ground), per_row(hazard), per_row(beyond), row_depth, self.camera.max_range_m)
        return ({"ground": frac >= GROUND_FRACTION, "blind": np.zeros((rows, cols), bool)},
                {"ground_clear_m": clear})

    def at(self, obj: SceneObject, t: float) -> tuple[float, float]:
        """Where object ``obj``'s centre is at time ``t`` (x, y), metres."""
        return obj.x_m + obj.velocity_mps[0] * t, obj.y_m + obj.velocity_mps[1] * t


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


def _hit_ground(o: np.ndarray, d: np.ndarray, holes: Sequence[Hole]) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(d[:, 2] < 0, -o[2] / d[:, 2], np.inf)
    p = o + d * np.where(np.isfinite(s), s, 0.0)[:, None]
    for h in holes:
        inside = (np.abs(p[:, 0] - h.x_m) < h.width_m / 2) & (np.abs(p[:, 1] - h.y_m) < h.length_m / 2)
        s = np.where(inside, np.inf, s)
    return s


def _hit_hole(o: np.ndarray, d: np.ndarray, h: Hole) -> np.ndarray:
    """Rays that enter the pit through its opening end on its floor or walls (the exit of the box)."""
    lo = np.array([h.x_m - h.width_m / 2, h.y_m - h.length_m / 2, -h.depth_m])
    hi = np.array([h.x_m + h.width_m / 2, h.y_m + h.length_m / 2, 0.0])
    with np.errstate(divide="ignore", invalid="ignore"):
        s0 = np.where(d[:, 2] < 0, -o[2] / d[:, 2], np.inf)
    p = o + d * np.where(np.isfinite(s0), s0, 0.0)[:, None]
    enters = np.isfinite(s0) & (np.abs(p[:, 0] - h.x_m) < h.width_m / 2) & (np.abs(p[:, 1] - h.y_m) < h.length_m / 2)
    near, far = _slab(o, d, lo, hi)
    return np.where(enters & (far >= s0), far, np.inf)


def _hit_object(o: np.ndarray, d: np.ndarray, obj: SceneObject, t: float) -> np.ndarray:
    cx = obj.x_m + obj.velocity_mps[0] * t
    cy = obj.y_m + obj.velocity_mps[1] * t
    if obj.kind in ("pole", "person"):
        r = obj.radius_m if obj.kind == "pole" else 0.25
        height = obj.height_m if obj.kind == "pole" else 1.75
        return _hit_cylinder(o, d, cx, cy, r, obj.base_m, obj.base_m + height)
    if obj.kind == "wall":
        (x1, y1), (x2, y2) = obj.start_m, obj.end_m
        dx, dy = obj.velocity_mps[0] * t, obj.velocity_mps[1] * t
        cx, cy = (x1 + x2) / 2 + dx, (y1 + y2) / 2 + dy
        length = math.hypot(x2 - x1, y2 - y1)
        yaw = math.degrees(math.atan2(y2 - y1, x2 - x1))
        return _hit_box(o, d, cx, cy, length, obj.thickness_m, obj.base_m, obj.base_m + obj.height_m, yaw)
    return _hit_box(o, d, cx, cy, obj.width_m, obj.length_m, obj.base_m, obj.base_m + obj.height_m, obj.yaw_deg)


def _hit_box(o, d, cx, cy, w, length, z0, z1, yaw_deg) -> np.ndarray:
    a = math.radians(yaw_deg)
    c, s = math.cos(a), math.sin(a)
    rot = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # world -> box frame
    ol = rot @ (o - np.array([cx, cy, 0.0]))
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
