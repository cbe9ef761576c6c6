"""Ground plane in (u, v, D) by RANSAC, constrained by the camera's mounting prior, tracked.

In the rectified matching image a flat ground is a plane in (u, v, D) with D = d + doffs the
effective disparity: D = a·(u − cx) + b·(v − cy) + c, and (a, b, c) give back the camera's height
above the plane and its pitch and roll (:func:`stereo.geometry.plane_pose`). Camera roll (a body-
worn camera rolls) only tilts the plane in u, so no roll-free v-disparity assumption is made.

A frontal wall is also a plane in (u, v, D) (∂D/∂v ≈ 0) and an unconstrained RANSAC takes it for the
ground; small ground patches between obstacles get outvoted. So every hypothesis must agree with
the mounting prior (height within ±``height_tolerance``·h, pitch within ±``pitch_tolerance_deg``,
|roll| ≤ ``max_roll_deg``); among the well-supported hypotheses the lowest surface (largest
height) wins (a table top or a step up is a plane too); the previous frame's plane and the prior
plane itself are always candidates, and the previous plane is held for ``hold_frames`` frames when
nothing is found. Between full searches (every ``search_every`` frames, or sooner when the tracked
plane explains less than 80 % of what it did at the last search) the previous plane is only
refined on its inliers: that is what "tracked between frames" costs, ≈ 0.2 ms instead of ≈ 0.8.

A plausible plane can still cross other surfaces: where a near wall hides most of the ground, a
plane through the wall's base and a strip of far ground won with twice the inliers of the real
ground (measured: 24 cm too low, and the wall's bottom row of cells, up to 32 cm high at 1.5 m,
called ground and free; 30 random street scenes: height off by up to 0.36 m, pitch by up to 9.8°,
up to 99 % of the "ground" pixels on objects). So a sample counts as a plane's inlier only where
the surface's own ∂D/∂v (measured over ±2 sample rows) agrees with the plane's within half its
rate: after that, over the same scenes, height within 2 cm, pitch within 0.25°, and under 1 % of
ground pixels on objects; a scene whose ground is hidden gets no plane (nothing is ground), not a
wrong one.

A pixel is ground when its 3-D point lies within ``tolerance_m`` (the seed's 15 cm) of the plane:
a point at depth Z on a ray that meets the plane at depth Z_g is h·(1 − Z/Z_g) = h·(1 − D_g/D)
above it, so |D − D_g| ≤ (tol/h)·D, widened to ``noise_px`` where the disparity's own noise is
larger. A pixel where the ground is expected (D_g > 0, within range) but which is more than
``hole_depth_m`` *below* the plane is a hole (a kerb down, a trench): a negative obstacle, but
only where the ground itself lies within the matcher's disparity range (``d_near``): ground nearer
than the nearest searchable depth (the shoe camera's first half metre) cannot be matched, and
its wrong, too-small matches are not a drop (they made 8-14 false hole cells a frame on a flat
floor at the LeChal mount).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from sonify.grid import GROUND_FRACTION, ground_clear
from sonify.stereo.geometry import MatchGeometry, plane_pose
from sonify.stereo.grid import cell_edges


@dataclass(frozen=True)
class GroundSettings:
    enabled: bool = True
    tolerance_m: float = 0.15
    noise_px: float = 0.4
    hole_depth_m: float = 0.15
    d_near: float = float("inf")   # the largest effective disparity the matcher searches
    height_tolerance: float = 0.35
    pitch_tolerance_deg: float = 15.0
    max_roll_deg: float = 30.0
    iterations: int = 64
    sample_stride: int = 6
    tracked_iterations: int = 16
    min_inlier_fraction: float = 0.03
    hold_frames: int = 5
    search_every: int = 5
    adaptive_noise: bool = False
    seed: int = 0


@dataclass(frozen=True)
class GroundResult:
    plane: np.ndarray | None        # (a, b, c) or None when no ground is known
    ground: np.ndarray              # bool (H, W): pixels on the ground (safe)
    hole: np.ndarray                # bool (H, W): pixels well below the ground (negative obstacle)
    height_m: float = float("nan")
    pitch_deg: float = float("nan")
    roll_deg: float = float("nan")
    source: str = "none"            # "fit" (full search), "tracked", "held", "none"


class GroundTracker:
    """Fits the ground in each frame, keeping the last plane between frames."""

    def __init__(self, geo: MatchGeometry, settings: GroundSettings, height_m: float, pitch_deg: float) -> None:
        self.geo = geo
        self.s = settings
        self.height_m = float(height_m)
        self.pitch_deg = float(pitch_deg)
        self.prior = geo.ground_plane(height_m, pitch_deg)
        self.rng = np.random.default_rng(settings.seed)
        h, w = geo.height, geo.width
        self.up = (np.arange(w, dtype=np.float32) - np.float32(geo.cx))[None, :]
        self.vp = (np.arange(h, dtype=np.float32) - np.float32(geo.cy))[:, None]
        st = max(1, settings.sample_stride)
        self.stride = st
        vv, uu = np.mgrid[st // 2:h:st, st // 2:w:st]
        self.sample_rc = (vv.ravel(), uu.ravel())
        self._u_samples = self.up[0, self.sample_rc[1]].astype(np.float64)
        self._v_samples = self.vp[self.sample_rc[0], 0].astype(np.float64)
        self.previous: np.ndarray | None = None
        self.missed = 0
        self._ref_pose = None
        self.since_search = 0
        self.search_score = 0.0

    def reset(self) -> None:
        self.previous = None
        self.missed = 0
        self.since_search = 0
        self.search_score = 0.0
        self.rng = np.random.default_rng(self.s.seed)

    # --- hypothesis checks ------------------------------------------------------------------------
    def plausible(self, planes: np.ndarray, pose=None) -> np.ndarray:
        h, pitch, roll = plane_pose(self.geo, planes) if pose is None else pose
        s = self.s
        with np.errstate(invalid="ignore"):
            return ((np.abs(h - self.height_m) <= s.height_tolerance * self.height_m)
                    & (np.abs(pitch - self.pitch_deg) <= s.pitch_tolerance_deg)
                    & (np.abs(roll) <= s.max_roll_deg))

    def _inliers(self, planes: np.ndarray, u: np.ndarray, v: np.ndarray, D: np.ndarray, gv: np.ndarray,
                 with_score: bool = False, h: np.ndarray | None = None):
        """(K, N) inlier flags of N points for K planes (and the MSAC score per plane: each inlier
        counts 1 − (residual/tolerance)², so a plane that only grazes other surfaces scores low)."""
        if h is None:
            h = plane_pose(self.geo, planes)[0]
        Dg = planes[:, 0:1] * u[None] + planes[:, 1:2] * v[None] + planes[:, 2:3]
        tol = np.maximum((self.s.tolerance_m / h)[:, None] * D[None], self.s.noise_px)
        r = np.abs(D[None] - Dg) / tol
        inl = (Dg > 0) & (r <= 1.0)
        # ``gv``: each sample's own ∂D/∂v (:meth:`_vertical_gradient`). The surface there must rise
        # in disparity down the image as the plane does (within half its rate): a frontal wall
        # (∂D/∂v ≈ 0) the plane merely crosses lends no inliers. NaN (no gradient) is no evidence.
        b = planes[:, 1:2]
        with np.errstate(invalid="ignore"):
            inl &= ~(np.abs(gv[None] - b) > 0.5 * np.abs(b))
        if not with_score:
            return inl
        return inl, np.where(inl, 1.0 - r * r, 0.0).sum(axis=1)

    def fit(self, D: np.ndarray, valid: np.ndarray, d_far: float = 0.0) -> GroundResult:
        """Classify pixels of the effective-disparity image ``D`` (match px; NaN/invalid where not
        ``valid``); ``d_far`` is the effective disparity of the max range (farther = not a hole)."""
        H, W = D.shape
        empty = np.zeros((H, W), dtype=bool)
        if not self.s.enabled:
            return GroundResult(None, empty, empty.copy())
        r, c = self.sample_rc
        s0, st = self.stride // 2, self.stride      # the sample grid as strided views (= D[r, c])
        Dsub = D[s0::st, s0::st].ravel()
        ok = valid[s0::st, s0::st].ravel() & (Dsub > 0)
        u = self._u_samples[ok]
        v = self._v_samples[ok]
        Ds = Dsub[ok].astype(np.float64)
        gv = self._vertical_gradient(D, valid, s0, st)[ok]
        n = Ds.size
        plane = None
        source = "none"
        min_inliers = max(20, int(self.s.min_inlier_fraction * r.size))
        if n >= 20 and self.previous is not None and self.missed == 0 and self.since_search < self.s.search_every:
            plane = self._track(u, v, Ds, gv, min_inliers)
            if plane is not None:
                source = "tracked"
                self.since_search += 1
        if plane is None and n >= 20:
            self.since_search = 0
            cands = [self.prior[None]]
            if self.previous is not None:
                cands.append(self.previous[None])
            k = self.s.tracked_iterations if self.previous is not None and self.missed == 0 else self.s.iterations
            if k > 0:
                idx = self.rng.integers(0, n, size=(k, 3))
                A = np.stack([u[idx], v[idx], np.ones((k, 3))], axis=2)
                det = np.linalg.det(A)
                good = np.abs(det) > 1e-6
                if np.any(good):
                    sol = np.linalg.solve(A[good], Ds[idx][good][..., None])[..., 0]
                    cands.append(sol)
            planes = np.concatenate(cands, axis=0)
            pose = plane_pose(self.geo, planes)
            keep = self.plausible(planes, pose)
            planes = planes[keep]
            pose = tuple(x[keep] for x in pose)
            if planes.shape[0]:
                inl, score = self._inliers(planes, u, v, Ds, gv, with_score=True, h=pose[0])
                score = score * self._pose_weight(planes, pose=pose)
                counts = inl.sum(axis=1)
                best = counts.max()
                if best >= min_inliers:
                    order = self._ranked(planes, score, pose)
                    for pick in order[:3]:
                        plane = self._confirm(planes[pick], inl[pick], u, v, Ds, gv)
                        if plane is not None:
                            source = "fit"
                            self.search_score = float(self._inliers(plane[None], u, v, Ds, gv, with_score=True)[1][0])
                            break
        if plane is None and self.previous is not None and self.missed < self.s.hold_frames:
            plane = self.previous
            source = "held"
            self.missed += 1
        elif plane is not None:
            self.missed = 0
        else:
            self.previous = None
        if plane is None:
            return GroundResult(None, empty, empty.copy())
        self.previous = plane
        floor = self._noise_floor(plane, D, valid) if self.s.adaptive_noise else None
        return self.classify(plane, D, valid, d_far, source, floor)

    def _vertical_gradient(self, D: np.ndarray, valid: np.ndarray, s0: int, st: int) -> np.ndarray:
        """Per sample of the strided grid (flattened like ``D[s0::st, s0::st]``): ∂D/∂v in px per
        row, from the samples ``2·st`` rows above and below (one-sided at the image's top and
        bottom); NaN where either end is not valid. The ground's rate is about B/h whatever the
        focal length (≈ 0.05 px/row for 63 mm at 1.2 m): over 4·st rows that is > 1 px, several
        times the refined disparity's noise, while a frontal surface gives ≈ 0."""
        H = D.shape[0]
        k = 2 * st
        rows = np.arange(s0, H, st)
        lo, hi = np.clip(rows - k, 0, H - 1), np.clip(rows + k, 0, H - 1)
        cols = slice(s0, None, st)
        a, b = D[lo, cols], D[hi, cols]
        ok = valid[lo, cols] & valid[hi, cols] & (hi > lo)[:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            g = np.where(ok, (b - a) / np.maximum(hi - lo, 1)[:, None], np.nan)
        return g.ravel().astype(np.float64)

    def _track(self, u: np.ndarray, v: np.ndarray, Ds: np.ndarray, gv: np.ndarray, min_inliers: int) -> np.ndarray | None:
        """The cheap path between full searches: the previous plane, refined once on its inliers,
        kept while it explains nearly as much as at the last full search (else: search again)."""
        prev = self.previous
        inl, score = self._inliers(prev[None], u, v, Ds, gv, with_score=True)
        if inl[0].sum() < min_inliers or score[0] < 0.8 * self.search_score:
            return None
        refit = self._refine(u[inl[0]], v[inl[0]], Ds[inl[0]])
        if refit is not None and self.plausible(refit[None])[0]:
            _, rscore = self._inliers(refit[None], u, v, Ds, gv, with_score=True)
            if rscore[0] * self._pose_weight(refit[None], ref=prev)[0] > score[0]:
                return refit
        return prev

    def _confirm(self, plane: np.ndarray, sel: np.ndarray, u: np.ndarray, v: np.ndarray,
                 Ds: np.ndarray, gv: np.ndarray) -> np.ndarray | None:
        """Least-squares refinement on the hypothesis' inliers. The refit must itself be a plausible
        ground: the inliers a frontal wall lends to a ground-like plane (a band of rows at constant
        disparity) refit to a vertical plane and are rejected. Further refits are kept while their
        MSAC score, weighted by the pose change from the hypothesis, improves (a refit must not
        slide from the ground onto the base of a wall)."""
        refit = self._refine(u[sel], v[sel], Ds[sel])
        if refit is None or not self.plausible(refit[None])[0]:
            return None
        _, base = self._inliers(plane[None], u, v, Ds, gv, with_score=True)
        best, best_score = plane, base[0]
        for _ in range(2):
            rin, rscore = self._inliers(refit[None], u, v, Ds, gv, with_score=True)
            if rscore[0] * self._pose_weight(refit[None], ref=plane)[0] <= best_score:
                break
            best, best_score = refit, rscore[0]
            refit = self._refine(u[rin[0]], v[rin[0]], Ds[rin[0]])
            if refit is None or not self.plausible(refit[None])[0]:
                break
        return best

    def _pose_weight(self, planes: np.ndarray, ref: np.ndarray | None = None, pose=None) -> np.ndarray:
        """A soft preference for the expected pose (the previous frame's plane when tracking, else
        the mounting prior): a small ground patch at the foot of a wall fits many tilted planes
        within 15 cm, and the one that also grazes the wall's base must not win."""
        if ref is None:
            ref = self.previous if self.previous is not None else self.prior
            if self._ref_pose is None or self._ref_pose[0] is not ref:
                self._ref_pose = (ref, tuple(float(x) for x in plane_pose(self.geo, ref)))
            h0, p0, r0 = self._ref_pose[1]
        else:
            h0, p0, r0 = (float(x) for x in plane_pose(self.geo, ref))
        h, p, r = plane_pose(self.geo, planes) if pose is None else pose
        z = ((h - h0) / (0.25 * h0)) ** 2 + ((p - p0) / 6.0) ** 2 + ((r - r0) / 10.0) ** 2
        return np.exp(-0.5 * np.nan_to_num(z, nan=1e6))

    def _ranked(self, planes: np.ndarray, counts: np.ndarray, pose=None) -> list[int]:
        """Candidates best first: by score, except that the lowest of the roughly parallel, well
        supported planes goes first (see :meth:`_lowest`)."""
        order = [int(i) for i in np.argsort(-counts)]
        low = self._lowest(planes, counts, pose)
        return [low] + [i for i in order if i != low]

    def _lowest(self, planes: np.ndarray, counts: np.ndarray, pose=None) -> int:
        """The best-supported plane, unless a roughly parallel plane (normals within 6°) with at
        least half its support lies clearly lower (a table top, a raised platform, a step up
        is a plane too: the ground is the lowest one)."""
        best = int(np.argmax(counts))
        h, pitch, roll = plane_pose(self.geo, planes) if pose is None else pose
        n = np.stack([np.sin(np.radians(roll)) * np.cos(np.radians(pitch)),
                      np.cos(np.radians(roll)) * np.cos(np.radians(pitch)), np.sin(np.radians(pitch))], axis=-1)
        parallel = n @ n[best] >= np.cos(np.radians(6.0))
        lower = parallel & (counts >= 0.5 * counts[best]) & (h > h[best] + 2 * self.s.tolerance_m)
        if np.any(lower):
            return int(np.argmax(np.where(lower, h, -np.inf)))
        return best

    @staticmethod
    def _refine(u: np.ndarray, v: np.ndarray, D: np.ndarray) -> np.ndarray | None:
        if D.size < 3:
            return None
        A = np.stack([u, v, np.ones_like(u)], axis=1)
        try:
            sol, *_ = np.linalg.lstsq(A, D, rcond=None)
        except np.linalg.LinAlgError:
            return None
        return sol

    def _noise_floor(self, plane: np.ndarray, D: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """Per image row (H, 1): the disparity tolerance the measurement noise itself needs on this
        ground, 2σ of the residuals of the sampled ground pixels in that row band (σ from the median
        absolute residual), never below ``noise_px`` and at most 0.75 px. Far away, where 15 cm is
        less than the matcher's noise, the ground would otherwise turn into a field of obstacles;
        there an obstacle must stand out of the noise to be seen (it is, as it comes nearer)."""
        H = D.shape[0]
        st = self.stride
        r, c = self.sample_rc
        ok = valid[r, c]
        rr, cc = r[ok], c[ok]
        Dg = plane[0] * self.up[0, cc] + plane[1] * self.vp[rr, 0] + plane[2]
        res = np.abs(D[rr, cc] - Dg)
        h = float(plane_pose(self.geo, plane)[0])
        near = (Dg > 0) & (res <= np.maximum(3 * self.s.tolerance_m / h * Dg, 3 * self.s.noise_px))
        band = rr[near] // (2 * st)                       # bands of two sampled rows
        nb = H // (2 * st) + 1
        cnt = np.bincount(band, minlength=nb)
        order = np.lexsort((res[near], band))             # residuals sorted within each band
        start = np.concatenate([[0], np.cumsum(cnt)[:-1]])
        med = res[near][order][np.minimum(start + cnt // 2, max(order.size - 1, 0))] if order.size else np.zeros(nb)
        sigma = np.where(cnt >= 8, 1.4826 * med, 0.0)     # robust: boxes standing on the ground do not count
        floor = np.clip(2.0 * sigma, self.s.noise_px, max(0.75, self.s.noise_px))
        return floor[np.arange(H) // (2 * st)].astype(np.float32)[:, None]

    def classify(self, plane: np.ndarray, D: np.ndarray, valid: np.ndarray, d_far: float, source: str,
                 floor: np.ndarray | float | None = None) -> GroundResult:
        h, pitch, roll = (float(x) for x in plane_pose(self.geo, plane))
        a, b, c = (np.float32(x) for x in plane)
        if floor is not None and np.ndim(floor) > 0:
            Dg = a * self.up + (b * self.vp + c)          # (1, W) + (H, 1): one full-size pass
            with np.errstate(invalid="ignore"):
                fl = floor
                tol = np.maximum(np.float32(self.s.tolerance_m / h) * D, fl)
                ground = valid & (Dg > 0) & (np.abs(D - Dg) <= tol)
                hole_lim = Dg * np.float32(1.0 / (1.0 + self.s.hole_depth_m / h)) - fl
                hole = (valid & (Dg > np.float32(max(d_far, 0.0))) & (Dg < np.float32(self.s.d_near)) & (D < hole_lim)
                        & (D > np.float32(d_far)))
        else:
            ground, hole = self._classify_rows(a, b, c, h, D, valid, d_far,
                                               np.float32(self.s.noise_px if floor is None else floor))
        return GroundResult(plane=np.asarray(plane, dtype=np.float64), ground=ground, hole=hole,
                            height_m=h, pitch_deg=pitch, roll_deg=roll, source=source)

    def _classify_rows(self, a, b, c, h: float, D: np.ndarray, valid: np.ndarray, d_far: float,
                       fl: np.float32) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`classify` with a scalar noise floor, in cv2 passes over only the rows where the
        plane is in front of the camera (Dg > 0 somewhere in the row; above the horizon nothing is
        ground and nothing is a hole). The same float32 arithmetic as the numpy form."""
        H, W = D.shape
        ground = np.zeros((H, W), dtype=bool)
        hole = np.zeros((H, W), dtype=bool)
        row_off = b * self.vp[:, 0] + c
        rows = np.flatnonzero(row_off + max(a * self.up[0, 0], a * self.up[0, -1]) > 0)
        if rows.size == 0:
            return ground, hole
        r0, r1 = int(rows[0]), int(rows[-1]) + 1
        Ds = np.ascontiguousarray(D[r0:r1], dtype=np.float32)
        vm = valid[r0:r1].view(np.uint8) if valid.dtype == np.bool_ else valid[r0:r1].astype(np.uint8)
        Dg = a * self.up + row_off[r0:r1, None]
        tol = np.maximum(np.float32(self.s.tolerance_m / h) * Ds, fl)
        g = cv2.compare(cv2.absdiff(Ds, Dg), tol, cv2.CMP_LE)            # NaN compares false, as in numpy
        cv2.bitwise_and(g, cv2.compare(Dg, 0.0, cv2.CMP_GT), dst=g)
        cv2.bitwise_and(g, vm, dst=g)                                     # 0/1: a valid bool array
        ground[r0:r1] = g.view(np.bool_)
        hole_lim = Dg * np.float32(1.0 / (1.0 + self.s.hole_depth_m / h)) - fl
        o = cv2.compare(Ds, hole_lim, cv2.CMP_LT)
        cv2.bitwise_and(o, cv2.compare(Dg, float(np.float32(max(d_far, 0.0))), cv2.CMP_GT), dst=o)
        if np.isfinite(self.s.d_near):  # ground nearer than the matcher searches: its low matches are no drop
            cv2.bitwise_and(o, cv2.compare(Dg, float(np.float32(self.s.d_near)), cv2.CMP_LT), dst=o)
        cv2.bitwise_and(o, cv2.compare(Ds, float(np.float32(d_far)), cv2.CMP_GT), dst=o)
        cv2.bitwise_and(o, vm, dst=o)
        hole[r0:r1] = o.view(np.bool_)
        return ground, hole


def ground_evidence(geo: MatchGeometry, g: GroundResult, plane: np.ndarray | None, d: np.ndarray, valid: np.ndarray,
                    near: np.ndarray, obstacle: np.ndarray, rows: int, cols: int, max_range_m: float,
                    observable_m: np.ndarray, min_range_m: float, right_border: int = 0,
                    camera_height_m: float = float("nan"), hide_m: float = 0.0) -> tuple[dict, dict]:
    """The ground evidence of :mod:`sonify.grid` for one frame, at the matching resolution.

    ``d`` = disparity (match px, 0 where invalid), ``near`` = valid pixels nearer than ``max_range_m`` (D > d_far), ``obstacle`` = near and not
    ground (holes included), ``plane`` = the ground plane used for the row depths (the fitted one,
    else the mounting prior), ``observable_m`` = per match column the nearest observable depth,
    ``right_border`` = match columns at the right edge the matcher cannot judge (its window is cut):
    they are left out of every fraction, as unobservable (else the last grid column's ground looked
    unseen, and the belts buzzed for it in an open street); ``camera_height_m`` and ``hide_m``: a
    run of unseen ground too low to hide anything ``hide_m`` tall is walked past
    (:func:`sonify.grid.ground_clear`).
    Returns (masks: ground, blind; columns: ground_clear_m, observable_m). Per image row and grid
    column, the fractions of ground (within range), obstacle and beyond-range pixels come from
    one integral image each (cv2.integral, differenced at the cell edges); the walk itself is
    :func:`sonify.grid.ground_clear`.
    """
    H, W = valid.shape
    redge, cedge = cell_edges(H, W, rows, cols)
    starts = cedge[:-1]
    width = np.diff(cedge).astype(np.float32)[None, :]
    ground = g.ground & near
    far = valid & ~near
    if plane is not None:
        uc = (cedge[:-1] + cedge[1:] - 1) / 2.0 - geo.cx
        Dg = plane[0] * uc[None, :] + plane[1] * (np.arange(H)[:, None] - geo.cy) + plane[2]
        with np.errstate(divide="ignore"):
            depth = np.where(Dg > 0, geo.fb / np.maximum(Dg, 1e-12), np.inf)
    else:
        Dg = None
        depth = np.full((H, cols), np.inf)
    seeing, n_seeing = _seeing(geo, observable_m, cedge, Dg, H)
    if seeing is not None:        # the border's first pixels, where they cannot see the row's ground
        n = seeing.shape[1]
        obstacle = obstacle.copy()            # the caller's; ground and far are this function's own
        for m in (ground, obstacle, far):
            m[:, :n] &= seeing
    # per image row and grid column: pixel counts of ground, obstacle, far (exact int32 differences
    # of one integral image per mask at the cell edges: ~1.4x faster than np.add.reduceat)
    counts = np.stack([np.diff(np.diff(cv2.integral(m.view(np.uint8))[:, cedge], axis=0), axis=1)
                       for m in (ground, obstacle, far)])                       # (3, H, cols) int32
    cut = np.clip(np.minimum(cedge[1:], W) - np.maximum(cedge[:-1], W - right_border), 0, None).astype(np.float32)
    usable = np.maximum(width - cut[None, :], 1.0)
    frac = np.minimum(counts / np.maximum(n_seeing - cut[None, :], np.float32(0.5) * usable), 1.0) \
        if seeing is not None else counts / usable
    beyond = frac[2] * (depth >= max_range_m)
    # where a row holds ground pixels, their measured depth (the foot of an obstacle lies within the
    # ground tolerance: the plane's depth there would be the ground's behind it)
    dsum = np.add.reduceat(cv2.multiply(d, ground.view(np.uint8), dtype=cv2.CV_32F), starts, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        Dm = dsum / np.maximum(counts[0], 1) + np.float32(geo.doffs)
        measured = np.where(Dm > 0, geo.fb / Dm, np.inf)
    depth = np.where(counts[0] >= 2, np.minimum(measured, depth), depth)
    # obstacle fractions as a running mean over a few rows: scattered ground pixels the noise lifts
    # over the tolerance do not block a column, an obstacle (tens of rows tall) does
    k = max(3, H // 48)
    blocked = cv2.blur(frac[1].astype(np.float32), (1, k), borderType=cv2.BORDER_REPLICATE)
    clear = ground_clear(frac[0], blocked, beyond, depth, max_range_m, gap_rows=k, camera_height_m=camera_height_m,
                         hide_m=hide_m if plane is not None else 0.0)
    ground_cells = np.add.reduceat(counts[0], redge[:-1], axis=0)           # (rows, cols)
    total = np.diff(redge)[:, None] * np.diff(cedge)[None, :]
    seen = ground_cells >= GROUND_FRACTION * total
    obs = np.maximum.reduceat(np.asarray(observable_m, np.float32), starts) if observable_m is not None \
        else np.zeros(cols, np.float32)
    blind = np.broadcast_to(obs > np.float32(min_range_m * 1.001), (rows, cols)).copy()
    return {"ground": seen, "blind": blind}, {"ground_clear_m": clear, "observable_m": obs.astype(np.float32)}


#: a pixel speaks for the ground of its row only if its reach exceeds the ground's disparity there
#: by this much (px): a match just under a column's reach may be a surface beyond it, matched wrong
SEEING_MARGIN_PX = 1.0


def _seeing(geo: MatchGeometry, observable_m: np.ndarray | None, cedge: np.ndarray, Dg: np.ndarray | None,
            H: int) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(bool (H, n) over the first n match columns whose reach is short, (H, cols) count per row and
    grid column of the pixels that see), or (None, None) when every pixel sees every row. A pixel
    sees a row's ground when its column's largest observable disparity (from ``observable_m``)
    exceeds the plane's disparity there (``Dg``, effective, at the cell's centre) by
    ``SEEING_MARGIN_PX``. The ground, obstacle and beyond-range fractions of a row are of those
    pixels: near the left border the first pixels of a column cannot see the ground 4-8 m away, and
    counting them as unseen (or their wrong, too-far matches as holes) made the column's clear
    ground end early: the belts' left path often looked blocked at 3-5 m."""
    if observable_m is None or Dg is None:
        return None, None
    obs = np.asarray(observable_m, np.float64)
    with np.errstate(divide="ignore"):
        top = np.where(np.isfinite(obs), geo.fb / obs, -np.inf)          # effective disparity of the reach
    short = np.flatnonzero(top < top.max() - 1e-6)
    if short.size == 0:
        return None, None
    n = int(short[-1]) + 1
    cell = np.searchsorted(cedge, np.arange(n), side="right") - 1
    seeing = (Dg[:, cell] <= 0) | (top[None, :n] >= Dg[:, cell] + SEEING_MARGIN_PX)
    width = np.diff(cedge).astype(np.float32)
    counts = np.broadcast_to(width, (H, width.size)).copy()
    ncell = int(cell[-1]) + 1
    missing = np.add.reduceat((~seeing).view(np.uint8), cedge[:ncell], axis=1)[:, :ncell]
    counts[:, :ncell] -= missing
    return seeing, counts
