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

A leaf module: imports only the other leaves (grid, params, errors, raycast).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from sonify.errors import ParameterError
from sonify.grid import GROUND_FRACTION, DepthGrid, cell_corner_k, ground_clear, ground_depth, sky_mask
from sonify.params import build, param, read_toml
from sonify.raycast import LABEL_GROUND, LABEL_HOLE, LABEL_SKY, View, view as view_of  # noqa: F401 (labels re-exported)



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
        xn, yn = self._tangents(width, height, intrinsics)
        ax = self.camera.axes()
        return (xn[None, :, None] * ax[0] + yn[:, None, None] * ax[1] + ax[2]).astype(np.float64)

    def _tangents(self, width: int, height: int, intrinsics: Sequence[float] | None) -> tuple[np.ndarray, np.ndarray]:
        """Each pixel column's and row's image coordinate (camera X/Z and Y/Z of its centre ray)."""
        if intrinsics is None:
            fx = (width / 2.0) / math.tan(math.radians(self.camera.hfov_deg) / 2)
            fy = (height / 2.0) / math.tan(math.radians(self.camera.vfov_deg) / 2)
            cx, cy = width / 2.0, height / 2.0
        else:
            fx, fy, cx, cy = (float(v) for v in intrinsics)
        return (np.arange(width) + 0.5 - cx) / fx, (np.arange(height) + 0.5 - cy) / fy

    def cast(self, width: int, height: int, t: float = 0.0, *, intrinsics: Sequence[float] | None = None,
             offset_m: float = 0.0) -> CastResult:
        """Cast one ray per pixel at time ``t``; ``offset_m`` moves the camera along its X axis
        (the right camera of a stereo rig sits at +baseline)."""
        best, label, view = self._cast(width, height, t, intrinsics, offset_m)
        points = view.origin + view.d * np.where(np.isfinite(best), best, 0.0)[:, None]
        return CastResult(depth=best.reshape(height, width).astype(np.float32),
                          label=label.reshape(height, width),
                          points=points.reshape(height, width, 3))

    def _cast(self, width: int, height: int, t: float, intrinsics: Sequence[float] | None,
              offset_m: float) -> tuple[np.ndarray, np.ndarray, "View"]:
        """(depth s per ray (flat, float64, m along the ray, +inf = nothing), label per ray, the
        view). The ground and the holes never move, so their hits are the view's (cached); each
        object is cast only on the rectangle of rays its bounding box projects into (the same
        arithmetic ray by ray as over all rays, so the same bits; see :class:`_View`)."""
        view = view_of(self, width, height, intrinsics, offset_m)
        best, label = view.ground(self)
        best, label = best.copy(), label.copy()
        b2, l2 = best.reshape(height, width), label.reshape(height, width)
        for i, obj in enumerate(self.objects):
            hit = view.hit(i, obj, t)
            if hit is None:
                continue
            (r0, r1, c0, c1), s = hit
            bb, lb = b2[r0:r1, c0:c1], l2[r0:r1, c0:c1]
            s = s.reshape(bb.shape)
            take = s < bb
            bb[take], lb[take] = s[take], i + 1
        return best, label, view

    def grid(self, rows: int, cols: int, t: float = 0.0, *, supersample: int = 6,
             min_height_m: float = 0.0) -> DepthGrid:
        """The exact DepthGrid at time ``t``: ground safe, obstacles nearest per cell, holes flagged.

        Each cell is sampled by ``supersample``² rays; points of objects lower than
        ``min_height_m`` above the ground count as ground (safe). One frame of :meth:`grids`.
        """
        return self.grids(rows, cols, (t,), supersample=supersample, min_height_m=min_height_m)[0]

    def grids(self, rows: int, cols: int, times: Sequence[float], *, supersample: int = 6,
              min_height_m: float = 0.0) -> list[DepthGrid]:
        """:meth:`grid` at each of ``times`` (s), cast and reduced for all of them at once (a render
        hands over a chunk of frames): each grid has the bits :meth:`grid` gives at its time.

        Frames where no moving object can meet a ray are the still scene's frame, gridded once
        per view and re-timed; the others are cast together (every kernel is elementwise per ray
        and frame) and reduced together, a leading frame axis on every array."""
        if rows < 1 or cols < 1 or supersample < 1:
            raise ParameterError(f"Scene.grid: rows, cols and supersample must be >= 1, got {rows}, {cols}, {supersample}")
        ss, times = supersample, [float(t) for t in times]
        if not times:
            return []
        view = view_of(self, cols * ss, rows * ss, None, 0.0)
        movers = [(i, o, view.blocks_at(o, times)) for i, o in enumerate(self.objects) if o.velocity_mps != (0.0, 0.0)]
        lit = [k for k in range(len(times)) if any(blocks[k] is not None for _, _, blocks in movers)]
        out: list[DepthGrid] = []
        if len(lit) < len(times):   # no moving object meets a ray: the still scene's frame, gridded once per view
            still = view.keep(("still", self, rows, cols, ss, repr(float(min_height_m))),
                              lambda: self._grids(view, rows, cols, ss, [0.0], min_height_m, {})[0])
            out = [still.at_time(t) for t in times]
        if lit:   # the frames a mover may meet, cast together
            at = [times[k] for k in lit]
            hits = {i: view.hits(o, at, [blocks[k] for k in lit]) for i, o, blocks in movers}
            cast = self._grids(view, rows, cols, ss, at, min_height_m, hits)
            if not out:
                return cast
            for k, g in zip(lit, cast):
                out[k] = g
        return out

    def _cast_many(self, view: View, frames: int, hits: Mapping[int, Any]) -> tuple[np.ndarray, np.ndarray]:
        """(depth s, label) per frame and ray ((frames, rays)) on ``view``: the ground and holes,
        the still objects' kept hits and the moving ones' ``hits`` (:meth:`View.hits`; absent or
        None: meets no ray), taken object by object in order as :meth:`cast` takes them."""
        g_best, g_label = view.ground(self)
        best, label = np.repeat(g_best[None], frames, axis=0), np.repeat(g_label[None], frames, axis=0)
        b3, l3 = best.reshape(frames, view.height, view.width), label.reshape(frames, view.height, view.width)
        for i, obj in enumerate(self.objects):
            hit = hits.get(i) if obj.velocity_mps != (0.0, 0.0) else view.hit(i, obj, 0.0)
            if hit is None:
                continue
            (r0, r1, c0, c1), s = hit
            bb, lb = b3[:, r0:r1, c0:c1], l3[:, r0:r1, c0:c1]
            s = s.reshape(-1, r1 - r0, c1 - c0)      # (frames or 1, rows, cols)
            take = s < bb
            np.copyto(bb, s, where=take)
            lb[take] = i + 1
        return best, label

    def _grids(self, view: View, rows: int, cols: int, ss: int, times: list[float], min_height_m: float,
               hits: Mapping[int, Any]) -> list[DepthGrid]:
        """The grids at ``times`` from one cast of all of them (:meth:`_cast_many`); every array
        carries a leading frame axis, and the column walk of the ground evidence runs over
        frames × columns at once (it is per column), so each frame has its own cast's bits."""
        f, h, w = len(times), rows * ss, cols * ss
        best, lab = self._cast_many(view, f, hits)
        z = best.astype(np.float32).astype(np.float64).reshape(f, h, w)
        label = lab.reshape(f, h, w)
        point_z = (view.origin[2] + view.d[:, 2] * np.where(np.isfinite(best), best, 0.0)).reshape(z.shape)
        far = z > self.camera.max_range_m
        obstacle = (label > 0) & (point_z >= min_height_m) & ~far
        hole = (label == LABEL_HOLE) & ~far
        hazard = obstacle | hole
        cells = _fold(_fold(np.where(hazard, z, np.inf), ss, np.minimum).swapaxes(1, 2), ss, np.minimum).swapaxes(1, 2)
        beyond_rays, row_depth = view.keep(("evidence", rows, cols, ss), lambda: self._ground_depths(view, rows, cols, ss))
        ground = ~hazard & ~far & (label >= LABEL_GROUND)
        # per ray row and grid column: how many of its ss rays are ground, hazard, beyond range, hole
        n = _fold(np.stack([ground, hazard, far & beyond_rays, hole], axis=1).view(np.uint8), ss, np.add).astype(np.int64)
        per_row = n[:, :3].transpose(1, 2, 0, 3).reshape(3, h, f * cols).astype(np.float64) / ss  # exact: count / ss
        in_cell = n[:, [0, 3]].reshape(f, 2, rows, ss, cols).sum(axis=3)
        cam = self.camera
        clear = ground_clear(per_row[0], per_row[1], per_row[2], np.tile(row_depth, (1, f)), cam.max_range_m)
        distance = cells.astype(np.float32)
        cell_ground = view.keep(("cells", rows, cols), lambda: ground_depth(cell_corner_k(   # as DepthGrid.ground_depth_m
            rows, cols, float(cam.hfov_deg), float(cam.vfov_deg), float(cam.pitch_deg), float(cam.roll_deg)).min(axis=-1),
            float(cam.height_m)))
        sky = sky_mask(distance.transpose(1, 0, 2).reshape(rows, f * cols), np.tile(cell_ground, (1, f)), clear,
                       cam.max_range_m).reshape(rows, f, cols).transpose(1, 0, 2)
        clear = clear.reshape(f, cols)
        masks = {"ground": in_cell[:, 0] / (ss * ss) >= GROUND_FRACTION, "hole": in_cell[:, 1] > 0, "sky": sky}
        ro = lambda a: _readonly(a.copy())   # noqa: E731 (each frame's arrays its own, C-contiguous)
        # every array and value exactly as DepthGrid's own checks would make them (valid by construction)
        return [DepthGrid.trusted(ro(distance[k]), _readonly(np.ones((rows, cols), np.float32)), float(cam.hfov_deg),
                                  float(cam.vfov_deg), t, float(cam.max_range_m),
                                  {"ground": ro(masks["ground"][k]), "blind": _readonly(np.zeros((rows, cols), bool)),
                                   "hole": ro(masks["hole"][k]), "sky": ro(sky[k])},
                                  {"ground_clear_m": ro(clear[k])}, float(cam.height_m), float(cam.pitch_deg),
                                  float(cam.roll_deg)) for k, t in enumerate(times)]

    def _ground_depths(self, view: View, rows: int, cols: int, ss: int) -> tuple[np.ndarray, np.ndarray]:
        """The exact ground evidence's fixed part (see :mod:`sonify.grid`): which rays meet the
        ground only beyond ``max_range_m`` (or never), and the ground plane's depth Z (m) of each
        ray row at each grid column's centre (+inf where it never meets it), for the walk up each
        column (``columns["ground_clear_m"]``). Fixed for a view, so kept with it."""
        k = view.d.reshape(rows * ss, cols * ss, 3)[..., 2]   # height change per metre of depth along each ray
        with np.errstate(divide="ignore"):
            ray_ground = np.where(k < 0, -self.camera.height_m / k, np.inf)
        row_k = k.reshape(rows * ss, cols, ss).mean(axis=2)   # linear in x: the column centre's value
        with np.errstate(divide="ignore"):
            row_depth = np.where(row_k < 0, -self.camera.height_m / row_k, np.inf)
        return ray_ground > self.camera.max_range_m, row_depth

    def at(self, obj: SceneObject, t: float) -> tuple[float, float]:
        """Where object ``obj``'s centre is at time ``t`` (x, y), metres."""
        return obj.x_m + obj.velocity_mps[0] * t, obj.y_m + obj.velocity_mps[1] * t


def _fold(a: np.ndarray, n: int, op: np.ufunc) -> np.ndarray:
    """``op`` over each run of ``n`` along the last axis (as ``reshape(..., -1, n)`` reduced over
    its last axis, one slice at a time: far cheaper than numpy's reduction over a short axis, and
    exact for min and integer sums, the only uses)."""
    r = a.reshape(*a.shape[:-1], -1, n)
    out = r[..., 0].copy()
    for i in range(1, n):
        op(out, r[..., i], out=out)
    return out


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a
