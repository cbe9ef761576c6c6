"""Objects in a DepthGrid: connected cells at similar distance, measured against the ground, and
tracked across frames so that each keeps its id (and an encoder's voices for it) as it moves.

A leaf module (it imports only :mod:`sonify.grid` and :mod:`sonify.errors`, plus numpy), so
encoders may build on it. Everything here is a pure function of the grid except :class:`Tracker`,
whose memory belongs in an encoder's per-stream state (``new_state()``), never on the encoder.

The API, in the order an encoder uses it
----------------------------------------
``label_objects(grid, params) -> (labels, n)``
    The segmentation alone (about 0.3 ms on 15x16; :func:`find_objects` about 1.5 ms): ``labels`` is an int32 (rows, cols) array,
    0 = no object (free, unknown, or sky), 1..n = the objects, numbered by increasing nearest
    distance (label 1 is the nearest object).
``find_objects(grid, params, labels=None) -> list[GridObject]``
    The objects with their properties, in label order (nearest first); ``GridObject.label`` is the
    value in ``labels``; ``GridObject.id`` is 0 until a :class:`Tracker` assigns one.
``Tracker(params).update(objects, t) -> list[GridObject]``
    The same objects with stable ids (1, 2, ...; never reused by one tracker).

Segmentation (:class:`ObjectParams`)
------------------------------------
Candidate cells are the obstacle cells (finite distance). Two neighbouring cells (8-neighbourhood
by default, ``connectivity = 4`` for edge neighbours only) belong to the same object when their
distances differ by at most ``abs_tol_m + rel_tol · min(d1, d2)`` (defaults 0.15 m + 25 %), and
both are holes or both are not (``masks["hole"]``: a negative obstacle never merges with a positive
one), and their points are close in the ground frame: each cell's centre ray at its distance,
placed on the ground plane (lateral, ahead; see Properties), at most ``ground_gap_m`` apart
(default 0.6 m, about a body width: where a walker could pass between two things they are two
objects, so a person 0.85 m beside a facade, or a bin beside a parked car, stays its own object
even when the coarse grid puts their neighbouring cells within 25 % in distance). The one
exception is a surface receding along the view: its neighbouring cells lie farther apart on the
ground the farther they are (0.85 m at 4 m for a facade 1.4 m aside on 16 columns), so a step
that runs on the straight line of the step before or after it (within 20 degrees, neither step
over three times the other, both over 5 cm) still links. A gap beside a person is a turn away from
the person's own surface and does not. ``ground_gap_m = inf`` turns the ground test off (distance
only, the rule before). The link is between neighbours, so a surface whose distance changes
gradually (a wall seen at an angle) chains into one object; a step larger than the tolerance (a
person 1 m in front of a wall) separates. A wall seen at a very grazing angle, whose neighbouring
cells differ by more than the tolerance, splits into pieces; finer grids (smaller steps between
cells) split it less. Objects of fewer than ``min_cells`` cells are dropped (label 0).

Properties (:class:`GridObject`), Sound of Vision's definitions: relative to the navigable space
and the ground, not to the head's orientation. Each cell's centre ray at the cell's distance gives
a point; the camera pose (height, pitch, roll) places it in a ground frame: *lateral* (m, right of
the camera), *ahead* (m, along the camera's heading projected onto the ground) and *height* (m,
above the ground).

- ``nearest_m``: the smallest distance of the object's cells (depth Z, like the grid's distance).
- ``azimuth_deg``: the direction of the object's centroid in the ground plane (0 = the heading,
  negative = left); ``azimuth_span_deg`` (lo, hi): the ground-frame azimuths its cells' corners
  cover. ``elevation_deg`` / ``elevation_span_deg``: the same above the horizontal (not the optical
  axis), degrees, positive = up.
- ``width_m``: the horizontal extent across the direction from the user to the object's centre
  (the width the walker must pass, whatever the head's yaw, pitch or roll): the spread of its
  cells' points perpendicular to that direction in the ground plane. The extreme cells' centres
  are taken as the edges (an edge lies anywhere in its cell, so the centre is its unbiased
  estimate; the error is at most half a cell per side), with at least half a cell for an object
  one cell wide. ``height_m``: the same vertically: from the ground (``bottom_m = 0``) when the
  lowest cell reaches it (``grounded``), else from the lowest cell's centre, to the highest cell's
  centre; at least half a cell. Cell sizes are taken at the object's nearest distance.
- ``bottom_m``, ``top_m``: heights above the ground (NaN when the camera height is unknown).
- ``centroid_m``: (lateral, ahead), the mean of its cells' points: what the tracker follows.
- ``cells``: flat indices into the grid (row-major); ``rows``/``cols`` of those cells.

An unknown pitch or roll (NaN) is taken as 0 (level camera); an unknown camera height leaves the
heights NaN, measuring ``height_m`` relative to the camera and ``grounded`` False.

Tracking (:class:`TrackerParams`): greedy nearest-centroid matching, closest pairs first; a track
matches an object whose centroid lies within ``gate_m + max_speed_mps · dt`` metres of the track's
last centroid (dt = time since the track was last seen). An unmatched object starts a new track; a
track unmatched for more than ``keep_s`` seconds is forgotten, so an object hidden for a moment
gets its id back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np

from sonify.errors import ParameterError
from sonify.grid import DepthGrid, camera_up


@dataclass(frozen=True)
class ObjectParams:
    """Segmentation tolerances (see the module docstring)."""

    rel_tol: float = 0.25        # relative distance step that still links neighbours (fraction)
    abs_tol_m: float = 0.15      # plus this absolute step, metres
    ground_gap_m: float = 0.6    # neighbours whose ground points are farther apart never link, metres
    connectivity: int = 8        # 8 = edge and corner neighbours, 4 = edge neighbours only
    min_cells: int = 1           # smaller objects are dropped

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rel_tol) and 0 <= self.rel_tol <= 10):
            raise ParameterError(f"object rel_tol = {self.rel_tol!r} is not allowed: must be 0..10")
        if not (math.isfinite(self.abs_tol_m) and 0 <= self.abs_tol_m <= 100):
            raise ParameterError(f"object abs_tol_m = {self.abs_tol_m!r} is not allowed: must be 0..100 m")
        if not (math.isfinite(self.ground_gap_m) and 0 < self.ground_gap_m <= 100) and self.ground_gap_m != math.inf:
            raise ParameterError(f"object ground_gap_m = {self.ground_gap_m!r} is not allowed: must be > 0 m (inf = off)")
        if self.connectivity not in (4, 8):
            raise ParameterError(f"object connectivity = {self.connectivity!r} is not allowed: must be 4 or 8")
        if not (isinstance(self.min_cells, int) and self.min_cells >= 1):
            raise ParameterError(f"object min_cells = {self.min_cells!r} is not allowed: must be an integer >= 1")


@dataclass(frozen=True)
class TrackerParams:
    """Tracking gate (see the module docstring)."""

    gate_m: float = 0.6           # a centroid may jump this far between two frames, metres
    max_speed_mps: float = 3.0    # plus this speed times the time since the track was seen
    keep_s: float = 0.5           # forget a track unseen for longer than this, seconds

    def __post_init__(self) -> None:
        for name in ("gate_m", "max_speed_mps", "keep_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ParameterError(f"tracker {name} = {v!r} is not allowed: must be >= 0")


@dataclass(frozen=True, eq=False)
class GridObject:
    """One object of one frame; units in the module docstring."""

    label: int
    cells: np.ndarray
    rows: np.ndarray
    cols: np.ndarray
    nearest_m: float
    azimuth_deg: float
    azimuth_span_deg: tuple[float, float]
    elevation_deg: float
    elevation_span_deg: tuple[float, float]
    width_m: float
    height_m: float
    bottom_m: float
    top_m: float
    grounded: bool
    centroid_m: tuple[float, float]
    hole: bool
    id: int = 0
    t: float = 0.0

    @property
    def size_cells(self) -> int:
        return int(self.cells.size)

    @property
    def size_m2(self) -> float:
        """Width times height, m² (Sound of Vision's size S)."""
        return self.width_m * self.height_m

    def as_json(self) -> dict:
        """Small and JSON-able (e.g. for an Event's data or a sidecar)."""
        r = lambda x: None if not math.isfinite(x) else round(float(x), 3)   # noqa: E731
        return {"id": self.id, "cells": self.size_cells, "nearest_m": r(self.nearest_m),
                "azimuth_deg": r(self.azimuth_deg), "azimuth_span_deg": [r(v) for v in self.azimuth_span_deg],
                "elevation_deg": r(self.elevation_deg),
                "elevation_span_deg": [r(v) for v in self.elevation_span_deg],
                "width_m": r(self.width_m), "height_m": r(self.height_m), "bottom_m": r(self.bottom_m),
                "top_m": r(self.top_m), "grounded": self.grounded, "hole": self.hole,
                "centroid_m": [r(v) for v in self.centroid_m]}


# --- segmentation -------------------------------------------------------------------------------
_OFFSETS = {4: ((0, 1), (1, 0)), 8: ((0, 1), (1, 0), (1, 1), (1, -1))}


_RECENT: list = []      # the last few segmentations: (distance, hole mask, key, labels, n)
_MAX_RECENT = 4


def label_objects(grid: DepthGrid, params: ObjectParams | None = None) -> tuple[np.ndarray, int]:
    """(labels, n): int32 (rows, cols), 0 = no object, 1..n by increasing nearest distance.

    A grid whose (read-only) distance and hole arrays are the very ones of a recent call, with
    the same field of view, pose and params (a still scene or a held grid re-timed from frame to
    frame) gets that call's labels again (a copy) instead of a second segmentation."""
    p = params or ObjectParams()
    hole = grid.masks.get("hole")
    key = (p, repr((grid.hfov_deg, grid.vfov_deg, grid.camera_pitch_deg, grid.camera_roll_deg)))
    for r in _RECENT:
        if r[0] is grid.distance and r[1] is hole and r[2] == key:
            return r[3].copy(), r[4]
    labels, n = _segment(grid, p)
    if _frozen(grid.distance) and (hole is None or _frozen(hole)):
        _RECENT.insert(0, (grid.distance, hole, key, labels.copy(), n))
        del _RECENT[_MAX_RECENT:]
    return labels, n


def _frozen(a: np.ndarray) -> bool:
    """Whether nothing can write ``a``'s values: it and every array it views are read-only
    (a grid's arrays are; only then may a segmentation be reused by the arrays' identity)."""
    while isinstance(a, np.ndarray):
        if a.flags.writeable:
            return False
        a = a.base
    return True


def _segment(grid: DepthGrid, p: ObjectParams) -> tuple[np.ndarray, int]:
    """:func:`label_objects` itself."""
    d = grid.distance
    rows, cols = d.shape
    cand = np.isfinite(d)
    labels = np.zeros((rows, cols), np.int32)
    if not cand.any():
        return labels, 0
    src, dst, off, before, after = _pairs(rows, cols, p.connectivity)
    fd, fh = d.reshape(-1), grid.mask("hole").reshape(-1)
    da, db = fd[src], fd[dst]                                  # float32, as the grid holds them
    with np.errstate(invalid="ignore"):  # a non-finite end fails the step test itself (NaN or inf > tol)
        ok = (fh[src] == fh[dst]) & (np.abs(da - db) <= p.abs_tol_m + p.rel_tol * np.minimum(da, db))
    src, dst = src[ok], dst[ok]
    if math.isfinite(p.ground_gap_m) and src.size:
        keep_link = _ground_links(_ground_points(grid), src, dst, off[ok], p.ground_gap_m, (before[ok], after[ok]))
        src, dst = src[keep_link], dst[keep_link]
    n_all = rows * cols
    root = _components(n_all, src, dst)
    keep = cand.reshape(-1)
    rk = root[keep]
    counts = np.bincount(rk, minlength=n_all)
    nearest = np.full(n_all, np.inf)
    np.minimum.at(nearest, rk, d.reshape(-1)[keep].astype(np.float64))  # (exact; float32 is a slow path)
    roots = np.flatnonzero(counts >= p.min_cells)
    roots = roots[np.lexsort((roots, nearest[roots]))]   # nearest first, ties in scan order
    new = np.zeros(n_all, np.int32)
    new[roots] = np.arange(1, roots.size + 1, dtype=np.int32)
    labels.reshape(-1)[keep] = new[rk]
    return labels, int(roots.size)


_TABLES: dict = {}      # per grid geometry: neighbour pairs, ground-plane coefficients (see _table)
_MAX_TABLES = 64


def _table(key: tuple, make):
    """``make()`` once per ``key`` (a grid shape, field of view and pose, by ``repr`` so that NaN
    and -0.0 are told apart): the per-frame work then touches no Python loop over offsets."""
    v = _TABLES.get(key)
    if v is None:
        if len(_TABLES) >= _MAX_TABLES:
            _TABLES.pop(next(iter(_TABLES)))
        v = _TABLES[key] = make()
    return v


def _pairs(rows: int, cols: int, connectivity: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every pair of neighbouring cells (flat indices src, dst; dst - src columns to the right;
    the cell one step before src and one after dst along the same offset, -1 off the grid),
    offset by offset in ``_OFFSETS`` order and row-major within one: the order the links are
    tested and kept in."""
    def make():
        idx = np.arange(rows * cols).reshape(rows, cols)
        src, dst, off = [], [], []
        for dr, dc in _OFFSETS[connectivity]:
            r0, r1 = 0, rows - dr
            c0, c1 = max(0, -dc), cols - max(0, dc)
            if r1 <= r0 or c1 <= c0:
                continue
            src.append(idx[r0:r1, c0:c1].reshape(-1))
            dst.append(idx[r0 + dr:r1 + dr, c0 + dc:c1 + dc].reshape(-1))
            off.append(np.full(src[-1].size, dc))
        src, dst, off = (np.concatenate(a) if a else np.zeros(0, np.int64) for a in (src, dst, off))
        o, n = dst - src, rows * cols
        jb, jf = src - o, dst + o                  # one more step back from src, on from dst
        before = np.where((jb >= 0) & (jb < n) & (jb % cols == src % cols - off), jb, -1)
        after = np.where((jf >= 0) & (jf < n) & (jf % cols == dst % cols + off), jf, -1)
        out = (src, dst, off, before, after)
        for a in out:
            a.setflags(write=False)
        return out
    return _table(("pairs", rows, cols, connectivity), make)


def _components(n: int, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Connected components of the graph on ``n`` nodes with edges (src, dst): each node's root,
    the smallest node index of its component (hooking roots onto the smaller root, then pointer
    jumping, until every edge joins equal roots; a few vectorised rounds on grid graphs, and far
    cheaper than building a sparse matrix for a few hundred nodes)."""
    root = np.arange(n)
    while src.size:                          # (== then .all(): np.array_equal costs 3x per call)
        rs, rd = root[src], root[dst]
        if (rs == rd).all():
            break
        m = np.minimum(rs, rd)
        np.minimum.at(root, rs, m)
        np.minimum.at(root, rd, m)
        while True:
            jumped = root[root]
            if (jumped == root).all():
                break
            root = jumped
    return root


# --- geometry -----------------------------------------------------------------------------------
def _frame(grid: DepthGrid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ground-frame axes in camera coordinates: right (lateral), forward (heading), up."""
    pitch = 0.0 if math.isnan(grid.camera_pitch_deg) else grid.camera_pitch_deg
    roll = 0.0 if math.isnan(grid.camera_roll_deg) else grid.camera_roll_deg
    up = camera_up(pitch, roll)
    fwd = np.array([0.0, 0.0, 1.0]) - up[2] * up
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, up)
    return right, fwd, up


def _ground_coeffs(grid: DepthGrid) -> tuple[np.ndarray, np.ndarray]:
    """Metres across / ahead on the ground per metre of depth, per cell (rows, cols), cached."""
    rows, cols = grid.shape

    def make():
        right, fwd, _ = _frame(grid)
        xc, yc = _tangent(cols, grid.hfov_deg, False), _tangent(rows, grid.vfov_deg, False)
        x, y = xc[None, :], yc[:, None]
        return x * right[0] + y * right[1] + right[2], x * fwd[0] + y * fwd[1] + fwd[2]
    return _table(("ground", rows, cols, repr(grid.hfov_deg), repr(grid.vfov_deg),
                   repr(grid.camera_pitch_deg), repr(grid.camera_roll_deg)), make)


def _ground_points(grid: DepthGrid) -> np.ndarray:
    """lateral + 1j·ahead, metres, complex (rows, cols): each cell's centre ray at its distance in
    the ground plane (NaN where the distance is not finite)."""
    k_lat, k_ahead = _ground_coeffs(grid)
    z = np.where(np.isfinite(grid.distance), grid.distance, np.nan).astype(np.float64)
    lat = k_lat * z
    ahead = k_ahead * z
    return lat + 1j * ahead


_SURFACE_COS = math.cos(math.radians(20.0))   # steps this parallel continue one surface
_SURFACE_GROWTH = 3.0                         # ... when neither is over 3 times the other
_SURFACE_MIN_M = 0.05                         # shorter steps have no direction


def _continues(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Where ground steps ``u`` then ``v`` (complex, metres) run along one straight surface."""
    au, av = np.abs(u), np.abs(v)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = (u.real * v.real + u.imag * v.imag) / (au * av)
        return ((au > _SURFACE_MIN_M) & (av > _SURFACE_MIN_M) & (cos >= _SURFACE_COS)
                & (np.maximum(au, av) <= _SURFACE_GROWTH * np.minimum(au, av)))


def _ground_links(g: np.ndarray, src: np.ndarray, dst: np.ndarray, dcol: np.ndarray,
                  gap_m: float, around: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Which links between neighbouring cells (flat indices ``src`` → ``dst``, ``dcol`` columns
    to the right) may
    join one object in the ground plane ``g`` (complex, metres): points at most ``gap_m`` apart,
    or a step that continues the straight surface of the step before it or after it (a wall
    receding along the view, whose neighbouring cells lie farther apart than a body width the
    farther they are, while a gap beside a person is a turn away from the person's own surface).
    ``around``: each link's cell one step before ``src`` and one after ``dst`` (flat, -1 = off
    the grid), as :func:`_pairs` keeps them; else found here."""
    rows, cols = g.shape
    flat = g.reshape(-1)
    step = flat[dst] - flat[src]
    with np.errstate(invalid="ignore"):
        ok = np.abs(step) <= gap_m
    need = np.flatnonzero(~ok)
    if need.size and around is not None:
        s, e = src[need], dst[need]
        padded = np.append(flat, np.nan)                          # index -1: off the grid, NaN
        k, sn = need.size, step[need]          # both tests (the step before, after) in one pass
        both = _continues(np.concatenate([flat[s] - padded[around[0][need]], sn]),
                          np.concatenate([sn, padded[around[1][need]] - flat[e]]))
        ok[need] = both[:k] | both[k:]
    elif need.size:
        s, e, dc = src[need], dst[need], dcol[need]
        o = e - s

        def at(i, back):                                          # the cell one more step on, or NaN
            j = i - o if back else i + o
            inside = (j >= 0) & (j < rows * cols) & (j % cols == i % cols + (-dc if back else dc))
            out = np.full(i.size, np.nan, dtype=g.dtype)
            out[inside] = flat[j[inside]]
            return out
        ok[need] = (_continues(flat[s] - at(s, True), step[need])
                    | _continues(step[need], at(e, False) - flat[e]))
    return ok


def _tangent(n: int, fov_deg: float, edges: bool) -> np.ndarray:
    t = math.tan(math.radians(fov_deg) / 2.0)
    return (np.linspace(-1.0, 1.0, n + 1) if edges else (np.arange(n) + 0.5) / n * 2.0 - 1.0) * t


def find_objects(grid: DepthGrid, params: ObjectParams | None = None,
                 labels: np.ndarray | None = None) -> list[GridObject]:
    """The objects of ``grid`` with their properties, nearest first (see the module docstring).
    ``labels``: a segmentation already made by :func:`label_objects` with the same params."""
    if labels is None:
        labels, n = label_objects(grid, params)
    else:
        n = int(labels.max(initial=0))
    if n == 0:
        return []
    rows, cols = grid.shape
    right, fwd, up = _frame(grid)
    xc, yc = _tangent(cols, grid.hfov_deg, False), _tangent(rows, grid.vfov_deg, False)
    flat_lab = labels.reshape(-1)
    cells = np.flatnonzero(flat_lab)
    order = np.argsort(flat_lab[cells], kind="stable")
    cells = cells[order]
    lab = flat_lab[cells]
    starts = np.flatnonzero(np.r_[True, lab[1:] != lab[:-1]])
    r, c = np.divmod(cells, cols)
    z = grid.distance.reshape(-1)[cells].astype(np.float64)
    ray = np.stack([xc[c], yc[r], np.ones_like(z)], axis=1)             # (k, 3) camera coords, Z = 1
    lat, ahead, vert = ray @ right * z, ray @ fwd * z, ray @ up * z   # metres; vert relative to camera
    h = grid.camera_height_m
    height = vert + (0.0 if math.isnan(h) else h)
    # corner directions for the angular spans (independent of depth)
    xe, ye = _tangent(cols, grid.hfov_deg, True), _tangent(rows, grid.vfov_deg, True)
    corners = [np.stack([xe[c + i], ye[r + j], np.ones_like(z)], axis=1) for i in (0, 1) for j in (0, 1)]
    az_c = np.stack([np.degrees(np.arctan2(k @ right, k @ fwd)) for k in corners], axis=1)
    el_c = np.stack([np.degrees(np.arctan2(k @ up, np.hypot(k @ right, k @ fwd))) for k in corners], axis=1)
    bottom_edge = grid.height_span_m()[0].reshape(-1)[cells] if not math.isnan(h) else np.full(z.size, np.nan)
    red = lambda f, a: f.reduceat(a, starts)   # noqa: E731
    nearest = red(np.minimum, z)
    count = np.diff(np.r_[starts, z.size])
    m_lat, m_ahead = red(np.add, lat) / count, red(np.add, ahead) / count
    cell_w = nearest * 2.0 * math.tan(math.radians(grid.hfov_deg) / 2.0) / cols
    cell_h = nearest * 2.0 * math.tan(math.radians(grid.vfov_deg) / 2.0) / rows
    hole = grid.mask("hole").reshape(-1)[cells]
    out = []
    for i, s in enumerate(starts):
        e = s + count[i]
        norm = math.hypot(m_lat[i], m_ahead[i]) or 1.0
        nx, ny = m_ahead[i] / norm, -m_lat[i] / norm                   # perpendicular, to the right
        across = lat[s:e] * nx + ahead[s:e] * ny
        width = max(float(across.max() - across.min()), 0.5 * cell_w[i])
        hv = height[s:e]
        grounded = bool(not math.isnan(h) and np.nanmin(bottom_edge[s:e]) <= 0.0)
        bottom = 0.0 if grounded else float(hv.min())
        top = float(hv.max())
        out.append(GridObject(
            label=int(lab[s]), cells=cells[s:e].copy(), rows=r[s:e].copy(), cols=c[s:e].copy(),
            nearest_m=float(nearest[i]),
            azimuth_deg=math.degrees(math.atan2(m_lat[i], m_ahead[i])),
            azimuth_span_deg=(float(az_c[s:e].min()), float(az_c[s:e].max())),
            elevation_deg=float(np.degrees(np.arctan2(vert[s:e], np.hypot(lat[s:e], ahead[s:e]))).mean()),
            elevation_span_deg=(float(el_c[s:e].min()), float(el_c[s:e].max())),
            width_m=width, height_m=max(top - bottom, 0.5 * float(cell_h[i])),
            bottom_m=bottom if not math.isnan(h) else math.nan, top_m=top if not math.isnan(h) else math.nan,
            grounded=grounded, centroid_m=(float(m_lat[i]), float(m_ahead[i])), hole=bool(hole[s:e].all()),
            t=grid.t))
    return out


# --- tracking -----------------------------------------------------------------------------------
@dataclass
class _Track:
    id: int
    centroid: tuple[float, float]
    t: float


@dataclass
class Tracker:
    """Stable ids across frames (see the module docstring). Keep one per stream of frames."""

    params: TrackerParams = field(default_factory=TrackerParams)
    tracks: list = field(default_factory=list)
    next_id: int = 1

    def update(self, objects: Sequence[GridObject], t: float) -> list[GridObject]:
        """``objects`` of the frame at time ``t`` (s), each with its track's id, same order."""
        p = self.params
        self.tracks = [tr for tr in self.tracks if t - tr.t <= p.keep_s + 1e-9]
        ids = [0] * len(objects)
        if objects and self.tracks:
            oc = np.array([o.centroid_m for o in objects])
            tc = np.array([tr.centroid for tr in self.tracks])
            gate = p.gate_m + p.max_speed_mps * np.maximum(t - np.array([tr.t for tr in self.tracks]), 0.0)
            dist = np.hypot(oc[:, None, 0] - tc[None, :, 0], oc[:, None, 1] - tc[None, :, 1])
            dist[dist > gate[None, :]] = np.inf
            used_o, used_t = set(), set()
            for k in np.argsort(dist, axis=None, kind="stable"):
                i, j = divmod(int(k), len(self.tracks))
                if not math.isfinite(dist[i, j]):
                    break
                if i in used_o or j in used_t:
                    continue
                used_o.add(i)
                used_t.add(j)
                ids[i] = self.tracks[j].id
                self.tracks[j].centroid, self.tracks[j].t = objects[i].centroid_m, t
        for i, o in enumerate(objects):
            if ids[i] == 0:
                ids[i] = self.next_id
                self.next_id += 1
                self.tracks.append(_Track(ids[i], o.centroid_m, t))
        return [replace(o, id=ids[i]) for i, o in enumerate(objects)]
