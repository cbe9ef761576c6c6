"""The stereo front end: StereoFrame → rectify → preprocess → match → metres → ground → DepthGrid.

Built from a preset::

    fe = frontend_from_preset(preset_dict, calibration, where="presets/x.toml")
    grid = fe.process(frame)            # a sonify.grid.DepthGrid
    res = fe.last                       # FrontEndResult: images for the PNG (see stereo.visualize)

The preset's ``[frontend]`` table fills :class:`FrontEndParams` (unknown keys rejected); the grid
size comes from ``[grid]`` (rows, cols) and the mounting prior from ``[camera]`` (height_m,
pitch_deg).

Cell semantics (the DepthGrid contract): a cell is NaN (unknown) when fewer than
``confidence_floor`` of its pixels have a valid disparity (texture-less, blind strip, occluded);
otherwise the statistic's depth of its obstacle pixels when at least ``min_obstacle_fraction`` of
its valid pixels are obstacle pixels; otherwise +inf (free: its valid pixels are ground or beyond
``max_range_m``) — but only when at least ``free_confidence`` of the cell was measured, else NaN:
half a cell unmeasured (a blank wall beside textured ground) is not free.
Hole pixels (well below the ground) count as obstacle pixels and flag ``masks["hole"]``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Iterator, Mapping

import cv2
import numpy as np

from sonify.errors import ParameterError
from sonify.grid import DepthGrid, cell_corner_k, ground_depth, sky_mask
from sonify.params import build, param
from sonify.stereo import grid as gridmod
from sonify.stereo.calibration import Calibration
from sonify.stereo.geometry import MatchGeometry
from sonify.stereo.ground import GroundResult, GroundSettings, GroundTracker, ground_evidence
from sonify.stereo.matching import (MATCHERS, MatcherSettings, PeriodicDetector, SubpixelRefiner, claimed_by_nearer,
                             lr_consistent, make_matcher, right_disparity, round_up16, steep_ramps,
                             texture_mask)
from sonify.stereo.pair_checks import check_distinct, check_orientation
from sonify.stereo.preprocess import PreprocessSettings, edges, enhance_pair, resize, to_grey
from sonify.stereo.sources import StereoFrame

DEFAULT_BLOCK = {"sad": 9, "sgbm": 5}
DEFAULT_SUBPIXEL = {"sad": 1, "sgbm": 1}
#: the ramp test's allowance for the noise of a difference of two refined disparities (px): on
#: textured flat surfaces the median |d(u + 3) − d(u)| is 0.05 px at 320 px wide, 0.11 at 640
RAMP_NOISE_PX = 0.3


@dataclass(frozen=True)
class FrontEndParams:
    """The preset's ``[frontend]`` table."""

    matcher: str = param("sgbm", choices=tuple(sorted(MATCHERS)), doc="sad = StereoBM, sgbm = StereoSGBM 3-way")
    match_width: int = param(320, min=32, max=4096, doc="matching resolution (INTER_AREA resize of the input)")
    match_height: int = param(240, min=0, max=4096, doc="0 = keep the input's aspect ratio")
    match_scale: float = param(0.0, min=0.0, max=1.0, doc="> 0: match at this fraction of the input size instead")
    min_range_m: float = param(0.5, gt=0.05, max=100.0, doc="nearest depth to match (sets the disparity range)")
    ground_gap_hide_m: float = param(0.15, min=0.0, max=1.0,
                                     doc="an unseen run of ground too low to hide an obstacle this tall (m) does "
                                         "not end the clear ground (a texture-less patch); 0 = every long run ends it")
    num_disparities: int = param(0, min=0, max=512, doc="0 = from min_range_m; else a multiple of 16")
    block_size: int = param(0, min=0, max=51, doc="matching window (odd); 0 = the matcher's default (sad 9, sgbm 5)")
    uniqueness_ratio: int = param(15, min=0, max=100)
    speckle_window: int = param(50, min=0, max=10000, doc="speckle filter: largest blob removed (px), 0 = off")
    speckle_range: int = param(2, min=0, max=64, doc="speckle filter: disparity step within a blob (px)")
    lr_max_diff: int = param(1, min=-1, max=64, doc="left-right consistency tolerance (px), -1 = off")
    lr_check: str = param("internal", choices=("internal", "full"),
                          doc="internal = OpenCV's disp12MaxDiff; full = also match the mirrored pair (2x matching time)")
    subpixel_iterations: int = param(-1, min=-1, max=10,
                                     doc="Gauss-Newton sub-pixel refinement steps (removes SGBM's pixel locking); "
                                         "0 = off, -1 = the matcher's default (1 step)")
    max_misalignment_px: float = param(0.0, min=0.0, max=10.0,
                                       doc="photometric check after refinement: residual / gradient (px); 0 = off")
    texture_threshold: float = param(3.0, min=0.0, max=255.0,
                                     doc="RMS horizontal gradient (grey levels) below which a pixel is unknown; 0 = off")
    texture_local_threshold: float = param(2.0, min=0.0, max=255.0,
                                           doc="the same test over 5 px wide x 3 rows around the pixel; 0 = off")
    texture_window: int = param(0, min=0, max=101, doc="texture window (odd); 0 = 2·block + 1")
    censor_px: float = param(1.0, min=0.0, max=8.0,
                             doc="full-width matching: a match within this many px of its column's reach is "
                                 "unknown (its surface may lie beyond the reach, matched wrong)")
    ramp_plane_m: float = param(0.5, min=0.0, max=100.0,
                                doc="disparity ramps along a row steeper than a plane this near (m) could make "
                                    "(SGBM's fill beside an occlusion) are unknown; 0 = off")
    periodic_ratio: float = param(0.35, min=0.0, max=1.0,
                                  doc="periodic texture (fences, railings) -> unknown: the left image matching "
                                      "itself one period away within the disparity range to this fraction of its "
                                      "contrast; 0 = off")
    match_levels: bool = param(True, doc="map the right view's grey levels onto the left's each frame "
                                         "(cameras with their own exposure: gain, offset, gamma)")
    equalize: bool = param(False, doc="histogram equalisation (one table from the left view, applied to both)")
    bilateral: bool = param(False, doc="bilateral filter")
    canny: bool = param(False, doc="match on Canny edges (the Varde seed)")
    statistic: str = param("nearest", choices=gridmod.STATISTICS,
                           doc="per-cell statistic of disparity: nearest = centre of the nearest supported cluster "
                               "(unbiased); p90 = nearest 10 % (biased near by ~1 noise sigma); mode = the seed's; "
                               "min = nearest pixel")
    nearest_support: float = param(0.05, min=0.0, max=1.0,
                                   doc="nearest: fraction of a cell's valid pixels a surface needs within "
                                       "±nearest_window_px (a thin pole still wins its cell)")
    nearest_min_pixels: int = param(8, min=1, max=100000, doc="nearest: and at least this many pixels")
    nearest_window_px: float = param(0.5, min=0.0, max=8.0, doc="nearest: half-width of the support window (match px)")
    nearest_window_frac: float = param(0.01, min=0.0, max=0.5,
                                       doc="nearest: the support window is at least ± this fraction of the disparity "
                                           "(a slanted surface spreads over a fraction of d at any resolution)")
    nearest_centre_px: float = param(0.75, gt=0.0, max=8.0,
                                     doc="nearest: half-width of the window whose mean locates the surface (match px)")
    nearest_min_size_m: float = param(0.01, min=0.0, max=1.0,
                                      doc="nearest: a surface must cover at least the area of a square this size "
                                          "at its own depth (a few mismatched pixels near the camera are no surface), m")
    confidence_floor: float = param(0.25, min=0.0, max=1.0, doc="cells with a smaller valid fraction are unknown")
    free_confidence: float = param(0.5, min=0.0, max=1.0,
                                   doc="valid fraction a cell needs to be reported free (an obstacle needs only "
                                       "confidence_floor): half a cell unmeasured is not free")
    min_obstacle_fraction: float = param(0.1, min=0.0, max=1.0,
                                         doc="obstacle pixels (of valid) for a cell to be an obstacle")
    max_range_m: float = param(10.0, gt=0.1, max=200.0, doc="free beyond this depth")
    ground: bool = param(True, doc="detect the ground plane and remove it as safe")
    ground_tolerance_m: float = param(0.15, gt=0.0, max=2.0, doc="height above the plane still ground (seed: 15 cm)")
    ground_noise_px: float = param(0.4, min=0.0, max=5.0, doc="disparity noise floor of the ground test")
    ground_adaptive_noise: bool = param(False, doc="widen the ground tolerance to 2σ of the measured ground "
                                               "noise per row (fewer false obstacles far away, low obstacle bases lost)")
    hole_depth_m: float = param(0.15, gt=0.0, max=5.0, doc="depth below the ground that makes a hole")
    hole_min_fraction: float = param(0.08, gt=0.0, max=1.0, doc="hole pixels (of valid) that flag a cell")
    ground_height_tolerance: float = param(0.35, gt=0.0, max=1.0, doc="relative deviation from camera height_m")
    ground_pitch_tolerance_deg: float = param(15.0, gt=0.0, max=60.0)
    ground_max_roll_deg: float = param(30.0, min=0.0, max=60.0)
    ground_iterations: int = param(64, min=0, max=10000)
    ground_hold_frames: int = param(5, min=0, max=1000, doc="frames a tracked plane is kept when none is found")
    ground_search_every: int = param(5, min=1, max=1000, doc="full RANSAC search every N frames; tracked in between")
    seed: int = param(0, min=0, max=2**31 - 1)

    def validate(self) -> None:
        if self.num_disparities % 16:
            raise ParameterError(f"num_disparities = {self.num_disparities} is not allowed: must be a multiple of 16")
        for k in ("block_size", "texture_window"):
            v = getattr(self, k)
            if v and (v < 3 or v % 2 == 0):
                raise ParameterError(f"{k} = {v} is not allowed: must be 0 or odd and >= 3")


@dataclass
class FrontEndResult:
    """One processed frame: the grid and the intermediate images (all at the matching size)."""

    grid: DepthGrid
    left: np.ndarray                 # rectified grey left view, match size
    disparity_or_zero: np.ndarray    # match-size disparity px, 0 where not valid
    valid: np.ndarray
    ground: GroundResult
    obstacle: np.ndarray
    geometry: MatchGeometry
    timings_ms: dict[str, float] = field(default_factory=dict)
    #: per match column (match width,): the nearest depth Z (m) a pixel in that column can observe,
    #: f·B/(min(u − block // 2, nd − 1) + doffs) (its match window must lie inside the right image,
    #: and the disparity search stops at nd − 1, about min_range_m); +inf where the column observes
    #: nothing. A cell whose
    #: columns cannot observe a depth cannot report a surface nearer than it there: blind, not free.
    observable_depth_m: np.ndarray | None = None
    #: match-size bool mask: pixels made invalid because their match was ambiguous along the
    #: epipolar line (periodic texture). Something textured is there at an unknown distance.
    ambiguous: np.ndarray | None = None

    @property
    def disparity(self) -> np.ndarray:
        """Match-size disparity in px, NaN where not valid."""
        return np.where(self.valid, self.disparity_or_zero, np.float32(np.nan))

    @property
    def depth(self) -> np.ndarray:
        return self.geometry.depth(self.disparity)


def _camera_value(table: Mapping[str, Any], key: str, default: float, lo: float, hi: float, where: str) -> float:
    v = table.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (lo <= v <= hi):
        raise ParameterError(f"{where}: {key} = {v!r} is not allowed: must be a number in {lo}..{hi}")
    return float(v)


def frontend_from_preset(preset: Mapping[str, Any], calibration: Calibration, where: str = "preset",
                         overrides: Mapping[str, Any] | None = None,
                         mounting: tuple[float, float] | None = None) -> "FrontEnd":
    """FrontEnd from a whole preset dict: ``[frontend]`` (+ ``overrides``), ``[grid]`` rows/cols,
    ``[camera]`` height_m/pitch_deg (defaults 12×16, 1.2 m, 10°). ``mounting`` = (height_m,
    pitch_deg) replaces the preset's camera, e.g. a synthetic source's own (``source.mounting``)."""
    table = dict(preset.get("frontend", {}) or {})
    table.update(overrides or {})
    params = build(FrontEndParams, table, f"{where} [frontend]")
    g = preset.get("grid", {}) or {}
    rows, cols = g.get("rows", 12), g.get("cols", 16)
    for k, v in (("rows", rows), ("cols", cols)):
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 256:
            raise ParameterError(f"{where} [grid]: {k} = {v!r} is not allowed: must be an integer in 1..256")
    cam = preset.get("camera", {}) or {}
    h = _camera_value(cam, "height_m", 1.2, 0.02, 5.0, f"{where} [camera]")
    p = _camera_value(cam, "pitch_deg", 10.0, -45.0, 80.0, f"{where} [camera]")
    if mounting is not None:
        h, p = float(mounting[0]), float(mounting[1])
    return FrontEnd(params, calibration, rows, cols, h, p)


class FrontEnd:
    """Turns stereo frames into DepthGrids; keeps the ground plane between frames."""

    def __init__(self, params: FrontEndParams, calibration: Calibration, rows: int, cols: int,
                 camera_height_m: float, camera_pitch_deg: float) -> None:
        params.validate()
        self.params = params
        self.calibration = calibration
        self.rows, self.cols = int(rows), int(cols)
        self.camera_height_m, self.camera_pitch_deg = float(camera_height_m), float(camera_pitch_deg)
        self._orientation_ok = False  # the first frame (until one passes) is checked for swapped views
        W, H = calibration.image_size
        if params.match_scale > 0:
            mw, mh = max(32, round(W * params.match_scale)), max(16, round(H * params.match_scale))
        else:
            mw = params.match_width
            mh = params.match_height or max(16, round(H * mw / W))
        if mw > W or mh > H:
            mw, mh = min(mw, W), min(mh, H)
        self.match_size = (int(mw), int(mh))
        self.geometry = geo = MatchGeometry.from_calibration(calibration, mw, mh)
        if self.rows > mh or self.cols > mw:
            raise ParameterError(f"grid {self.rows}x{self.cols} is finer than the {mw}x{mh} matching image")
        if params.num_disparities:
            nd = params.num_disparities
        else:
            nd = round_up16(geo.disparity_of_depth(params.min_range_m) + 1)
        if nd >= mw * 0.75:
            raise ParameterError(f"min_range_m = {params.min_range_m} needs {nd} disparities, too many for a {mw} px "
                                 "wide matching image; raise min_range_m or match_width")
        self.num_disparities = nd
        block = params.block_size or DEFAULT_BLOCK[params.matcher]
        self.block = block
        self.texture_window = params.texture_window or (2 * block + 1)
        self.matcher = make_matcher(params.matcher, MatcherSettings(
            num_disparities=nd, block_size=block, min_disparity=0, uniqueness_ratio=params.uniqueness_ratio,
            speckle_window=params.speckle_window, speckle_range=params.speckle_range,
            lr_max_diff=params.lr_max_diff, full_width=True, censor_px=params.censor_px))
        # per match column u: the nearest depth (m) it can observe, f·B/(matcher.max_disparity + doffs);
        # +inf where the column observes nothing. A surface nearer than that is invisible there.
        top = self.matcher.max_disparity(mw)
        with np.errstate(divide="ignore"):
            self.observable_depth_m = np.where((top >= 0) & (top + geo.doffs > 0), np.float32(geo.fb) / (top + np.float32(geo.doffs)),
                                               np.float32(np.inf)).astype(np.float32)
        self._strip_max = np.maximum(self.matcher.max_disparity(mw)[:nd] + np.float32(0.5), 0)[None, :]
        # rows averaged per period test: 4 at 240 rows, in proportion above (the same angle of view;
        # a period is a horizontal property), so the test costs the same at any matching height
        self.periodic = (PeriodicDetector(nd - 1, ratio=params.periodic_ratio, vertical=max(4, round(mh / 60)))
                         if params.periodic_ratio > 0 else None)
        self.pre = PreprocessSettings(match_levels=params.match_levels, equalize=params.equalize, bilateral=params.bilateral, canny=params.canny)
        self.ground = GroundTracker(geo, GroundSettings(
            enabled=params.ground, tolerance_m=params.ground_tolerance_m, noise_px=params.ground_noise_px,
            hole_depth_m=params.hole_depth_m, d_near=float(nd - 1) + float(geo.doffs) - 1.0,
            height_tolerance=params.ground_height_tolerance,
            pitch_tolerance_deg=params.ground_pitch_tolerance_deg, max_roll_deg=params.ground_max_roll_deg,
            iterations=params.ground_iterations, hold_frames=params.ground_hold_frames, seed=params.seed,
            adaptive_noise=params.ground_adaptive_noise, search_every=params.ground_search_every),
            camera_height_m, camera_pitch_deg)
        self.d_far = geo.effective_of_depth(params.max_range_m)
        self.nearest = gridmod.NearestSettings(support=params.nearest_support, min_pixels=params.nearest_min_pixels,
                                               window_px=params.nearest_window_px,
                                               window_frac=params.nearest_window_frac,
                                               centre_px=params.nearest_centre_px,
                                               size_per_disparity=params.nearest_min_size_m / geo.baseline_m,
                                               doffs=float(geo.doffs))
        self.nbins = nd * gridmod.SUBPIX
        self.subpixel_iterations = (DEFAULT_SUBPIXEL[params.matcher] if params.subpixel_iterations < 0
                                    else params.subpixel_iterations)
        self.refiner = SubpixelRefiner(mw, mh, iterations=self.subpixel_iterations)
        self.last: FrontEndResult | None = None
        self.ambiguous: np.ndarray | None = None     # set per frame by process_full before the grid

    def reset(self) -> None:
        """Forget the tracked ground plane (a new, unrelated stream of frames)."""
        self.ground.reset()

    # --- stages --------------------------------------------------------------------------------------
    def prepare(self, frame: StereoFrame) -> tuple[np.ndarray, np.ndarray]:
        """Check, rectify, grey and resize: the two images the matcher sees before preprocessing."""
        frame.check()
        what = frame.identity or "stereo frame"
        h, w = frame.left.shape[:2]
        self.calibration.check_size(w, h, what)
        gl, gr = to_grey(frame.left, what), to_grey(frame.right, what)
        mw, mh = self.match_size
        check_distinct(gl, gr, what)
        # resize first (INTER_AREA), then rectify at the matching size: 1/4 of a full-size remap
        return self.calibration.rectify_small(resize(gl, mw, mh), resize(gr, mw, mh))

    def process(self, frame: StereoFrame) -> DepthGrid:
        return self.process_full(frame).grid

    def run(self, source) -> "Iterator[DepthGrid]":
        """The grids of every frame of a source (see stereo.sources), in order."""
        for frame in source:
            yield self.process(frame)

    def process_full(self, frame: StereoFrame) -> FrontEndResult:
        p = self.params
        tm: dict[str, float] = {}
        t0 = time.perf_counter()
        gl, gr = self.prepare(frame)
        t1 = time.perf_counter()
        el, er, tex = enhance_pair(gl, gr, self.pre)
        ml, mr = edges(el, self.pre), edges(er, self.pre)
        t2 = time.perf_counter()
        raw = self.matcher.compute(ml, mr)     # full width: every column u matched for d <= u
        if not self._orientation_ok:           # swapped cameras: refused (stereo.pair_checks)
            check_orientation(self.matcher, ml, mr, raw, frame.identity or "stereo frame")
            self._orientation_ok = True
        t3 = time.perf_counter()
        ambiguous = None
        valid = raw >= 0
        if p.ramp_plane_m > 0:
            # SGBM's fill beside occlusions: no surface rises that fast. Judged on the matcher's own
            # output (not on the masks below), so that every later mask only ever removes pixels
            step = max(2, self.block // 2 + 1)
            valid &= ~steep_ramps(raw, valid, step,   # raw int16 sixteenths: the exact integer form
                                  step * self.geometry.baseline_m / p.ramp_plane_m + RAMP_NOISE_PX)
        valid[:, : self.matcher.blind_columns] = False
        valid[:, -(self.block // 2 + 1):] = False  # windows cut by the right border: unreliable
        if p.texture_threshold > 0:
            valid &= texture_mask(tex, self.texture_window, p.texture_threshold, p.texture_local_threshold,
                                  skip_columns=self.matcher.blind_columns)
        lost = None
        if self.periodic is not None:      # ambiguous along the epipolar line: unknown, never a guess
            ambiguous = self.periodic(tex)
            lost = ambiguous & valid       # pixels that had a (possibly phantom) match
            if not lost.any():
                lost = None
            valid &= ~ambiguous
        # this frame's ambiguous pixels (match-size bool, or None with the check off), for the grid:
        # something textured is there at an unknown distance, so a cell full of them is not free
        self.ambiguous = ambiguous
        # px, 0 where not valid: one pass (int16 × mask × 1/16 → float32)
        dz = cv2.multiply(raw, valid.view(np.uint8), dtype=cv2.CV_32F, scale=1 / 16)
        # near the left border a surface outside the right view (d > u) still gets a (far, wrong)
        # match: its right-view pixels are claimed by the surface's real, nearer pixels
        nd = self.num_disparities
        occluded = claimed_by_nearer(dz, valid, nd)
        valid[:, :nd] &= ~occluded
        dz[:, :nd] *= ~occluded
        if p.lr_check == "full" and p.lr_max_diff >= 0:
            valid = lr_consistent(dz, right_disparity(self.matcher, ml, mr), valid, max(1.0, float(p.lr_max_diff)))
            dz *= valid
        if self.subpixel_iterations or p.max_misalignment_px > 0:
            dz, valid = self.refiner(el, er, dz, valid, p.max_misalignment_px, zeroed=True,
                                     skip_columns=self.matcher.blind_columns)   # 0 where invalid
            cv2.max(cv2.min(dz, self.num_disparities - 1 / 16, dst=dz), 0.0, dst=dz)   # np.clip, faster
            strip = dz[:, : self.num_disparities]     # column u: d <= u + 0.5 (its match inside the right view)
            np.minimum(strip, self._strip_max, out=strip)
        D = dz + np.float32(self.geometry.doffs)
        t4 = time.perf_counter()
        g = self.ground.fit(D, valid, self.d_far)
        too_near = self._too_near(g)
        if too_near is not None:               # rays that meet the ground nearer than the matcher searches
            valid &= ~too_near                 # see only what is too near to match: no match there is right
        t5 = time.perf_counter()
        # obstacle = valid & ~far & ~ground with far = D <= d_far; as uint8 0/1 masks: (valid & ~far) > ground
        near = cv2.bitwise_and(cv2.compare(D, float(np.float32(self.d_far)), cv2.CMP_GT), valid.view(np.uint8))
        obstacle = np.greater(near, g.ground.view(np.uint8))
        grid = self._reduce(dz, valid, obstacle, g.hole, frame.t,   # a hole pixel is never far (ground.classify)
                            evidence=(g, near.view(np.bool_)), lost=None if lost is None else (lost, raw))
        if too_near is not None and too_near.any():
            n = gridmod.cell_any_fraction(too_near, self.rows, self.cols)
            total = gridmod.cell_any_fraction(np.ones_like(too_near), self.rows, self.cols)
            grid = grid.replace(masks={**grid.masks, "too_near": n >= 0.5 * total})
        t6 = time.perf_counter()
        tm.update(prepare=(t1 - t0) * 1e3, preprocess=(t2 - t1) * 1e3, match=(t3 - t2) * 1e3,
                  disparity=(t4 - t3) * 1e3, ground=(t5 - t4) * 1e3, grid=(t6 - t5) * 1e3, total=(t6 - t0) * 1e3)
        self.last = FrontEndResult(grid=grid, left=gl, disparity_or_zero=dz, valid=valid, ground=g, obstacle=obstacle,
                                   geometry=self.geometry, timings_ms=tm,
                                   observable_depth_m=self.observable_depth_m, ambiguous=ambiguous)
        return self.last

    def _too_near(self, g: GroundResult) -> np.ndarray | None:
        """(H, W) pixels whose ray meets the ground (the fitted plane, else the prior) at a
        disparity beyond the matcher's range: nearer than ``min_range_m`` (a shoe camera's first
        half metre). Whatever such a ray sees is nearer still, so none of its matches is right."""
        plane = g.plane if g.plane is not None else (self.ground.prior if self.params.ground else None)
        if plane is None:
            return None
        a, b, c = (np.float32(x) for x in plane)
        up, d_near = self.ground.up, np.float32(self.ground.s.d_near)
        row_off = b * self.ground.vp + c                        # (H, 1), as in the full-image form
        # Dg is linear along a row: its largest value is at the first or last column (the same
        # float32 sums as the full image), so only rows that reach d_near there are computed
        rows = np.flatnonzero(row_off[:, 0] + max(a * up[0, 0], a * up[0, -1]) > d_near)
        if rows.size == 0:
            return None                                         # no ray meets the ground that near
        out = np.zeros((row_off.shape[0], up.shape[1]), dtype=bool)
        r0, r1 = int(rows[0]), int(rows[-1]) + 1
        out[r0:r1] = a * up + row_off[r0:r1] > d_near
        return out

    def _reduce(self, d: np.ndarray, valid: np.ndarray, obstacle: np.ndarray, hole: np.ndarray, t: float,
                evidence: tuple[GroundResult, np.ndarray] | None = None,
                lost: tuple[np.ndarray, np.ndarray] | None = None) -> DepthGrid:
        """The DepthGrid of one frame; with ``evidence`` = (ground result, near-pixel mask) also the
        pose and the ground evidence (:meth:`_evidence`).

        ``lost`` = (mask, raw int16×16 disparity): pixels whose match the periodic check discarded
        (ambiguous: something textured is there, at an unknown distance). When a cell lost at least
        the support a surface needs (max(nearest_min_pixels, nearest_support × its matched and lost
        pixels)) and the nearest supported cluster of the lost pixels' own matches lies nearer than
        what the cell reports (by > 5 % in depth; for a free cell, within max_range_m), the cell may
        have lost its nearest surface: it becomes unknown, never the farther surface. Lost pixels
        whose matches lie at or behind the reported surface leave the answer alone. Measured on
        Motorcycle (0.9 % of the pixels ambiguous): one top-row cell reported 4.25 m (truth 3.7 m),
        now unknown."""
        p = self.params
        holes = (gridmod.cell_any_fraction(hole, self.rows, self.cols) if hole.any()
                 else np.zeros((self.rows, self.cols), np.int64))
        total = gridmod.cell_index(*d.shape, self.rows, self.cols)[1]

        def wanted(n_valid: np.ndarray, n_obst: np.ndarray) -> np.ndarray:   # the cells whose statistic is
            obst = ((n_obst >= np.maximum(p.min_obstacle_fraction * n_valid, 1))      # used below (the same
                    | (holes.ravel() >= np.maximum(p.hole_min_fraction * n_valid, 1)))  # tests): no output changes
            return obst & ~((n_valid / np.maximum(total, 1)).astype(np.float32) < p.confidence_floor)

        st = gridmod.reduce_disparity(d, obstacle, valid, self.rows, self.cols, self.nbins, p.statistic,
                                      self.nearest, wanted=wanted)   # d >= 0
        conf = st.confidence
        d_cell = st.value / gridmod.SUBPIX
        D_cell = d_cell + self.geometry.doffs
        with np.errstate(invalid="ignore", divide="ignore"):
            z = np.where(D_cell > 0, self.geometry.fb / D_cell, np.inf)
        with np.errstate(invalid="ignore"):
            hole_cell = holes >= np.maximum(p.hole_min_fraction * st.valid, 1)
            is_obstacle = (st.obstacle >= np.maximum(p.min_obstacle_fraction * st.valid, 1)) | hole_cell
        dist = np.where(is_obstacle & np.isfinite(z), z, np.inf)
        dist = np.where(dist > p.max_range_m, np.inf, dist)
        unknown = (conf < p.confidence_floor) | (np.isposinf(dist) & (conf < max(p.free_confidence, p.confidence_floor)))
        if lost is not None:
            unknown |= self._lost_nearer(lost[0], lost[1], st.valid, dist)
        dist = np.where(unknown, np.nan, dist).astype(np.float32)
        hole_cell &= ~unknown & np.isfinite(dist)
        masks, extra = {"hole": hole_cell}, {}
        if evidence is not None:
            masks, extra = self._evidence(dist, conf, evidence[0], d, valid, evidence[1], obstacle)   # may set NaN
            masks["hole"] = hole_cell
        return DepthGrid(distance=dist, confidence=conf, hfov_deg=self.calibration.hfov_deg,
                         vfov_deg=self.calibration.vfov_deg, t=float(t), max_range_m=p.max_range_m,
                         masks=masks, **extra)

    def _lost_nearer(self, lost: np.ndarray, raw: np.ndarray, n_valid: np.ndarray, dist: np.ndarray) -> np.ndarray:
        """(rows, cols) bool: cells whose lost (ambiguous) pixels hold enough support for a surface
        and whose matches put that surface nearer than ``dist`` (see :meth:`_reduce`)."""
        n_lost = gridmod.cell_any_fraction(lost, self.rows, self.cols)
        enough = n_lost >= np.maximum(self.nearest.min_pixels, self.nearest.support * (n_valid + n_lost))
        if not enough.any():
            return enough
        # the lost pixels of those cells only, quantised straight from the matcher's sixteenths
        h, w = lost.shape
        sel = np.flatnonzero(lost)
        sel = sel[enough.ravel()[gridmod.cell_index(h, w, self.rows, self.cols)[0][sel]]]
        q = np.clip(raw.ravel()[sel], 0, self.nbins - 1).astype(np.int32)
        st = gridmod.reduce_selected(q, sel, lost, self.rows, self.cols, self.nbins, "nearest", self.nearest,
                                     valid_count=n_lost)
        D = st.value / gridmod.SUBPIX + self.geometry.doffs
        with np.errstate(invalid="ignore", divide="ignore"):
            z = np.where(D > 0, self.geometry.fb / D, np.inf)
            nearer = np.where(np.isposinf(dist), z <= self.params.max_range_m, z < 0.95 * dist)
        return enough & nearer

    def _evidence(self, dist: np.ndarray, conf: np.ndarray, g: GroundResult, d: np.ndarray, valid: np.ndarray,
                  near: np.ndarray, obstacle: np.ndarray) -> tuple[dict, dict]:
        """(masks, DepthGrid keywords): the pose the grid is made with (the fitted ground plane,
        else the mounting prior) and the ground evidence of :mod:`sonify.grid` (ground, blind, sky,
        ground_clear_m, observable_m). Cells of ``dist`` that the evidence shows are not free become NaN."""
        p = self.params
        if g.plane is not None:
            plane, pose = g.plane, (g.height_m, g.pitch_deg, g.roll_deg)
        else:
            plane, pose = (self.ground.prior if p.ground else None), (self.camera_height_m, self.camera_pitch_deg, 0.0)
        observable = getattr(self, "observable_depth_m", None)
        if observable is None:    # a matcher without full-width matching: column u sees d <= u + padding (none)
            top = np.minimum(np.arange(self.match_size[0]), self.num_disparities - 1) + self.geometry.doffs
            with np.errstate(divide="ignore"):
                observable = np.where(top > 0, self.geometry.fb / top, np.inf)
        masks, columns = ground_evidence(self.geometry, g, plane, d, valid, near, obstacle, self.rows, self.cols,
                                         p.max_range_m, observable, p.min_range_m, right_border=self.block // 2 + 1,
                                         camera_height_m=pose[0], hide_m=p.ground_gap_hide_m)
        k = cell_corner_k(self.rows, self.cols, self.calibration.hfov_deg, self.calibration.vfov_deg, pose[1], pose[2])
        clear = columns["ground_clear_m"]
        # a free cell partly unmeasured whose rays reach farther than the column's visible ground
        # (the foot of a blank wall is in it): not free, unknown (the contract: unknown is never free)
        with np.errstate(invalid="ignore"):
            beyond_clear = ground_depth(k.max(axis=-1), pose[0]) > 1.05 * clear[None, :]
            demote = np.isposinf(dist) & (conf < 0.95) & (clear < p.max_range_m)[None, :] & beyond_clear
        dist[demote] = np.nan
        masks["sky"] = sky_mask(dist, ground_depth(k.min(axis=-1), pose[0]), clear, p.max_range_m)
        return masks, dict(columns=columns, camera_height_m=pose[0], camera_pitch_deg=pose[1], camera_roll_deg=pose[2])
