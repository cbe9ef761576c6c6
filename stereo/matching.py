"""Stereo matchers behind one small interface, selected by name.

- ``sad``: cv2.StereoBM (block sum of absolute differences, the SAD of the reference systems) with its prefilter,
  texture threshold, uniqueness ratio, speckle filter and left-right check (disp12MaxDiff).
- ``sgbm``: cv2.StereoSGBM in MODE_SGBM_3WAY with the same speckle filter and left-right check.

OpenCV returns int16 disparities × 16; invalid pixels are (minDisparity − 1)·16. OpenCV leaves
the first minDisparity + numDisparities columns of the left image unmatched (its blind strip),
although most of that strip is observable: a pixel at column u sees every disparity d ≤ u (its
match u − d is inside the right image). With ``MatcherSettings.full_width`` the matcher pads both
images on the left by that strip (edge pixels replicated), matches, crops, and keeps a pixel only
where d ≤ u − block_size // 2 − censor_px (a match whose window reaches into the padding
compares against invented pixels; one just under that reach may be a surface beyond it, matched
wrong). Only what is truly unobservable stays invalid: a surface nearer than
f·B/(u − block_size // 2 − censor_px + doffs) at column u
(:meth:`Matcher.max_disparity`, the front end's ``observable_depth_m``). Measured on Motorcycle at
half resolution (SGBM, 64 disparities): valid pixels 78 % → 93 % of those with ground truth, left
half 63 % → 91 %, at the same rate of pixels off by > 2 px (6.6 %).

SGBM smears a textured surface's disparity into texture-less neighbours: :func:`texture_mask`
(local horizontal-gradient energy under a threshold → invalid) keeps those pixels unknown.

Left-right consistency: both matchers get OpenCV's disp12MaxDiff. Measured here (cv2 5.1, SGBM
MODE_SGBM_3WAY): disp12MaxDiff −1, 0 and 1 leave the same valid pixels (73.08 % on a synthetic
pair), i.e. the built-in check does next to nothing for SGBM; :func:`right_disparity` +
:func:`lr_consistent` are the real check (one more match of the mirrored pair, ``lr_check =
"full"`` in the front end). Neither removes *symmetric* boundary fattening (a window straddling
a depth edge gives the foreground disparity in both views).

Periodic texture (fences, railings, blinds) matches equally well one period away, and OpenCV's
uniqueness ratio does not catch it: :class:`PeriodicDetector` finds those pixels.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import cv2
import numpy as np

from sonify.errors import ParameterError
from sonify.stereo.refine import SubpixelRefiner  # noqa: F401  (re-exported: its old home)


@dataclass(frozen=True)
class MatcherSettings:
    """What both matchers share (all in match pixels)."""

    num_disparities: int = 64
    block_size: int = 11
    min_disparity: int = 0
    uniqueness_ratio: int = 10
    speckle_window: int = 100
    speckle_range: int = 2
    lr_max_diff: int = 1            # left-right consistency tolerance (px); -1 disables the check
    texture_threshold: int = 10     # StereoBM's own texture threshold
    full_width: bool = False        # pad the left border: every column u is matched for d <= u
    #: with full_width: a match within this many px of its column's reach (u − block_size // 2) is
    #: censored (its surface may lie beyond the reach: the best match inside it is then a wrong,
    #: far one) and set invalid; the column's observable range (max_disparity) shrinks by as much
    censor_px: float = 1.0
    #: SGBM's smoothness penalties per pixel of the block (P1 = p1_per_px2·b², P2 = p2_per_px2·b²):
    #: OpenCV's data term sums b² pixel costs, so this keeps their ratio to it whatever the block.
    #: 8 and 32 are OpenCV's documented choice; halving both (4 and 16) with a 3-px block keeps a
    #: 2 cm pole at 1 m (5 px wide at 320 px) from being smoothed into the wall behind it (see
    #: tests/stereo/test_statistic.py)
    p1_per_px2: float = 8.0
    p2_per_px2: float = 32.0

    def check(self) -> None:
        if self.num_disparities < 16 or self.num_disparities % 16:
            raise ParameterError(f"num_disparities = {self.num_disparities} is not allowed: must be a multiple of 16, >= 16")
        if self.block_size < 3 or self.block_size % 2 == 0:
            raise ParameterError(f"block_size = {self.block_size} is not allowed: must be odd and >= 3")
        if not 0 < self.p1_per_px2 < self.p2_per_px2:
            raise ParameterError(f"p1_per_px2 = {self.p1_per_px2}, p2_per_px2 = {self.p2_per_px2} are not allowed: "
                                 "must be 0 < p1_per_px2 < p2_per_px2")


class Matcher:
    """The interface: ``compute(left, right)`` → raw int16×16 disparity (the bare OpenCV call)."""

    name: ClassVar[str] = ""

    def __init__(self, settings: MatcherSettings) -> None:
        settings.check()
        self.settings = settings
        self._cv = self._create()

    def _create(self):  # pragma: no cover - abstract
        raise NotImplementedError

    def compute(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """Raw disparity of two 8-bit grey images of equal size (int16, ×16). Without
        ``full_width`` this is the bare OpenCV call; with it, see :meth:`compute_full_width`."""
        if self.settings.full_width:
            return self.compute_full_width(left, right)
        return self._cv.compute(left, right)

    def compute_full_width(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """Raw disparity (int16 ×16) of every column: both images padded on the left by OpenCV's
        blind strip (edge replicated), matched, cropped; a pixel at column u whose disparity
        exceeds :meth:`max_disparity` (u − block_size // 2 − censor_px; beyond u − block_size // 2
        its match window reached into the padding, which holds no real pixels: measured, such
        matches at the border come out too far) is set invalid ((minDisparity − 1)·16); half a
        pixel of sub-pixel slack is kept. The ``censor_px`` margin: where the true disparity lies
        beyond a column's reach, the best match inside it comes out just under the reach (the
        ground 4-8 m away in the first 10 columns at 320 px: 0.3-0.5 px too far, below the ground
        plane, so the column's ground looked blocked by holes at 4 m)."""
        pad = self.settings.min_disparity + self.settings.num_disparities
        pl = cv2.copyMakeBorder(left, 0, 0, pad, 0, cv2.BORDER_REPLICATE)
        pr = cv2.copyMakeBorder(right, 0, 0, pad, 0, cv2.BORDER_REPLICATE)
        raw = self._cv.compute(pl, pr)[:, pad:]
        n = min(pad, raw.shape[1])
        strip = raw[:, :n]                                     # a view: edited in place
        strip[strip > self._strip_limit(n)] = (self.settings.min_disparity - 1) * 16
        return raw

    def _strip_limit(self, n: int) -> np.ndarray:
        lim = getattr(self, "_limit", None)
        if lim is None or lim.shape[1] != n:
            reach = np.arange(n) - self.settings.block_size // 2 - self.settings.censor_px
            lim = self._limit = (np.floor(16 * reach) + 8).astype(np.int16)[None, :]
        return lim

    @property
    def blind_columns(self) -> int:
        """Leading columns the matcher gives no disparity at all (0 with ``full_width``)."""
        return 0 if self.settings.full_width else self.settings.min_disparity + self.settings.num_disparities

    def max_disparity(self, width: int) -> np.ndarray:
        """The largest disparity (px, float32) a pixel of each of ``width`` columns can report:
        u − block_size // 2 (its match window must lie inside the right image) less ``censor_px``
        with ``full_width`` (see :meth:`compute_full_width`), capped by the range min_disparity +
        num_disparities − 1; −1 where a column gets no disparity at all (without ``full_width``,
        OpenCV's blind strip). Depth nearer than f·B/(max + doffs) is unobservable."""
        s = self.settings
        u = np.arange(width, dtype=np.float32)
        censor = np.float32(s.censor_px if s.full_width else 0.0)
        top = np.minimum(u - np.float32(s.block_size // 2) - censor, np.float32(s.min_disparity + s.num_disparities - 1))
        top[: self.blind_columns] = -1.0
        top[top < s.min_disparity] = -1.0
        return top

    def disparity(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(raw int16, disparity float32 px with NaN where invalid, valid mask)."""
        raw = self.compute(left, right)
        d, valid = disparity_from_raw(raw, self.settings.min_disparity, self.settings.num_disparities,
                                      self.blind_columns)
        return raw, d, valid


class SadMatcher(Matcher):
    name = "sad"

    def _create(self):
        s = self.settings
        bm = cv2.StereoBM_create(numDisparities=s.num_disparities, blockSize=s.block_size)
        bm.setMinDisparity(s.min_disparity)
        bm.setPreFilterType(cv2.StereoBM_PREFILTER_XSOBEL)
        bm.setPreFilterCap(31)
        bm.setTextureThreshold(s.texture_threshold)
        bm.setUniquenessRatio(s.uniqueness_ratio)
        bm.setSpeckleWindowSize(s.speckle_window)
        bm.setSpeckleRange(s.speckle_range * 16 if s.speckle_window > 0 else 0)
        bm.setDisp12MaxDiff(s.lr_max_diff)
        return bm


class SgbmMatcher(Matcher):
    name = "sgbm"

    def _create(self):
        s = self.settings
        b = s.block_size
        return cv2.StereoSGBM_create(minDisparity=s.min_disparity, numDisparities=s.num_disparities, blockSize=b,
                                     P1=round(s.p1_per_px2 * b * b), P2=round(s.p2_per_px2 * b * b), disp12MaxDiff=s.lr_max_diff, preFilterCap=31,
                                     uniquenessRatio=s.uniqueness_ratio, speckleWindowSize=s.speckle_window,
                                     speckleRange=s.speckle_range, mode=cv2.StereoSGBM_MODE_SGBM_3WAY)


MATCHERS: dict[str, type[Matcher]] = {"sad": SadMatcher, "sgbm": SgbmMatcher}


def make_matcher(name: str, settings: MatcherSettings | None = None) -> Matcher:
    """The matcher registered under ``name`` (``sad`` or ``sgbm``)."""
    try:
        cls = MATCHERS[name]
    except KeyError:
        raise ParameterError(f"matcher = {name!r} is not allowed: must be one of {', '.join(sorted(MATCHERS))}") from None
    return cls(settings or MatcherSettings())


def disparity_from_raw(raw: np.ndarray, min_disparity: int, num_disparities: int,
                       blind_columns: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """int16×16 → (float32 disparity px, NaN where invalid; valid mask). The first
    ``blind_columns`` (default min_disparity + num_disparities, OpenCV's blind strip) are invalid."""
    valid = raw >= min_disparity * 16
    valid[:, :min_disparity + num_disparities if blind_columns is None else blind_columns] = False
    d = raw.astype(np.float32) * np.float32(1 / 16)
    d[~valid] = np.nan
    return d, valid


def texture_mask(grey: np.ndarray, window: int, threshold: float, local_threshold: float = 0.0,
                 local_window: int = 5, skip_columns: int = 0, local_height: int = 3) -> np.ndarray:
    """True where the RMS horizontal Sobel response of the slightly blurred image (Gaussian σ = 1 px)
    over ``window``² pixels reaches ``threshold`` (grey levels): enough texture for a disparity to
    mean something. The blur keeps white sensor noise (σ ≈ 1–2 grey levels gives ≈ 1–2.5) under a
    threshold of a few grey levels. ``local_threshold`` applies the same test over a small
    ``local_window`` wide and ``local_height`` tall as well, so blank pixels beside a textured edge
    (where SGBM smears the edge's disparity) fail even though the large window sees the edge. It is
    only 3 rows tall because the blur already reaches 3 rows up and down: with 5 rows, blank sky 4-5
    rows above a box's textured top edge passed, and SGBM put a 3 m phantom there (a box at 7 m;
    30 random street scenes: phantom cells 5 -> 2, varde-belt decisions equal to the truth's
    26 -> 27 of 30). threshold <= 0 → all True.
    ``skip_columns``: the first columns come back False and only the rest is filtered (with enough
    margin that the rest is exactly as without it): the matcher's blind strip is never valid."""
    if threshold <= 0:
        return np.ones(grey.shape, dtype=bool)
    if skip_columns > 0:
        x0 = max(0, skip_columns - (max(window, local_window if local_threshold > 0 else 0) // 2 + 4))
        out = np.zeros(grey.shape, dtype=bool)
        if x0 >= grey.shape[1] - 1:
            return out
        sub = texture_mask(np.ascontiguousarray(grey[:, x0:]), window, threshold, local_threshold, local_window,
                           local_height=local_height)
        out[:, skip_columns:] = sub[:, skip_columns - x0:]
        return out
    # the blur and the Sobel in one separable 7-tap pass straight from uint8 (the same filter away
    # from the 3-px border), then the box means of gx² without forming gx² (sqrBoxFilter)
    gx = cv2.sepFilter2D(grey, cv2.CV_32F, _BLUR_SOBEL_X, _BLUR_SOBEL_Y)
    g2 = cv2.multiply(gx, gx, dst=gx)
    # box means as separable filters (≈ 40 % faster than cv2.boxFilter on float32 here); the
    # threshold is folded into the kernel's normalisation
    kw = np.ones(window, np.float32)
    energy = cv2.sepFilter2D(g2, cv2.CV_32F, kw, kw, borderType=cv2.BORDER_REFLECT)
    ok = energy >= np.float32(threshold * threshold * window * window)
    if local_threshold > 0:   # the pixel's own neighbourhood too: a blank pixel next to an edge is not textured
        kx, ky = np.ones(local_window, np.float32), np.ones(local_height, np.float32)
        local = cv2.sepFilter2D(g2, cv2.CV_32F, kx, ky, borderType=cv2.BORDER_REFLECT)
        ok &= local >= np.float32(local_threshold * local_threshold * local_window * local_height)
    return ok


_GAUSS5 = cv2.getGaussianKernel(5, 1.0, cv2.CV_64F).ravel()       # GaussianBlur((5, 5), 1.0)
_BLUR_SOBEL_X = np.convolve(_GAUSS5, [-1.0, 0.0, 1.0]).astype(np.float32)   # ∘ Sobel dx, ksize 3
_BLUR_SOBEL_Y = np.convolve(_GAUSS5, [1.0, 2.0, 1.0]).astype(np.float32)


def round_up16(n: float) -> int:
    return int(max(16, 16 * int(np.ceil(n / 16.0))))


def claimed_by_nearer(d: np.ndarray, valid: np.ndarray, columns: int) -> np.ndarray:
    """Mask (h, columns) of valid pixels among the first ``columns`` whose match in the right view
    is claimed by a nearer pixel to their right: u' > u with u' − d(u') <= u − d(u). Only one
    surface is seen at a right-view pixel, the nearer one, so the farther claimant is occluded or
    wrong. Near the left border this catches what padding alone cannot: a pixel whose surface lies
    outside the right view (true d > u) still gets the best match among d <= u, a far one; the
    surface's real pixels further right claim the same right-view pixels with the true, larger d.
    One suffix minimum per row (columns + max disparity columns)."""
    h, w = d.shape
    n = min(columns, w)
    m = min(w, 2 * columns + 1)
    u = np.arange(m, dtype=np.float32)[None, :]
    r = np.where(valid[:, :m], u - d[:, :m], np.float32(1e9))
    after = np.minimum.accumulate(r[:, ::-1], axis=1)[:, ::-1]      # after[:, k] = min over u' >= k
    k = min(n, m - 1)                                                # the last column has no right neighbour
    out = np.zeros((h, n), bool)
    np.less_equal(after[:, 1:k + 1], r[:, :k], out=out[:, :k])
    return out & valid[:, :n]


def steep_ramps(d: np.ndarray, valid: np.ndarray, step: int, max_rise_px: float) -> np.ndarray:
    """Mask of valid pixels on a disparity ramp along the row steeper than any surface can make:
    the disparity rises (or falls) by more than ``max_rise_px`` over ``step`` px on *both* sides,
    in the same direction, or on one side with no valid pixel on the other. A plane at distance ρ
    from the camera centre has |∂d/∂u| = B·|n_x|/ρ ≤ B/ρ px per px (B the baseline, m; whatever
    the focal length), so ``max_rise_px`` = step·B/ρ_min + the noise of a difference. What rises
    faster is SGBM's fill between two surfaces beside an occlusion (left of a near object the left
    view sees background the right view does not; the matcher ramps across it), reported as an
    obstacle at an intermediate depth a cell to the object's left. A step edge is steep on one side
    only, so a thin pole keeps its pixels; a lone outlier rises and falls (opposite directions).
    ``d``: float disparities (px), or the matcher's raw int16 sixteenths of a px (then the same
    mask in integer cv2 passes, about 2x faster: see :func:`_steep_ramps_x16`)."""
    h, w = d.shape
    out = np.zeros((h, w), bool)
    k = int(step)
    if w <= 2 * k:
        return out
    if d.dtype == np.int16:
        return _steep_ramps_x16(d, valid, k, max_rise_px, out)
    c, lft, rgt = d[:, k:w - k], d[:, : w - 2 * k], d[:, 2 * k:]
    vc, vl, vr = valid[:, k:w - k], valid[:, : w - 2 * k], valid[:, 2 * k:]
    dl, dr = c - lft, rgt - c
    thr = np.float32(max_rise_px)
    up_l, dn_l = vl & (dl > thr), vl & (dl < -thr)
    up_r, dn_r = vr & (dr > thr), vr & (dr < -thr)
    ramp = (up_l & up_r) | (dn_l & dn_r) | ((up_l | dn_l) & ~vr) | ((up_r | dn_r) & ~vl)
    out[:, k:w - k] = vc & ramp
    return out


def _steep_ramps_x16(raw: np.ndarray, valid: np.ndarray, k: int, max_rise_px: float, out: np.ndarray) -> np.ndarray:
    """:func:`steep_ramps` of raw int16 sixteenths, exactly the float form's mask: raw/16 is exact
    in float32, so dl > thr <=> raw difference > 16·thr <=> > floor(16·thr) (an integer), and the
    differences (|raw| < 2**14) never saturate int16. uint8 0/1 masks, cv2 passes only."""
    w = raw.shape[1]
    t = int(np.floor(np.float64(np.float32(max_rise_px)) * 16.0))
    v = valid.view(np.uint8) if valid.dtype == np.bool_ else valid.astype(np.uint8)
    c, vc, vl, vr = raw[:, k:w - k], v[:, k:w - k], v[:, : w - 2 * k], v[:, 2 * k:]
    dl, dr = cv2.subtract(c, raw[:, : w - 2 * k]), cv2.subtract(raw[:, 2 * k:], c)
    up_l = cv2.bitwise_and(cv2.compare(dl, t, cv2.CMP_GT), vl)
    dn_l = cv2.bitwise_and(cv2.compare(dl, -t, cv2.CMP_LT), vl)
    up_r = cv2.bitwise_and(cv2.compare(dr, t, cv2.CMP_GT), vr)
    dn_r = cv2.bitwise_and(cv2.compare(dr, -t, cv2.CMP_LT), vr)
    ramp = cv2.bitwise_or(cv2.bitwise_and(up_l, up_r), cv2.bitwise_and(dn_l, dn_r))
    cv2.bitwise_or(ramp, cv2.bitwise_and(cv2.bitwise_or(up_l, dn_l), cv2.bitwise_xor(vr, 1)), dst=ramp)
    cv2.bitwise_or(ramp, cv2.bitwise_and(cv2.bitwise_or(up_r, dn_r), cv2.bitwise_xor(vl, 1)), dst=ramp)
    out[:, k:w - k] = cv2.bitwise_and(ramp, vc).view(np.bool_)
    return out


class PeriodicDetector:
    """Finds pixels whose neighbourhood repeats along the row within the disparity search range
    (fences, railings, blinds, tiles): the left image matches *itself* one period p away, so the
    pair matches equally well at d, d ± p, d ± 2p …, and SGBM picks one of them with confidence
    (its uniqueness ratio compares near-equal minima of a smoothed cost and lets them through).
    Those matches are ambiguous: the front end makes them unknown.

    Test (on the left image only, before matching): the mean absolute difference S_s(x) between
    the image and itself shifted by s columns, over a ``window``-wide box, for s = 1, 2, …; a
    pixel is periodic when S dips back to ``ratio`` × the largest S of the smaller shifts (it rose,
    then matched itself again), at a shift no longer than ``max_period`` px, and that largest S is
    at least ``min_contrast`` grey levels (not sensor noise on a blank surface). Random and smooth
    textures rise and stay up. Shifts 2..10 px are tested at the matching width (rows averaged
    ``vertical`` at a time: a period is a horizontal property), longer periods on an image halved
    per octave (shifts 5..10 there), so the cost is about 13 shifts whatever the range. One shift
    at a time on purpose: all shifts at once (one gather into an (h, w, shifts) image blurred as
    channels, exactly the same mask) measured 2.5-9x slower per level of 30x160 px and more (the
    gathers and the running maximum over the shift axis cost more than the ~7 calls per shift).
    Measured: every pixel of striped fences with periods of 2–55 px flagged; 0.16 % of
    Motorcycle's pixels and < 0.02 % of the synthetic textured scenes' pixels."""

    def __init__(self, max_period: float, window: int = 11, ratio: float = 0.35, min_contrast: float = 6.0,
                 vertical: int = 4, grow: int = 5) -> None:
        self.max_period, self.window, self.ratio = float(max_period), int(window), float(ratio)
        self.min_contrast, self.vertical = float(min_contrast), max(1, int(vertical))
        self.grow = np.ones((max(1, grow), max(1, grow)), np.uint8) if grow > 1 else None

    def __call__(self, grey: np.ndarray) -> np.ndarray:
        """bool (h, w): True where the left image is periodic within the search range."""
        h, w = grey.shape
        img = grey if self.vertical == 1 else cv2.resize(grey, (w, max(1, h // self.vertical)),
                                                           interpolation=cv2.INTER_AREA)
        out = np.zeros(img.shape, np.uint8)     # the hits of every octave at the first level's size
        scale, level, kh = 1, 0, 3
        while img.shape[1] >= 16:
            lo, hi = (2, 10) if level == 0 else (5, 10)
            hi = min(hi, int(self.max_period // scale), img.shape[1] - 1)
            if hi < lo:
                break
            hit = self._level(img, 1 if level == 0 else 3, lo, hi, kh)
            out |= hit if level == 0 else cv2.resize(hit, out.shape[::-1], interpolation=cv2.INTER_NEAREST)
            img = cv2.resize(img, (img.shape[1] // 2, max(1, img.shape[0] // 2)), interpolation=cv2.INTER_AREA)
            scale, level = scale * 2, level + 1
        if out.shape != (h, w):
            out = cv2.resize(out, (w, h), interpolation=cv2.INTER_NEAREST)
        if self.grow is not None:       # the edges of a periodic patch, where the window only partly sees it
            out = cv2.dilate(out, self.grow)
        return np.bitwise_and(out, 1, out=out).view(bool)    # cv2's 255 → a proper 0/1 bool

    def _level(self, img: np.ndarray, first: int, lo: int, hi: int, kh: int) -> np.ndarray:
        hh, ww = img.shape
        running = np.zeros((hh, ww), np.uint8)       # max of S over the shifts so far
        hit = np.zeros((hh, ww), np.uint8)
        S = np.zeros((hh, ww), np.uint8)
        k = (self.window, kh)
        for s in range(first, hi + 1):
            # S at x compares x with x − s; the first s columns (no x − s) compare with x + s instead
            cv2.blur(cv2.absdiff(img[:, s:], img[:, :-s]), k, dst=S[:, s:])
            S[:, :s] = S[:, s:2 * s] if 2 * s <= ww else S[:, s:s + 1]
            if s >= lo:
                hit |= cv2.compare(S, cv2.convertScaleAbs(running, alpha=self.ratio), cv2.CMP_LE)
            cv2.max(running, S, dst=running)
        hit &= cv2.compare(running, self.min_contrast, cv2.CMP_GE)
        return hit


def right_disparity(matcher: Matcher, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """The right view's disparity map (raw int16×16, right x + d = left x) by matching the mirrored
    pair with the same matcher (the full left-right check costs one more match)."""
    return cv2.flip(matcher.compute(cv2.flip(right, 1), cv2.flip(left, 1)), 1)


def lr_consistent(d_left: np.ndarray, raw_right: np.ndarray, valid: np.ndarray, max_diff: float = 1.0) -> np.ndarray:
    """valid & |d_L(x) − d_R(x − d_L(x))| ≤ max_diff (px): occluded and fattened pixels fail."""
    h, w = d_left.shape
    xs = np.arange(w, dtype=np.float32)[None, :]
    xr = np.rint(xs - np.where(valid, d_left, 0)).astype(np.int32)
    np.clip(xr, 0, w - 1, out=xr)
    dr = raw_right[np.arange(h)[:, None], xr].astype(np.float32) * np.float32(1 / 16)
    ok = (raw_right[np.arange(h)[:, None], xr] >= 0) & (np.abs(np.where(valid, d_left, 0) - dr) <= max_diff)
    return valid & ok
