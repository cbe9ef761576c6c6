"""Image preprocessing before matching (the Varde seed's chain), each step switchable.

grey → resize to the matching size (INTER_AREA) → level matching of the right view to the left →
histogram equalisation → bilateral filter → Canny edges.

Two cameras with their own auto-exposure differ in gain, offset and gamma all the time (±20 %
gain is ordinary); SGBM's cost compares grey levels, so such a pair matches wrong where the texture
is weak. :func:`match_levels` maps the right view's grey levels onto the left's through their
histograms (one monotone look-up table per frame: exact for any gain, offset or gamma applied to
the whole view, and cheap: two 256-bin histograms). Equalisation, when on, is then one table
made from the left view and applied to both views, so the two stay matched (equalising each view
by its own histogram would not be the same map), and contrast-limited (``EQUALIZE_CLIP``): plain
equalisation stretches the sensor noise of a blank sky or wall over half the grey scale, and an
empty street then sounded phantoms (`nearest` at -35 dBFS, `visual-system` at -32 dBFS). Equalisation and Canny change only what the
matcher sees: the texture mask and the periodic check are computed on the grey image before them
(an equalised image stretches sensor noise in blank areas into "texture", and edge maps are
binary and would make every edge "textured").
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from sonify.errors import InputError


@dataclass(frozen=True)
class PreprocessSettings:
    match_levels: bool = True
    equalize: bool = False
    bilateral: bool = False
    bilateral_d: int = 5
    bilateral_sigma_color: float = 25.0
    bilateral_sigma_space: float = 5.0
    canny: bool = False
    canny_low: int = 50
    canny_high: int = 150


def to_grey(img: np.ndarray, what: str = "image") -> np.ndarray:
    """8-bit single-channel view of a grey, BGR or BGRA image (other depths are scaled)."""
    a = np.asarray(img)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if a.ndim == 3:
        if a.shape[2] == 3:
            a = cv2.cvtColor(a, cv2.COLOR_BGR2GRAY)
        elif a.shape[2] == 4:
            a = cv2.cvtColor(a, cv2.COLOR_BGRA2GRAY)
        else:
            raise InputError(f"{what}: has {a.shape[2]} channels; expected grey, BGR or BGRA")
    elif a.ndim != 2:
        raise InputError(f"{what}: has shape {a.shape}; expected an image (height, width[, channels])")
    if a.dtype == np.uint8:
        return a
    if a.dtype == np.uint16:
        return (a >> 8).astype(np.uint8)
    if np.issubdtype(a.dtype, np.floating):
        hi = 1.0 if np.nanmax(a) <= 1.0 else 255.0
        return np.clip(np.nan_to_num(a) * (255.0 / hi), 0, 255).astype(np.uint8)
    return np.clip(a, 0, 255).astype(np.uint8)


def resize(grey: np.ndarray, width: int, height: int) -> np.ndarray:
    """INTER_AREA resize (anti-aliased) unless the size already matches."""
    if grey.shape[1] == width and grey.shape[0] == height:
        return grey
    interp = cv2.INTER_AREA if width <= grey.shape[1] else cv2.INTER_LINEAR
    return cv2.resize(grey, (width, height), interpolation=interp)


def _cdf(grey: np.ndarray) -> np.ndarray:
    h = cv2.calcHist([grey], [0], None, [256], [0, 256]).ravel()
    c = np.cumsum(h)
    return c / max(c[-1], 1.0)


def match_levels(src: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``src`` (uint8) with its grey levels mapped so that its histogram follows ``ref``'s: each
    level goes to the reference level at the same cumulative fraction (middle of the level's
    step). Both views see nearly the same scene, so this undoes a gain, offset or gamma between
    the cameras; occlusions at the borders change the histograms by a few percent only."""
    cs, cr = _cdf(src), _cdf(ref)
    mid = cs - 0.5 * np.diff(np.r_[0.0, cs])
    lut = np.clip(np.searchsorted(cr, mid, side="left"), 0, 255).astype(np.uint8)
    return cv2.LUT(src, lut)


#: equalisation's histogram is clipped at this many times its mean bin (a contrast limit, as in
#: CLAHE, but over the whole view): a blank sky's single peak of sensor noise is then stretched
#: over a few levels, not over half the grey scale. Measured on the stereo open street: 1.5 keeps
#: every preset silent; 3, or a clip relative to the occupied levels only, sounded phantoms
EQUALIZE_CLIP = 1.5


def _equalizer(grey: np.ndarray) -> np.ndarray:
    """The contrast-limited equalisation table of ``grey``: its histogram clipped at
    ``EQUALIZE_CLIP`` times the mean bin, the excess spread evenly, then the cumulative fraction
    stretched to 0..255."""
    h = cv2.calcHist([grey], [0], None, [256], [0, 256]).ravel()
    clipped = np.minimum(h, EQUALIZE_CLIP * h.sum() / 256.0)
    clipped += (h.sum() - clipped.sum()) / 256.0
    c = np.cumsum(clipped)
    c = (c - c[0]) / max(c[-1] - c[0], 1e-9)
    return np.clip(np.rint(c * 255.0), 0, 255).astype(np.uint8)


def enhance_pair(left: np.ndarray, right: np.ndarray, s: PreprocessSettings
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(left, right) for the matcher before Canny, and the left image for the texture checks
    (level-matched and bilateral-filtered, never equalised); see the module docstring."""
    if s.match_levels:
        right = match_levels(right, left)
    if s.bilateral:
        f = lambda g: cv2.bilateralFilter(g, s.bilateral_d, s.bilateral_sigma_color, s.bilateral_sigma_space)  # noqa: E731
        left, right = f(left), f(right)
    texture = left
    if s.equalize:
        lut = _equalizer(left)
        left, right = cv2.LUT(left, lut), cv2.LUT(right, lut)
    return left, right, texture


def enhance(grey: np.ndarray, s: PreprocessSettings) -> np.ndarray:
    """Equalisation and bilateral filtering of one image on its own (no second view to match)."""
    out = grey
    if s.equalize:
        out = cv2.LUT(out, _equalizer(out))
    if s.bilateral:
        out = cv2.bilateralFilter(out, s.bilateral_d, s.bilateral_sigma_color, s.bilateral_sigma_space)
    return out


def edges(grey: np.ndarray, s: PreprocessSettings) -> np.ndarray:
    """Canny edge map (0/255) when enabled, else the image itself."""
    if not s.canny:
        return grey
    return cv2.Canny(grey, s.canny_low, s.canny_high)


def preprocess(grey: np.ndarray, s: PreprocessSettings) -> tuple[np.ndarray, np.ndarray]:
    """(image for the matcher, image for the texture mask) of one image."""
    e = enhance(grey, s)
    return edges(e, s), e
