"""The space in front of the walker's body, in the ground frame: footprints and corridors.

Ground frame, metres: ``lateral`` to the right of the walker, ``ahead`` along the ground in the
direction the camera faces (its optical axis projected on the ground), ``height`` above the ground.
Headings are degrees on the ground, 0 = ahead, negative = left.

Footprints (:func:`footprints`): every grid cell that could stand in the walker's path becomes a
horizontal segment on the ground (its rays' lateral span at its depth, at the nearest of its
corners' ``ahead``) with the height span of its rays there (a cell of the top row reaches up
without limit: its surface may go on above the view). A cell stands in the path when that
height span overlaps [``Body.min_height_m``, ``Body.head_height_m``]; without a camera pose every
obstacle counts. The kinds:

- ``OBSTACLE``: a measured surface at the cell's depth; ``HOLE``: a negative obstacle (always counts);
- unknown cells (NaN, and cells a modifier hid: ``masks["hidden"]`` is unknown here, never free)
  keep three meanings:

  1. **free**: ``masks["sky"]`` (no ray meets the ground within range over ground seen far), or
     the ground is seen in the column and clear to G with the cell's rays at G wholly below
     ``min_height_m`` or above ``head_height_m`` (or G at the end of range); and cells **out of
     view**: unknown cells in a column the stereo view cannot observe nearer than
     ``blind_near_m`` (its blind edge, like the edge of the field of view; memory keeps what
     left the view);
  2. ``UNSEEN``: the ground is seen clear in the column only to G: something unseen stands at G
     (a texture-less wall), so the cell blocks at G;
  3. ``UNKNOWN``: no evidence at all: the cell blocks at the nearest depth where something could
     stand unseen in it: where its column's lowest unresolved cell's bottom ray meets the ground
     (anything nearer would have been seen in the resolved cells below it), at least
     ``unknown_near_m``; in the bottom row of the view (nothing below it) at ``unknown_near_m``.

- ``REMEMBERED``: an obstacle that left the view while being approached (:mod:`.memory`).

Corridors (:meth:`Space.free_m`): along heading θ, a corridor ``width`` wide (the body's by
default) centred on the walker; a footprint blocks it where its segment's part inside the
corridor (measured *across* the heading) is nearest *along* it. The free distance is that along
distance of the nearest blocking footprint, capped at ``max_range_m``. A heading is offered only
within the camera's field of view (:meth:`Space.headings`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sonify.errors import ParameterError
from sonify.grid import DepthGrid, camera_up

OBSTACLE, HOLE, UNSEEN, UNKNOWN, REMEMBERED = 0, 1, 2, 3, 4
KINDS = {OBSTACLE: "obstacle", HOLE: "hole", UNSEEN: "unseen", UNKNOWN: "unknown", REMEMBERED: "remembered"}


@dataclass(frozen=True)
class Body:
    """The walker as a guide sees them (metres)."""

    width_m: float = 0.6          # the corridor the body needs
    min_height_m: float = 0.15    # lower obstacles are stepped over
    head_height_m: float = 2.0    # higher obstacles pass overhead (the head plus a margin)
    blind_near_m: float = 1.5     # a column that cannot observe this near is the view's blind edge
    unknown_near_m: float = 0.5   # an unknown cell without evidence blocks no nearer than this

    def __post_init__(self) -> None:
        for name in ("width_m", "head_height_m", "blind_near_m", "unknown_near_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"walkable {name} = {v!r} is not allowed: must be > 0 m")
        if not (math.isfinite(self.min_height_m) and 0 <= self.min_height_m < self.head_height_m):
            raise ParameterError(f"walkable min_height_m = {self.min_height_m!r} is not allowed: must be >= 0 and "
                                 f"< head_height_m = {self.head_height_m}")


@dataclass(frozen=True, eq=False)
class Footprints:
    """Segments on the ground, one per entry, all float64 (n,) but ``kind`` (int8) and ``cell``
    (int64 flat grid index, -1 for remembered ones). ``range_m``: distance from the camera to the
    segment's nearest point (the 3-D range a walker feels, not the optical-axis depth);
    ``depth_m``: the optical-axis depth Z the cell counts at (its measurement, G, or the unknown's
    nearest depth; NaN for remembered ones), in the grid's own terms."""

    lat_lo: np.ndarray
    lat_hi: np.ndarray
    ahead: np.ndarray
    h_lo: np.ndarray
    h_hi: np.ndarray
    range_m: np.ndarray
    kind: np.ndarray
    cell: np.ndarray
    depth_m: np.ndarray

    def __len__(self) -> int:
        return int(self.ahead.shape[0])

    def take(self, idx) -> "Footprints":
        return Footprints(*(getattr(self, f)[idx] for f in _FIELDS))

    @staticmethod
    def concat(parts) -> "Footprints":
        parts = list(parts)
        return Footprints(*(np.concatenate([getattr(p, f) for p in parts]) for f in _FIELDS))

    @staticmethod
    def empty() -> "Footprints":
        z = np.zeros(0)
        return Footprints(z, z, z, z, z, z, np.zeros(0, np.int8), np.zeros(0, np.int64), z)

    @property
    def lateral(self) -> np.ndarray:
        """The middle of each segment, m (right positive)."""
        return 0.5 * (self.lat_lo + self.lat_hi)


_FIELDS = ("lat_lo", "lat_hi", "ahead", "h_lo", "h_hi", "range_m", "kind", "cell", "depth_m")


def ground_axes(pitch_deg: float, roll_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, ahead, up): the ground frame's axes in camera coordinates (X right, Y down, Z
    forward), for a camera pitched down ``pitch_deg`` and rolled ``roll_deg`` (NaN = 0)."""
    p = 0.0 if not math.isfinite(pitch_deg) else pitch_deg
    r = 0.0 if not math.isfinite(roll_deg) else roll_deg
    up = camera_up(p, r)
    fwd = np.array([0.0, 0.0, 1.0]) - up[2] * up
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, up)  # X right, Y down, Z forward is right-handed: fwd x up points right
    right /= np.linalg.norm(right)
    return right, fwd, up


class _Layout:
    """Per grid shape and pose: each cell's corner rays dotted with the ground axes."""

    def __init__(self, grid: DepthGrid) -> None:
        rows, cols = grid.shape
        xe = np.linspace(-1.0, 1.0, cols + 1) * math.tan(math.radians(grid.hfov_deg) / 2)
        ye = np.linspace(-1.0, 1.0, rows + 1) * math.tan(math.radians(grid.vfov_deg) / 2)
        X, Y = np.meshgrid(xe, ye)                                   # (rows + 1, cols + 1)
        v = np.stack([X, Y, np.ones_like(X)], axis=-1)
        right, fwd, up = ground_axes(grid.camera_pitch_deg, grid.camera_roll_deg)

        def corners(a: np.ndarray) -> np.ndarray:                    # (rows, cols, 4)
            return np.stack([a[:-1, :-1], a[:-1, 1:], a[1:, :-1], a[1:, 1:]], axis=-1)

        self.lat = corners(v @ right)
        self.fwd = corners(v @ fwd)
        self.up = corners(v @ up)
        self.norm = corners(np.linalg.norm(v, axis=-1))
        self.lat_lo, self.lat_hi = self.lat.min(-1), self.lat.max(-1)
        self.fwd_lo = self.fwd.min(-1)
        self.up_lo, self.up_hi = self.up.min(-1), self.up.max(-1)
        self.bottom_up = np.minimum(self.up[..., 2], self.up[..., 3])   # the cell's bottom edge rays
        self.near_norm = self.norm.min(-1)
        self.tan_half_h = math.tan(math.radians(grid.hfov_deg) / 2)
        self.tan_half_v = math.tan(math.radians(grid.vfov_deg) / 2)


def _layout(grid: DepthGrid, cache: dict | None) -> _Layout:
    key = (grid.shape, grid.hfov_deg, grid.vfov_deg, grid.camera_pitch_deg, grid.camera_roll_deg)
    if cache is not None and cache.get("key") == key:
        return cache["layout"]
    lay = _Layout(grid)
    if cache is not None:
        cache.update(key=key, layout=lay)
    return lay


def footprints(grid: DepthGrid, body: Body, cache: dict | None = None) -> Footprints:
    """The footprints of every cell of ``grid`` that stands in ``body``'s path (module docstring).
    ``cache``: a dict kept by the caller between frames (the per-shape ray layout)."""
    lay = _layout(grid, cache)
    d = grid.distance.astype(np.float64)
    hidden = grid.mask("hidden")
    d = np.where(hidden, np.nan, d)
    unknown = np.isnan(d)
    h = grid.camera_height_m
    posed = math.isfinite(h) and math.isfinite(grid.camera_pitch_deg)
    hole = grid.mask("hole") & np.isfinite(d)
    kind = np.full(d.shape, -1, np.int8)
    z = np.full(d.shape, np.nan)
    measured = np.isfinite(d)
    kind[measured] = OBSTACLE
    kind[hole] = HOLE
    z[measured] = d[measured]

    obs = grid.columns.get("observable_m")
    if obs is not None:
        blind_cols = ~(np.asarray(obs, np.float64) <= body.blind_near_m)
        blind = grid.mask("blind") & blind_cols[None, :]
    else:
        blind = grid.mask("blind")
    blind = blind | grid.mask("too_near")  # rays meeting the ground nearer than the sensor can match
    evidence = (posed and "ground_clear_m" in grid.columns and "ground" in grid.masks)
    open_ = unknown & ~blind
    if evidence and open_.any():
        gc = grid.columns["ground_clear_m"].astype(np.float64)
        seen = np.flip(np.logical_or.accumulate(np.flip(grid.mask("ground"), axis=0), axis=0), axis=0)
        g = np.broadcast_to(gc[None, :], d.shape)
        ok = open_ & seen & np.isfinite(g)
        with np.errstate(invalid="ignore"):
            glo, ghi = h + g[..., None] * lay.up_lo[..., None], h + g[..., None] * lay.up_hi[..., None]
            clear = (ghi[..., 0] < body.min_height_m) | (glo[..., 0] > body.head_height_m) | (
                g >= grid.max_range_m * 0.999)
        sky = grid.mask("sky") & ~hidden
        bounded = ok & ~clear & ~sky
        kind[bounded] = UNSEEN
        z[bounded] = g[bounded]
        open_ = open_ & ~(ok & clear) & ~sky & ~bounded
    if open_.any():
        # no evidence: blocks at the nearest depth where something could stand unseen in the column
        lowest = np.where(open_.any(axis=0), open_.shape[0] - 1 - np.argmax(open_[::-1], axis=0), -1)
        cols = np.arange(d.shape[1])
        k = lay.bottom_up[np.clip(lowest, 0, None), cols]
        with np.errstate(divide="ignore", invalid="ignore"):
            # in the bottom row nothing below confirms the space nearer: something could fill the view
            zg = np.where((k < 0) & posed & (lowest < d.shape[0] - 1), -h / k, body.unknown_near_m)
        zu = np.clip(np.nan_to_num(zg, nan=body.unknown_near_m), body.unknown_near_m, grid.max_range_m)
        kind[open_] = UNKNOWN
        z[open_] = np.broadcast_to(zu[None, :], d.shape)[open_]

    with np.errstate(invalid="ignore"):
        h_lo = (h + z * lay.up_lo) if posed else np.full(z.shape, np.nan)
        h_hi = (h + z * lay.up_hi) if posed else np.full(z.shape, np.nan)
        h_hi[0] = np.where(kind[0] >= 0, np.inf, h_hi[0])  # the top row: the surface may go on above the view
        stands = (kind >= 0) & (~((h_hi < body.min_height_m) | (h_lo > body.head_height_m)) | (kind == HOLE))
    lat_lo, lat_hi, ahead = z * lay.lat_lo, z * lay.lat_hi, z * lay.fwd_lo
    lat_lo, lat_hi = _edges_at_centres(lat_lo, lat_hi, ahead, stands & (kind != UNKNOWN), body.width_m / 2)
    idx = np.flatnonzero(stands)
    return Footprints(lat_lo=lat_lo.flat[idx], lat_hi=lat_hi.flat[idx], ahead=ahead.flat[idx],
                      h_lo=h_lo.flat[idx], h_hi=h_hi.flat[idx], range_m=(z * lay.near_norm).flat[idx],
                      kind=kind.flat[idx].astype(np.int8), cell=idx.astype(np.int64), depth_m=z.flat[idx])


def _edges_at_centres(lat_lo: np.ndarray, lat_hi: np.ndarray, ahead: np.ndarray, solid: np.ndarray,
                      link_m: float) -> tuple[np.ndarray, np.ndarray]:
    """An object's side edge lies anywhere inside its edge cell, so the cell's centre is its
    unbiased estimate (at most half a cell off): a cell of a seen surface keeps its full lateral
    span only toward a row neighbour of the same surface (within ``link_m`` ahead); toward open
    space its segment ends at its centre (otherwise every jamb would grow by up to a whole cell:
    a 1 m door seen through 0.2 m cells would read 0.6-0.8 m). A lone cell (no such neighbour on
    either side: a pole, a post) keeps its whole span, so a thin obstacle is never shrunk to a
    point that a corridor slips past."""
    mid = 0.5 * (lat_lo + lat_hi)
    left = np.zeros(solid.shape, bool)
    right = np.zeros(solid.shape, bool)
    with np.errstate(invalid="ignore"):
        same = solid[:, 1:] & solid[:, :-1] & (np.abs(ahead[:, 1:] - ahead[:, :-1]) <= link_m)
    left[:, 1:] = same
    right[:, :-1] = same
    edge = solid & (left | right)  # a lone cell (a pole, a post) keeps its whole span: never shrunk away
    return np.where(edge & ~left, mid, lat_lo), np.where(edge & ~right, mid, lat_hi)


def corridor_hits(fp: Footprints, headings_deg, width_m: float, offsets_m=0.0) -> np.ndarray:
    """(corridors, footprints): the along distance (m) at which each footprint blocks each
    corridor ``width_m`` wide, +inf where it does not (beside it, or behind). A corridor runs
    along heading ``headings_deg`` with its centre line ``offsets_m`` to the right of the walker
    (0: through the walker; a lane beside the walker otherwise); the three broadcast together."""
    th, off, wid = np.broadcast_arrays(np.radians(np.atleast_1d(np.asarray(headings_deg, np.float64))),
                                       np.atleast_1d(np.asarray(offsets_m, np.float64)),
                                       np.atleast_1d(np.asarray(width_m, np.float64)))
    th, off = th[:, None], off[:, None]
    c, s = np.cos(th), np.sin(th)
    y = fp.ahead[None, :]
    half = 0.5 * wid[:, None]
    xa = (off - half + y * s) / c      # the lateral at which the corridor's left edge crosses ahead y
    xb = (off + half + y * s) / c
    lo = np.maximum(fp.lat_lo[None, :], xa)
    hi = np.minimum(fp.lat_hi[None, :], xb)
    along = np.minimum(lo * s + y * c, hi * s + y * c)
    hit = (lo <= hi) & (along > 0)
    return np.where(hit, along, np.inf)


@dataclass(frozen=True, eq=False)
class Space:
    """What one frame says about where the walker can go (module docstring). ``clear_m``: per
    grid column, how far the ground is seen clear (``columns["ground_clear_m"]``, 0 where no
    ground is seen), or None when the grid carries no ground evidence (then nothing limits a
    corridor's reach but its footprints)."""

    fp: Footprints
    body: Body
    max_range_m: float
    hfov_deg: float
    t: float
    clear_m: np.ndarray | None = None

    def _column(self, tan_az: np.ndarray) -> np.ndarray:
        n = self.clear_m.shape[0]
        half = math.tan(math.radians(self.hfov_deg) / 2)
        return np.clip(np.floor((tan_az / half + 1.0) * 0.5 * n), 0, n - 1).astype(np.int64)

    def lane_reach(self, offsets_m, step_m: float = 0.1) -> np.ndarray:
        """How far ahead (m) each lane's centre line (``offsets_m`` to the right, parallel to the
        walker's heading) is seen clear: the first point of it inside the view where the ground is
        not seen clear that far. A lane that is out of view near the walker (beside the view)
        counts as free there (what left the view is the memory's); a lane never in view within
        range reaches 0. ``max_range_m`` without ground evidence."""
        off = np.atleast_1d(np.asarray(offsets_m, np.float64))
        if self.clear_m is None:
            return np.full(off.shape, self.max_range_m)
        y = np.arange(step_m, self.max_range_m + 1e-9, step_m)
        tan_az = off[:, None] / y[None, :]
        inview = np.abs(tan_az) <= math.tan(math.radians(self.hfov_deg) / 2)
        clear = np.asarray(self.clear_m, np.float64)[self._column(tan_az)]
        bad = inview & (y[None, :] > clear * (1 + 1e-6) + 1e-6)
        first_bad = np.where(bad.any(axis=1), y[np.argmax(bad, axis=1)], self.max_range_m)
        ever = inview.any(axis=1)
        return np.where(ever, first_bad, 0.0)

    def heading_reach(self, headings_deg) -> np.ndarray:
        """How far (m, along) each heading's centre ray is seen clear on the ground."""
        hd = np.atleast_1d(np.asarray(headings_deg, np.float64))
        if self.clear_m is None:
            return np.full(hd.shape, self.max_range_m)
        clear = np.asarray(self.clear_m, np.float64)[self._column(np.tan(np.radians(hd)))]
        return np.minimum(clear / np.cos(np.radians(hd)), self.max_range_m)

    def lanes_free(self, offsets_m, width_m: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(free distance ahead m, index of the footprint that ends it or -1) of lanes parallel to
        the walker's heading, their centre lines ``offsets_m`` to the right: "veer left/right by
        this much". Each is also limited by :meth:`lane_reach`."""
        off = np.atleast_1d(np.asarray(offsets_m, np.float64))
        reach = self.lane_reach(off)
        if len(self.fp) == 0:
            return np.minimum(reach, self.max_range_m), np.full(off.shape, -1)
        a = corridor_hits(self.fp, 0.0, self.body.width_m if width_m is None else width_m, off)
        k = np.argmin(a, axis=1)
        free = a[np.arange(off.size), k]
        return np.minimum(np.minimum(free, reach), self.max_range_m), np.where(np.isfinite(free) & (free <= reach), k, -1)

    def headings(self, step_deg: float = 1.0, limit_deg: float | None = None) -> np.ndarray:
        """Headings (deg) from the left edge of the view to the right, ``step_deg`` apart, 0 included."""
        half = self.hfov_deg / 2 if limit_deg is None else min(limit_deg, self.hfov_deg / 2)
        n = int(math.floor(half / step_deg + 1e-9))
        return np.arange(-n, n + 1) * step_deg

    def free_many(self, headings_deg, width_m: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(free distance m per heading, index of the footprint that ends it or -1): the nearest
        blocking footprint along each corridor, and no farther than its centre ray's
        :meth:`heading_reach` (free space is bounded by ground seen clear)."""
        hd = np.atleast_1d(np.asarray(headings_deg, np.float64))
        reach = self.heading_reach(hd)
        if len(self.fp) == 0:
            return np.minimum(reach, self.max_range_m), np.full(hd.shape, -1)
        a = corridor_hits(self.fp, hd, self.body.width_m if width_m is None else width_m)
        k = np.argmin(a, axis=1)
        free = a[np.arange(hd.size), k]
        blocker = np.where(np.isfinite(free) & (free <= reach), k, -1)
        return np.minimum(np.minimum(free, reach), self.max_range_m), blocker

    def free_m(self, heading_deg: float = 0.0, width_m: float | None = None) -> float:
        """How far the corridor along ``heading_deg`` (``width_m`` wide, the body's by default) is free, m."""
        return float(self.free_many([heading_deg], width_m)[0][0])

    def in_corridor(self, heading_deg: float = 0.0, width_m: float | None = None,
                    reach_m: float | None = None) -> np.ndarray:
        """Indices of the footprints inside the corridor (nearer than ``reach_m`` along it)."""
        if len(self.fp) == 0:
            return np.zeros(0, np.int64)
        a = corridor_hits(self.fp, [heading_deg], self.body.width_m if width_m is None else width_m)[0]
        ok = np.isfinite(a) if reach_m is None else a < reach_m
        return np.flatnonzero(ok)


def walkable(grid: DepthGrid, body: Body, memory=None, cache: dict | None = None) -> Space:
    """The walkable space of one frame: the grid's footprints, plus what ``memory``
    (:class:`sonify.walkable.Memory`, kept by the caller between frames) remembers."""
    fp = footprints(grid, body, cache)
    if memory is not None:
        fp = memory.update(grid, fp)
    clear = None
    if ("ground_clear_m" in grid.columns and math.isfinite(grid.camera_height_m)
            and math.isfinite(grid.camera_pitch_deg)):
        # where no ground is seen, a column is known clear up to its nearest footprint (beyond: occluded)
        nearest = np.full(grid.cols, grid.max_range_m)
        own = fp.cell >= 0
        np.minimum.at(nearest, fp.cell[own] % grid.cols, fp.ahead[own])
        gc = grid.columns["ground_clear_m"].astype(np.float64)
        clear = np.minimum(np.where(np.isfinite(gc), gc, np.inf), nearest)  # nothing is seen behind an obstacle
    return Space(fp=fp, body=body, max_range_m=grid.max_range_m, hfov_deg=grid.hfov_deg, t=grid.t, clear_m=clear)
