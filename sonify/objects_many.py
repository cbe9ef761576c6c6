"""Objects in many DepthGrids at once: :func:`sonify.objects.label_objects` for a chunk of frames.

``label_objects_many(grids, params) -> (labels, n)``: ``labels`` int32 (frames, rows, cols) and
``n`` int64 (frames,), each frame's exactly what ``label_objects(grid, params)`` gives for it
(tests/test_objects.py holds them equal on random grids and grid sequences). For an offline
render's chunk of frames (an encoder's ``encode_many``, docs/encoders.md): one segmentation of
F frames costs a few times one frame's, not F times.

How: the same links as one frame and a union-find (:func:`_roots`), over F·N nodes (N cells per frame),
frame f's cells at f·N .. f·N + N - 1 and its neighbour pairs (and the cells one step before and
after them, for the ground test) offset by f·N. Every test on a link is elementwise (the same
float32 / float64 operations on the same values), frames share no link, and a component's root is
its smallest node (unique whatever the order of the hooking), so each frame's components are its
own; the labels are then ordered within each frame by nearest distance, ties in scan order, as
one frame orders them. Grids of different shapes, fields of view or poses are labelled one by one.

A leaf module (it imports only :mod:`sonify.objects`, :mod:`sonify.grid`, plus numpy).
"""

from __future__ import annotations

import math
import struct
from typing import Sequence

import numpy as np

from sonify.grid import DepthGrid
from sonify.objects import ObjectParams, _continues, _ground_coeffs, _pairs, label_objects


_PACK = struct.Struct("<4d").pack


def geometry(grid: DepthGrid) -> tuple:
    """What frames must share to be segmented together: shape, field of view and pose (by their
    bits, so that NaN and -0.0 are told apart, as the segmentation's own tables are keyed by
    ``repr``; two NaNs of different payloads only make two runs)."""
    return (grid.shape, _PACK(grid.hfov_deg, grid.vfov_deg, grid.camera_pitch_deg, grid.camera_roll_deg))


def label_objects_many(grids: Sequence[DepthGrid], params: ObjectParams | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(labels, n) of every grid, as :func:`sonify.objects.label_objects` (module docstring)."""
    p = params or ObjectParams()
    grids = list(grids)
    if not grids:
        return np.zeros((0, 0, 0), np.int32), np.zeros(0, np.int64)
    # a frame whose arrays are the very ones of an earlier frame of the chunk, at the same geometry
    # (a still scene re-timed), is that frame's segmentation
    seen: dict = {}
    geos = [geometry(g) for g in grids]
    which = [seen.setdefault((id(g.distance), id(g.masks.get("hole")), k), len(seen)) for g, k in zip(grids, geos)]
    if len(seen) < len(grids):
        first = {k: i for i, k in reversed(list(enumerate(which)))}
        labels, n = label_objects_many([grids[first[k]] for k in range(len(seen))], p)
        return labels[which], n[which]
    if len(grids) == 1 or any(k != geos[0] for k in geos[1:]):
        if any(g.shape != grids[0].shape for g in grids):
            raise ValueError("label_objects_many: grids of different shapes")
        done = [label_objects(g, p) for g in grids]
        return np.stack([x[0] for x in done]), np.array([x[1] for x in done], np.int64)
    return _segment_many(grids, p)


_CHUNK_PAIRS: dict = {}   # per (rows, cols, connectivity, frames): the pairs of all frames (_chunk_pairs)


def _chunk_pairs(rows: int, cols: int, connectivity: int, nf: int) -> tuple[np.ndarray, ...]:
    """:func:`sonify.objects._pairs` for ``nf`` frames side by side: frame f's pairs (and the cells
    before and after them, -1 off the grid) offset by f·rows·cols, frame after frame; cached."""
    key = (rows, cols, connectivity, nf)
    v = _CHUNK_PAIRS.get(key)
    if v is None:
        src, dst, off, before, after = _pairs(rows, cols, connectivity)
        base = (np.arange(nf) * rows * cols)[:, None]
        v = ((src[None, :] + base).reshape(-1), (dst[None, :] + base).reshape(-1),
             np.broadcast_to(off[None, :], (nf, off.size)).reshape(-1),
             np.where(before[None, :] >= 0, before[None, :] + base, -1).reshape(-1),
             np.where(after[None, :] >= 0, after[None, :] + base, -1).reshape(-1))
        for a in v:
            a.setflags(write=False)
        if len(_CHUNK_PAIRS) >= 16:
            _CHUNK_PAIRS.pop(next(iter(_CHUNK_PAIRS)))
        _CHUNK_PAIRS[key] = v
    return v


def _roots(n: int, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """:func:`sonify.objects._components` (each node's root: the smallest node of its component),
    cheaper over a chunk's thousands of nodes: each round hooks the larger root of every edge still
    joining two onto the smaller by plain assignment (any of the candidates may win: each points to
    a smaller node of a neighbouring tree, so no cycle forms) instead of a ``minimum.at``, and
    drops the edges already joined. A component ends with one root, its smallest node (which
    nothing can hook lower), whichever the hooking order: the same roots as ``_components``."""
    root = np.arange(n)
    rs, rd = src, dst                        # (every node its own root at first)
    while src.size:
        apart = rs != rd
        if not apart.any():
            break
        rs, rd, src, dst = rs[apart], rd[apart], src[apart], dst[apart]
        root[np.maximum(rs, rd)] = np.minimum(rs, rd)
        jumped = root[root]
        while not (jumped == root).all():
            root = jumped
            jumped = root[root]
        rs, rd = root[src], root[dst]
    return root


def _ground_links_at(flat: np.ndarray, src: np.ndarray, dst: np.ndarray, sel: np.ndarray, gap_m: float,
                     before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """:func:`sonify.objects._ground_links` (with ``around``) of the links ``sel`` of ``src`` →
    ``dst`` on the ground points ``flat`` (complex, metres, flat): the same operations on the same
    values, but the cells one step before and after are gathered only for the links the gap test
    leaves open (most pass it), not for every link first."""
    a, b = src[sel], dst[sel]
    step = flat[b] - flat[a]
    with np.errstate(invalid="ignore"):
        ok = np.abs(step) <= gap_m
    need = np.flatnonzero(~ok)
    if need.size:
        at = sel[need]
        padded = np.append(flat, np.nan)                          # index -1: off the grid, NaN
        k, sn = need.size, step[need]          # both tests (the step before, after) in one pass
        both = _continues(np.concatenate([flat[a[need]] - padded[before[at]], sn]),
                          np.concatenate([sn, padded[after[at]] - flat[b[need]]]))
        ok[need] = both[:k] | both[k:]
    return ok


def _segment_many(grids: list[DepthGrid], p: ObjectParams) -> tuple[np.ndarray, np.ndarray]:
    g0 = grids[0]
    rows, cols = g0.shape
    nf, nc = len(grids), rows * cols
    d = np.stack([g.distance for g in grids])                        # float32 (F, rows, cols)
    fd = d.reshape(-1)
    s, e, off, before, after = _chunk_pairs(rows, cols, p.connectivity, nf)
    da, db = fd[s], fd[e]
    with np.errstate(invalid="ignore"):  # a non-finite end fails the step test itself (NaN or inf > tol)
        ok = np.abs(da - db) <= p.abs_tol_m + p.rel_tol * np.minimum(da, db)
    if any("hole" in g.masks for g in grids):               # (without holes every pair agrees)
        fh = np.stack([g.mask("hole") for g in grids]).reshape(-1)
        ok &= fh[s] == fh[e]
    if math.isfinite(p.ground_gap_m) and ok.any():
        k_lat, k_ahead = _ground_coeffs(g0)
        z = np.where(np.isfinite(d), d, np.nan).astype(np.float64)
        g = (k_lat * z + 1j * (k_ahead * z)).reshape(nf * rows, cols)  # each frame's ground points
        sel = np.flatnonzero(ok)
        ok[sel] = _ground_links_at(g.reshape(-1), s, e, sel, p.ground_gap_m, before, after)
    s, e = s[ok], e[ok]
    root = _roots(nf * nc, s, e)
    keep = np.isfinite(fd)
    rk = root[keep]
    counts = np.bincount(rk, minlength=nf * nc)
    nearest = np.full(nf * nc, np.inf)
    np.minimum.at(nearest, rk, fd[keep].astype(np.float64))   # (exact; float32 takes a slow path)
    roots = np.flatnonzero(counts >= p.min_cells)
    frame = roots // nc
    roots = roots[np.lexsort((roots, nearest[roots], frame))]   # per frame: nearest first, ties in scan order
    frame = roots // nc
    n = np.bincount(frame, minlength=nf).astype(np.int64)
    first = np.concatenate([[0], np.cumsum(n)[:-1]])
    new = np.zeros(nf * nc, np.int32)
    new[roots] = (np.arange(roots.size) - first[frame] + 1).astype(np.int32)
    labels = np.zeros(nf * nc, np.int32)
    labels[keep] = new[rk]
    return labels.reshape(nf, rows, cols), n
