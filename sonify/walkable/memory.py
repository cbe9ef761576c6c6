"""Memory while walking: an obstacle that leaves the view while it is being approached stays.

A camera on the chest loses a hanging sign over the top of its view about 1.6 m before the walker
reaches it, and a pole past the side of the view before it is passed; a guide does not forget
them. :class:`Memory` follows the obstacles of each frame (clusters of measured and ``UNSEEN``
footprints, linked where they lie within ``link_m`` of each other on the ground) from frame to
frame, and keeps one that stops being seen as a ``REMEMBERED`` footprint when

- it was seen in at least two frames, approaching at ``min_approach_mps`` or faster (its ``ahead``
  shrinking), and
- its predicted position is not wholly inside the view (if it were wholly in view and not seen,
  the evidence says it is gone, and it is forgotten).

Its position is carried forward at its approach speed (the least-squares slope of its ``ahead``
over the last second of sightings): ``ahead(t) = ahead + v·(t − t_seen)``
(lateral and heights unchanged). It is forgotten once it would have been reached (``ahead <= 0``)
or ``memory_s`` (3 s) after it was last seen.

Confirmation: an ``UNSEEN`` footprint (ground seen clear only up to it) counts only when the
previous frame showed one there too (within ``gate_m``), and one beyond ``far_m`` (3 m) only when
the two previous frames did, except on a stream's first frame: an unmatched patch of ground in a
frame or two is noise, a blank wall is there in every frame (felt one frame later, ~70-100 ms,
two frames later beyond 3 m, where the time to reach it is over 2 s).

What this assumes about the walker: the walker keeps walking straight, at the speed the obstacle
was approaching (the camera's heading does not turn much), for up to ``memory_s``. A walker who
stops or turns makes the remembered obstacle wrong for at most that long, on the side of warning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.walkable.space import OBSTACLE, REMEMBERED, UNSEEN, Footprints, ground_axes


@dataclass
class Track:
    """One obstacle followed on the ground (metres, seconds; ``v_mps`` < 0 = approaching)."""

    lat_lo: float
    lat_hi: float
    ahead: float
    h_lo: float
    h_hi: float
    t: float
    v_mps: float = 0.0
    seen: int = 1
    history: tuple = ()   # (t, ahead) of its recent sightings, for the approach speed

    def predicted(self, t: float) -> float:
        return self.ahead + self.v_mps * (t - self.t)


#: the approach speed is fitted over the sightings of the last this many seconds
HISTORY_S = 1.0
#: frames of UNSEEN footprints kept to confirm new ones against
CONFIRM_FRAMES = 2


class Memory:
    """See the module docstring. One per stream of frames (kept in the encoder's state)."""

    def __init__(self, memory_s: float = 3.0, min_approach_mps: float = 0.2, link_m: float = 0.5,
                 gate_m: float = 0.6, far_m: float = 3.0) -> None:
        for name, v in (("memory_s", memory_s), ("min_approach_mps", min_approach_mps), ("link_m", link_m),
                        ("gate_m", gate_m), ("far_m", far_m)):
            if not (math.isfinite(v) and v >= 0):
                raise ParameterError(f"walkable memory {name} = {v!r} is not allowed: must be >= 0")
        self.memory_s, self.min_approach_mps, self.link_m, self.gate_m = memory_s, min_approach_mps, link_m, gate_m
        self.far_m = far_m
        self.tracks: list[Track] = []
        self.t: float | None = None
        self._unseen: list[np.ndarray] = []   # (lat_lo, lat_hi, ahead) of the last frames' UNSEEN footprints

    # --- clusters of one frame -----------------------------------------------------------------
    def clusters(self, grid: DepthGrid, fp: Footprints) -> list[Track]:
        """The obstacles of one frame: measured and unseen footprints of neighbouring cells (8
        neighbours) linked where their segments lie within ``link_m`` on the ground."""
        sel = np.flatnonzero((fp.kind == OBSTACLE) | (fp.kind == UNSEEN))
        if sel.size == 0:
            return []
        rows, cols = grid.shape
        where = np.full(rows * cols, -1, np.int64)
        where[fp.cell[sel]] = np.arange(sel.size)
        r, c = np.divmod(fp.cell[sel], cols)
        a_list, b_list = [], []
        for dr, dc in ((0, 1), (1, -1), (1, 0), (1, 1)):
            rr, cc = r + dr, c + dc
            ok = (rr < rows) & (cc >= 0) & (cc < cols)
            j = np.full(sel.size, -1, np.int64)
            j[ok] = where[rr[ok] * cols + cc[ok]]
            i = np.flatnonzero(j >= 0)
            a_list.append(i)
            b_list.append(j[i])
        a, b = np.concatenate(a_list), np.concatenate(b_list)
        fa, fb = sel[a], sel[b]
        gap = np.maximum(0.0, np.maximum(fp.lat_lo[fa], fp.lat_lo[fb]) - np.minimum(fp.lat_hi[fa], fp.lat_hi[fb]))
        link = (gap <= self.link_m) & (np.abs(fp.ahead[fa] - fp.ahead[fb]) <= self.link_m)
        labels = _components(sel.size, a[link], b[link])
        order = np.argsort(labels, kind="stable")
        m = sel[order]
        starts = np.flatnonzero(np.r_[True, np.diff(labels[order]) != 0])
        lat_lo = np.minimum.reduceat(fp.lat_lo[m], starts)
        lat_hi = np.maximum.reduceat(fp.lat_hi[m], starts)
        ahead = np.minimum.reduceat(fp.ahead[m], starts)
        h_lo = np.fmin.reduceat(fp.h_lo[m], starts)   # fmin/fmax: NaN (no pose) only where every height is
        h_hi = np.fmax.reduceat(fp.h_hi[m], starts)
        return [Track(float(a_), float(b_), float(c_), float(d_), float(e_), grid.t)
                for a_, b_, c_, d_, e_ in zip(lat_lo, lat_hi, ahead, h_lo, h_hi)]

    # --- one frame -------------------------------------------------------------------------------
    def update(self, grid: DepthGrid, fp: Footprints) -> Footprints:
        """Follow this frame's obstacles; returns ``fp`` plus the remembered footprints."""
        t = grid.t
        if self.t is None or t <= self.t:  # a new stream (or one that went back in time): start again
            self.tracks = []
        fp = self.confirmed(grid, fp)
        now = self.clusters(grid, fp)
        kept: list[Track] = []
        used = set()
        pairs = []
        for k, tr in enumerate(self.tracks):
            pred = tr.predicted(t)
            for j, c in enumerate(now):
                overlap = min(tr.lat_hi, c.lat_hi) - max(tr.lat_lo, c.lat_lo)
                da = abs(c.ahead - pred)
                if overlap > -self.gate_m and da <= self.gate_m + 0.1 * max(pred, 0.0):
                    pairs.append((da + max(0.0, -overlap), k, j))
        matched_tracks = set()
        for _, k, j in sorted(pairs):
            if k in matched_tracks or j in used:
                continue
            matched_tracks.add(k)
            used.add(j)
            tr, c = self.tracks[k], now[j]
            c.history = tuple(h for h in tr.history if t - h[0] <= HISTORY_S) + ((t, c.ahead),)
            c.v_mps = _slope(c.history, tr.v_mps)
            c.seen = tr.seen + 1
            kept.append(c)
        for j, c in enumerate(now):
            if j not in used:
                c.history = ((t, c.ahead),)
                kept.append(c)
        remembered = []
        for k, tr in enumerate(self.tracks):
            if k in matched_tracks:
                continue
            pred = tr.predicted(t)
            if (tr.seen < 2 or tr.v_mps > -self.min_approach_mps or t - tr.t > self.memory_s + 1e-9 or pred <= 0
                    or self.wholly_in_view(grid, tr, pred)):
                continue
            kept.append(tr)
            remembered.append((tr, pred))
        self.tracks = kept
        if not remembered:
            return fp
        h = grid.camera_height_m
        lat_lo = np.array([tr.lat_lo for tr, _ in remembered])
        lat_hi = np.array([tr.lat_hi for tr, _ in remembered])
        ahead = np.array([p for _, p in remembered])
        h_lo = np.array([tr.h_lo for tr, _ in remembered])
        h_hi = np.array([tr.h_hi for tr, _ in remembered])
        near_lat = np.where((lat_lo < 0) & (lat_hi > 0), 0.0, np.minimum(np.abs(lat_lo), np.abs(lat_hi)))
        dh = np.where(np.isfinite(h_lo) & math.isfinite(h), np.clip(h, h_lo, h_hi) - h, 0.0)
        mem = Footprints(lat_lo=lat_lo, lat_hi=lat_hi, ahead=ahead, h_lo=h_lo, h_hi=h_hi,
                         range_m=np.sqrt(near_lat ** 2 + ahead ** 2 + dh ** 2),
                         kind=np.full(len(remembered), REMEMBERED, np.int8),
                         cell=np.full(len(remembered), -1, np.int64), depth_m=np.full(len(remembered), np.nan))
        return Footprints.concat([fp, mem])

    def confirmed(self, grid: DepthGrid, fp: Footprints) -> Footprints:
        """:meth:`confirm` alone, for a caller that needs no tracking (a sound preset): keeps the
        stream's clock and knows its first frame."""
        first = self.t is None or grid.t <= self.t
        if first:
            self._unseen = []
        self.t = grid.t
        return self.confirm(fp, first)

    def confirm(self, fp: Footprints, first: bool = False) -> Footprints:
        """``fp`` without the ``UNSEEN`` footprints that the previous frames did not also show
        within ``gate_m``: one look back for a near one, two for one beyond ``far_m`` (a patch of
        far ground that the noise of a frame or two left unmatched is not an obstacle; a blank wall
        is there in every frame). On a stream's first frame everything counts."""
        idx = np.flatnonzero(fp.kind == UNSEEN)
        now = np.stack([fp.lat_lo[idx], fp.lat_hi[idx], fp.ahead[idx]], axis=1)
        history, self._unseen = self._unseen, (self._unseen + [now])[-CONFIRM_FRAMES:]
        if idx.size == 0 or first:
            return fp
        g = self.gate_m
        looks = np.zeros(idx.size, np.int64)
        for prev in history[::-1]:
            if len(prev):
                looks += ((fp.lat_lo[idx, None] <= prev[None, :, 1] + g) & (fp.lat_hi[idx, None] >= prev[None, :, 0] - g)
                          & (np.abs(fp.ahead[idx, None] - prev[None, :, 2]) <= g)).any(axis=1)
        need = np.where(fp.ahead[idx] > self.far_m, 2, 1)
        keep = np.ones(len(fp), bool)
        keep[idx[looks < np.minimum(need, len(history))]] = False
        return fp if keep.all() else fp.take(keep)

    @staticmethod
    def wholly_in_view(grid: DepthGrid, tr: Track, ahead: float) -> bool:
        """Whether every corner of the track's box at ``ahead`` projects inside the image, at
        least one cell from its edges."""
        h = grid.camera_height_m
        if not (math.isfinite(h) and math.isfinite(tr.h_lo) and not math.isnan(tr.h_hi)):
            return True  # without heights there is no telling: do not remember blindly
        right, fwd, up = ground_axes(grid.camera_pitch_deg, grid.camera_roll_deg)
        # a margin of one cell: a track's edges are known to a cell, so a box whose edge lies in the
        # outermost cells may already be out of view
        th = math.tan(math.radians(grid.hfov_deg / 2 - grid.hfov_deg / grid.cols))
        tv = math.tan(math.radians(grid.vfov_deg / 2 - grid.vfov_deg / grid.rows))
        top = min(tr.h_hi, tr.h_lo + 5.0)  # a surface that went on above the view: its part near the view
        for lat in (tr.lat_lo, tr.lat_hi):
            for z in (tr.h_lo, top):
                p = lat * right + ahead * fwd + (z - h) * up
                if p[2] <= 1e-3 or abs(p[0] / p[2]) > th or abs(p[1] / p[2]) > tv:
                    return False
        return True


def _slope(history, fallback: float) -> float:
    """The approach speed (m/s) as the least-squares slope of ahead over time in ``history``
    (at least 0.1 s of it; else ``fallback``), within ±5 m/s."""
    if len(history) < 2 or history[-1][0] - history[0][0] < 0.1:
        return fallback
    n = len(history)
    tm = sum(h[0] for h in history) / n
    ym = sum(h[1] for h in history) / n
    num = sum((h[0] - tm) * (h[1] - ym) for h in history)
    den = sum((h[0] - tm) ** 2 for h in history)
    return max(-5.0, min(5.0, num / den))


def _components(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Connected-component labels 0..k-1 of ``n`` nodes linked by the edges (a[i], b[i]): the
    smallest node index spreads along the edges until nothing changes (a few passes on a grid)."""
    label = np.arange(n)
    while a.size:
        m = np.minimum(label[a], label[b])
        before = label.copy()
        np.minimum.at(label, a, m)
        np.minimum.at(label, b, m)
        label = label[label]  # pointer jumping: follow each label to its own label
        if np.array_equal(label, before):
            break
    return np.unique(label, return_inverse=True)[1]
