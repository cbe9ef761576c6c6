"""Image preprocessing before matching (the Varde seed's chain), each step switchable.

grey → resize to the matching size (INTER_AREA) → histogram equalisation → bilateral filter →
Canny edges. Equalisation and Canny change what the matcher sees; the texture mask is computed on
the grey image before Canny (edge maps are binary and would make every edge "textured").
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from sonify.errors import InputError


@dataclass(frozen=True)
class PreprocessSettings:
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


def enhance(grey: np.ndarray, s: PreprocessSettings) -> np.ndarray:
    """Equalisation and bilateral filtering (what the texture mask also sees)."""
    out = grey
    if s.equalize:
        out = cv2.equalizeHist(out)
    if s.bilateral:
        out = cv2.bilateralFilter(out, s.bilateral_d, s.bilateral_sigma_color, s.bilateral_sigma_space)
    return out


def edges(grey: np.ndarray, s: PreprocessSettings) -> np.ndarray:
    """Canny edge map (0/255) when enabled, else the image itself."""
    if not s.canny:
        return grey
    return cv2.Canny(grey, s.canny_low, s.canny_high)


def preprocess(grey: np.ndarray, s: PreprocessSettings) -> tuple[np.ndarray, np.ndarray]:
    """(image for the matcher, image for the texture mask)."""
    e = enhance(grey, s)
    return edges(e, s), e
