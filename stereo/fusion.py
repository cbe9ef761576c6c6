"""Merge a second depth source into a DepthGrid, per cell (Sound of Vision's rule).

Two kinds of second source:

- a **depth image** (a depth camera frame, metres, 0/NaN = no reading) registered to the grid's
  view: reduced to the same cells (nearest 10 % of the valid readings, confidence = valid fraction,
  the same confidence floor) by :func:`grid_from_depth_image`;
- a **single-beam range reading** (LeChal's sonar): one distance for every cell inside the beam's
  cone (:func:`beam_cells`), "no echo" = free out to the sensor's range.

:func:`fuse` merges per cell: where the *preferred* source has a valid reading (finite or +inf =
measured free) it wins; elsewhere the other source's valid reading is used; a cell unknown to both
stays unknown (NaN). ``rule="nearest"`` instead takes the nearer of two valid readings (the cautious
choice when neither source is trusted more). Hole masks are OR-ed.

A depth camera also sees the ground, which is walkable, not an obstacle: :func:`drop_ground` turns
the readings of the ground (and of what lies below it) into "measured free" before the reduction,
from the camera's mounting (height, pitch) and the image's intrinsics.
"""

from __future__ import annotations

import math

import numpy as np

from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.stereo.grid import cell_index, histogram_quantile

RULES = ("prefer", "nearest")


def grid_from_depth_image(depth_m: np.ndarray, like: DepthGrid, *, confidence_floor: float = 0.25,
                          min_obstacle_fraction: float = 0.1, resolution_m: float = 0.01) -> DepthGrid:
    """Reduce a depth image (metres along the optical axis; 0, NaN, negative = no reading) to the
    cells of ``like`` (same fov, time, max range): the 10th-percentile depth of the readings within
    range, +inf when fewer than ``min_obstacle_fraction`` of the readings are within range."""
    z = np.asarray(depth_m, dtype=np.float64)
    if z.ndim != 2:
        raise ParameterError(f"depth image must be 2-D (height, width), got shape {z.shape}")
    rows, cols = like.shape
    h, w = z.shape
    idx, total = cell_index(h, w, rows, cols)
    valid = np.isfinite(z) & (z > 0) | np.isposinf(z)
    near = valid & np.isfinite(z) & (z <= like.max_range_m)
    nbins = int(math.ceil(like.max_range_m / resolution_m)) + 1
    q = np.clip(np.rint(np.nan_to_num(z, nan=0.0, posinf=0.0) / resolution_m), 0, nbins - 1).astype(np.int64)
    ncell = rows * cols
    counts = np.bincount(idx[near.ravel()].astype(np.int64) * nbins + q.ravel()[near.ravel()],
                         minlength=ncell * nbins).reshape(ncell, nbins)
    nvalid = np.bincount(idx[valid.ravel()], minlength=ncell)
    nnear = counts.sum(axis=1)
    b = histogram_quantile(counts, 0.1)
    dist = np.where(nnear >= np.maximum(min_obstacle_fraction * nvalid, 1), np.maximum(b, 0.5) * resolution_m, np.inf)
    conf = (nvalid / np.maximum(total, 1)).astype(np.float32)
    dist = np.where(conf < confidence_floor, np.nan, dist)
    return like.replace(distance=dist.reshape(rows, cols).astype(np.float32), confidence=conf.reshape(rows, cols),
                        masks={})


def drop_ground(depth_m: np.ndarray, focal_px: float, cy: float, height_m: float, pitch_deg: float,
                tolerance_m: float = 0.1) -> np.ndarray:
    """A copy of ``depth_m`` (metres along the optical axis, pixel rows measured with ``focal_px``
    and principal row ``cy`` at this image's size) where every reading whose point lies less than
    ``tolerance_m`` above the ground plane (the ground, a kerb lower than that, the floor of a pit)
    is +inf = measured free. The ground plane is the one ``height_m`` below a camera pitched down by
    ``pitch_deg`` (roll 0); a point's height above it is height_m - (Z sin p + y cos p) with
    y = (v - cy) Z / f the image-down offset. Pits are left to the stereo front end's hole check."""
    z = np.array(depth_m, dtype=np.float32, copy=True)
    if z.ndim != 2:
        raise ParameterError(f"depth image must be 2-D (height, width), got shape {z.shape}")
    if not (focal_px > 0 and math.isfinite(focal_px)):
        raise ParameterError(f"focal_px = {focal_px} is not allowed: must be > 0")
    p = math.radians(pitch_deg)
    v = np.arange(z.shape[0], dtype=np.float32)[:, None]
    with np.errstate(invalid="ignore"):
        down = z * np.float32(math.sin(p)) + (v - np.float32(cy)) * z / np.float32(focal_px) * np.float32(math.cos(p))
        ground = np.isfinite(z) & (z > 0) & (height_m - down < tolerance_m)
    z[ground] = np.inf
    return z


def beam_cells(like: DepthGrid, azimuth_deg: float = 0.0, elevation_deg: float = 0.0,
               beam_deg: float = 30.0) -> np.ndarray:
    """Cells (bool rows×cols) whose centre ray lies within the cone of full angle ``beam_deg`` around
    the beam axis (azimuth right-positive, elevation up-positive); the cell the axis hits is always in."""
    if not 0 < beam_deg < 180:
        raise ParameterError(f"beam_deg = {beam_deg} is not allowed: must be in (0, 180)")
    az = np.radians(like.azimuths_deg())[None, :]
    el = np.radians(like.elevations_deg())[:, None]
    # unit ray of each cell centre (x right, y up, z forward) from its tangent-space position
    x = np.tan(az) * np.ones_like(el)
    y = np.tan(el) * np.ones_like(az)
    rays = np.stack([x, y, np.ones_like(x)], axis=-1)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    a, e = math.radians(azimuth_deg), math.radians(elevation_deg)
    axis = np.array([math.tan(a), math.tan(e), 1.0])
    axis /= np.linalg.norm(axis)
    inside = rays @ axis >= math.cos(math.radians(beam_deg) / 2)
    r = int(np.argmin(np.abs(like.elevations_deg() - elevation_deg)))
    c = int(np.argmin(np.abs(like.azimuths_deg() - azimuth_deg)))
    inside[r, c] = True
    return inside


def grid_from_range(range_m: float | None, like: DepthGrid, cells: np.ndarray, *, sensor_max_m: float | None = None) -> DepthGrid:
    """A grid holding one range reading in ``cells`` (unknown elsewhere). ``range_m`` None or beyond
    ``sensor_max_m`` = no echo = free; NaN = no reading at all (unknown)."""
    cells = np.asarray(cells, dtype=bool)
    if cells.shape != like.shape:
        raise ParameterError(f"beam cells shape {cells.shape} differs from the grid's {like.shape}")
    if range_m is None:
        value = math.inf
    else:
        value = float(range_m)
        if value <= 0:
            raise ParameterError(f"range reading {range_m} is not allowed: must be > 0 m (None = no echo)")
        if sensor_max_m is not None and value > sensor_max_m:
            value = math.inf
        if value > like.max_range_m:
            value = math.inf
    dist = np.where(cells, np.float32(value), np.float32(np.nan)).astype(np.float32)
    conf = np.where(cells & ~np.isnan(dist), 1.0, 0.0).astype(np.float32)
    return like.replace(distance=dist, confidence=conf, masks={})


def fuse(primary: DepthGrid, secondary: DepthGrid, *, prefer: str = "primary", rule: str = "prefer") -> DepthGrid:
    """Per-cell merge of two grids of the same shape. See the module docstring."""
    if primary.shape != secondary.shape:
        raise ParameterError(f"cannot fuse grids of shapes {primary.shape} and {secondary.shape}")
    if prefer not in ("primary", "secondary"):
        raise ParameterError(f"prefer = {prefer!r} is not allowed: must be 'primary' or 'secondary'")
    if rule not in RULES:
        raise ParameterError(f"rule = {rule!r} is not allowed: must be one of {', '.join(RULES)}")
    a, b = (primary, secondary) if prefer == "primary" else (secondary, primary)
    da, db = a.distance, b.distance
    va, vb = ~np.isnan(da), ~np.isnan(db)
    if rule == "prefer":
        dist = np.where(va, da, db)
        conf = np.where(va, a.confidence, np.where(vb, b.confidence, np.minimum(a.confidence, b.confidence)))
    else:
        both = va & vb
        dist = np.where(both, np.minimum(da, db), np.where(va, da, db))
        conf = np.where(both, np.maximum(a.confidence, b.confidence), np.where(va, a.confidence, b.confidence))
    masks = {}
    for name in set(primary.masks) | set(secondary.masks):
        masks[name] = primary.mask(name) | secondary.mask(name)
    if "hole" in masks:
        masks["hole"] &= np.isfinite(dist)
    return primary.replace(distance=dist.astype(np.float32), confidence=conf.astype(np.float32), masks=masks)


def fuse_depth_image(grid: DepthGrid, depth_m: np.ndarray, *, prefer: str = "depth", rule: str = "prefer",
                     confidence_floor: float = 0.25) -> DepthGrid:
    """Merge a registered depth image into ``grid`` (``prefer`` = "depth" or "stereo")."""
    if prefer not in ("depth", "stereo"):
        raise ParameterError(f"prefer = {prefer!r} is not allowed: must be 'depth' or 'stereo'")
    other = grid_from_depth_image(depth_m, grid, confidence_floor=confidence_floor)
    return fuse(grid, other, prefer="secondary" if prefer == "depth" else "primary", rule=rule)


def fuse_range(grid: DepthGrid, range_m: float | None, *, azimuth_deg: float = 0.0, elevation_deg: float = 0.0,
               beam_deg: float = 30.0, cells: np.ndarray | None = None, sensor_max_m: float | None = None,
               prefer: str = "stereo", rule: str = "prefer") -> DepthGrid:
    """Merge one single-beam range reading (sonar) into ``grid``; ``cells`` overrides the cone."""
    if prefer not in ("range", "stereo"):
        raise ParameterError(f"prefer = {prefer!r} is not allowed: must be 'range' or 'stereo'")
    beam = beam_cells(grid, azimuth_deg, elevation_deg, beam_deg) if cells is None else cells
    other = grid_from_range(range_m, grid, beam, sensor_max_m=sensor_max_m)
    return fuse(grid, other, prefer="secondary" if prefer == "range" else "primary", rule=rule)
