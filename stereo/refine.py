"""Sub-pixel refinement of a disparity map against the images, robust to the cameras' photometry.

OpenCV's SGBM interpolates its sub-pixel disparity with a parabola through penalised costs and
locks towards integers (measured here: ±0.17 px biases on synthetic boxes, 7 % of depth at 8 m
when matching 320 px wide). :class:`SubpixelRefiner` removes that with Gauss–Newton steps on the
images themselves, after matching the right view's local gain and offset to the left's
(:class:`PhotometricFit`): left and right cameras differ in exposure, gain and vignetting, and a
step that solves I_L ≈ I_R on raw intensities is biased by any such difference.

All disparities are in matching pixels (float32, 0 where not valid); images are 8-bit grey at the
matching size.
"""

from __future__ import annotations

import math

import cv2
import numpy as np


class PhotometricFit:
    """Local gain a and offset b that map the warped right view onto the left (I_L ≈ a·I_R + b).

    The fit is per ``step``² block of the matching image, from the valid pixels of the ``window``²
    blocks around it (blocks with under a fifth of their pixels valid take the global fit of the
    whole frame), then interpolated to every pixel. Gain and offset vary slowly across a frame
    (exposure, gain, vignetting), so the moments come from every ``sample``-th pixel of every
    ``sample``-th row: a 16² block still holds 64 samples at ``sample`` = 2, and the fit costs a
    quarter of a dense one. Measured on textured boxes at 1-7 m: right camera +20 % gain −10
    levels, and 35 % corner vignetting on one camera plus noise, all within 3 % (a single global
    fit: 10 %; no fit: the box at 7 m 10 % nearer). Fitting the unwarped images, or counting
    unmatched pixels, made the near ground worse."""

    def __init__(self, left: np.ndarray, mask: np.ndarray, step: int = 16, window: int = 3, sample: int = 2) -> None:
        """``left``: the left view (uint8 or float32, h × w); ``mask``: uint8 0/1 valid pixels."""
        h, w = left.shape
        self.shape, self.sample, self.window = (h, w), max(1, int(sample)), int(window)
        self.blocks = (max(1, w // step), max(1, h // step))
        s = self.sample
        self.m = np.ascontiguousarray(mask[::s, ::s], dtype=np.float32)
        self.enough = cv2.countNonZero(self.m) >= 16
        if not self.enough:
            return
        ls = np.ascontiguousarray(left[::s, ::s], dtype=np.float32)
        lm = cv2.multiply(ls, self.m)
        self.small_l = [self._block_mean(x) for x in (self.m, lm, cv2.multiply(lm, ls))]

    def _block_mean(self, img: np.ndarray) -> np.ndarray:
        return cv2.resize(img, self.blocks, interpolation=cv2.INTER_AREA)

    def apply(self, warped: np.ndarray) -> np.ndarray:
        """``warped`` (float32 h × w, the right view at x − d) with the fitted gain and offset
        applied: a new float32 image. Unchanged (the same array) when too few pixels are valid."""
        if not self.enough:
            return warped
        s = self.sample
        rs = np.ascontiguousarray(warped[::s, ::s])
        rm = cv2.multiply(rs, self.m)
        sm, slm, sll = self.small_l
        srm, srr = self._block_mean(rm), self._block_mean(cv2.multiply(rm, rs))
        # the global fit from the same block means (blocks of equal size: the masked moments)
        t = [float(x.sum(dtype=np.float64)) for x in (sm, slm, srm, sll, srr)]
        ml, mr = t[1] / t[0], t[2] / t[0]
        gl = math.sqrt(max(t[3] / t[0] - ml * ml, 0.0))
        gr = math.sqrt(max(t[4] / t[0] - mr * mr, 0.0))
        a0 = min(max(gl / max(gr, 1e-3), 0.5), 2.0)
        b0 = ml - a0 * mr
        k = (self.window, self.window)
        n, sl, sr, sll_, srr_ = (cv2.blur(x, k, borderType=cv2.BORDER_REFLECT) for x in (sm, slm, srm, sll, srr))
        nz = np.maximum(n, 1e-6)
        mu_l, mu_r = sl / nz, sr / nz
        var_l, var_r = sll_ / nz - mu_l * mu_l, srr_ / nz - mu_r * mu_r
        a = np.sqrt(np.maximum(var_l, 1.0) / np.maximum(var_r, 1.0))
        np.clip(a, 0.5, 2.0, out=a)
        b = mu_l - a * mu_r
        few = n < 0.2                                   # under a fifth of the window's pixels matched
        a[few], b[few] = a0, b0
        h, w = self.shape
        out = cv2.multiply(warped, cv2.resize(a, (w, h), interpolation=cv2.INTER_LINEAR))
        return cv2.add(out, cv2.resize(b, (w, h), interpolation=cv2.INTER_LINEAR), dst=out)


class SubpixelRefiner:
    """Gauss–Newton refinement of a disparity map against the images (removes pixel locking).

    One step solves I_L(x) ≈ a·I_R(x − d − δ) + b for δ in a ``window``² box: δ = −Σ e·g / Σ g²
    with e = I_L − (a·I_R(x − d) + b) and g its gradient at x − d, over valid pixels (a, b from
    :class:`PhotometricFit`); |δ| is clipped to 0.5 px per step, and a pixel keeps the matcher's
    value where the box holds too little gradient. Two steps take the locking bias under 0.02 px.
    """

    def __init__(self, width: int, height: int, window: int = 7, iterations: int = 2) -> None:
        self.xs = np.tile(np.arange(width, dtype=np.float32), (height, 1))
        self.ys = np.tile(np.arange(height, dtype=np.float32)[:, None], (1, width))
        self.window, self.iterations = window, iterations
        self.min_den = window * window * 1.0       # mean |∂I/∂x| of at least 1 grey level per pixel
        self._cropped: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def _maps(self, x0: int) -> tuple[np.ndarray, np.ndarray]:
        """The pixel coordinate maps of columns x0.. (contiguous, cached)."""
        if x0 == 0:
            return self.xs, self.ys
        if x0 not in self._cropped:
            self._cropped[x0] = (np.ascontiguousarray(self.xs[:, x0:]), np.ascontiguousarray(self.ys[:, x0:]))
        return self._cropped[x0]

    def __call__(self, left: np.ndarray, right: np.ndarray, d: np.ndarray, valid: np.ndarray,
                 max_misalignment_px: float = 0.0, zeroed: bool = False,
                 skip_columns: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(refined float32 disparity, 0 where not valid; valid mask). With ``max_misalignment_px``
        > 0, pixels whose window still disagrees after the refinement by more than that (the RMS
        zero-mean residual over the RMS gradient: a misalignment in pixels) become invalid: SGBM's
        smear into blank areas beside a strong edge misplaces the edge and fails this test.
        ``zeroed``: ``d`` is already float32 and 0 where not valid; it is then refined in place.
        ``skip_columns``: the first columns are known not valid (the blind strip) and are not
        processed (a margin keeps the result exactly as without it)."""
        dd = d if zeroed else np.where(valid, d, np.float32(0)).astype(np.float32, copy=False)
        if self.iterations <= 0 and max_misalignment_px <= 0:
            return dd, valid
        x0 = max(0, skip_columns - 8) if max_misalignment_px <= 0 else 0   # > Sobel + box radius
        if x0 >= dd.shape[1] - 1:
            return dd, valid
        L = left.astype(np.float32) if max_misalignment_px > 0 else np.ascontiguousarray(left[:, x0:])
        R = right.astype(np.float32)
        vm = np.ascontiguousarray(valid[:, x0:]).view(np.uint8) if valid.dtype == np.bool_ \
            else valid[:, x0:].astype(np.uint8)
        xs, ys = self._maps(x0)
        ddc = dd[:, x0:] if x0 == 0 else np.ascontiguousarray(dd[:, x0:])
        mapx = np.empty_like(xs)
        box = np.ones(self.window, np.float32)       # un-normalised box sums as a separable filter (faster)
        fit = PhotometricFit(L, vm) if self.iterations > 0 else None
        for _ in range(self.iterations):
            np.subtract(xs, ddc, out=mapx)
            rw = fit.apply(cv2.remap(R, mapx, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE))
            gm = cv2.Sobel(rw, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
            cv2.multiply(gm, vm, dst=gm, dtype=cv2.CV_32F)                 # gradient on valid pixels only
            e = cv2.subtract(L, rw, dtype=cv2.CV_32F)
            num = cv2.sepFilter2D(cv2.multiply(e, gm, dst=e), cv2.CV_32F, box, box)
            den = cv2.sepFilter2D(cv2.multiply(gm, gm, dst=gm), cv2.CV_32F, box, box)   # Σ m·g² (m is 0/1)
            # enough gradient to align (den >= min_den), else keep the matcher's value
            upd = cv2.bitwise_and(cv2.compare(den, float(self.min_den), cv2.CMP_GE), vm)
            delta = cv2.divide(num, cv2.max(den, float(self.min_den), dst=den), dst=num, scale=-1.0)
            cv2.max(cv2.min(delta, 0.5, dst=delta), -0.5, dst=delta)     # |δ| <= 0.5 px (cv2: ~5x np.clip)
            cv2.add(ddc, delta, dst=ddc, mask=upd)
        if x0:
            dd[:, x0:] = ddc
        if max_misalignment_px > 0:
            rw = cv2.remap(R, self.xs - dd, self.ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            g = cv2.Sobel(rw, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
            e = L - rw
            ke = (5, 5)
            e_mean = cv2.boxFilter(e, -1, ke)
            e_var = cv2.boxFilter(e * e, -1, ke) - e_mean * e_mean
            g_var = cv2.boxFilter(g * g, -1, ke)
            ok = e_var <= np.float32(max_misalignment_px ** 2) * g_var + np.float32(4.0)   # + sensor noise (2 grey levels)
            valid = valid & ok
        return dd, valid
