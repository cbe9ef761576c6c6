"""Cameras that differ in gain, offset, vignetting and noise: the range still holds.

Textured boxes straight ahead at 1-7 m (63 mm baseline, f = 500 px at 640x480, matching at
320x240): the right image gets +20 % gain and -10 grey levels (and, separately, 35 % corner
vignetting and extra noise); the nearest distance over the box's cells stays within 5 %."""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np
import pytest

from sonify.params import build
from sonify.scene import Scene, SceneObject
from sonify.stereo import grid as gridmod
from sonify.stereo.frontend import FrontEnd, FrontEndParams
from sonify.stereo.matching import SubpixelRefiner
from sonify.stereo.sources import StereoFrame
from sonify.stereo.synthetic import render_stereo

from test_statistic import CAM


def photometric(img: np.ndarray, gain: float = 1.0, offset: float = 0.0, vignette: float = 0.0,
                noise: float = 0.0, seed: int = 5) -> np.ndarray:
    f = img.astype(np.float32) * gain + offset
    if vignette:
        h, w = img.shape
        yy, xx = np.mgrid[0:h, 0:w]
        f *= 1 - vignette * ((xx - w / 2) ** 2 + (yy - h / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
    if noise:
        f += np.random.default_rng(seed).normal(0, noise, img.shape)
    return np.clip(np.rint(f), 0, 255).astype(np.uint8)


@lru_cache(maxsize=8)
def box_scene(y: float):
    sc = Scene(camera=CAM, objects=(SceneObject(kind="box", x_m=0.0, y_m=y + 0.2, width_m=1.2, length_m=0.4,
                                                height_m=1.2),), name=f"box {y}")
    return sc, render_stereo(sc, 640, 480)


def box_range(y: float, matcher: str, **change) -> float:
    sc, r = box_scene(y)
    fe = FrontEnd(build(FrontEndParams, {"matcher": matcher, "max_range_m": 10.0}, "test"), r.calibration,
                  12, 16, 1.2, 10.0)
    right = photometric(r.right, **change)
    for i in range(2):
        g = fe.process(StereoFrame(r.left, right, 0.1 * i, sc.name))
    truth = sc.grid(12, 16, min_height_m=0.15)
    cover = gridmod.cell_any_fraction(r.label == 1, 12, 16) / gridmod.cell_index(480, 640, 12, 16)[1].reshape(12, 16)
    cells = (cover >= 0.5) & np.isfinite(truth.distance)
    z = g.distance[cells]
    assert np.isfinite(z).mean() >= 0.9
    return float(np.nanmin(z) / truth.distance[cells].min() - 1)


@pytest.mark.parametrize("matcher, change", [("sgbm", dict(gain=1.2, offset=-10.0)), ("sgbm", dict(gain=0.8, offset=10.0)),
                                             ("sgbm", dict(vignette=0.35, noise=3.0)),
                                             ("sad", dict(gain=1.2, offset=-10.0))],
                         ids=["sgbm+20%-10", "sgbm-20%+10", "sgbm-vignette+noise", "sad+20%-10"])
def test_box_range_holds(matcher, change):
    errs = [box_range(y, matcher, **change) for y in (1.0, 2.0, 3.0, 5.0, 7.0)]
    print(matcher, change, [f"{e * 100:+.1f}%" for e in errs])        # measured within 4 %
    assert max(abs(e) for e in errs) <= 0.05, errs


def test_refinement_ignores_gain_and_offset():
    """The sub-pixel step on a pure fractional shift: the same answer with the right view's gain and
    offset changed (without the local fit it moved by > 0.1 px)."""
    rng = np.random.default_rng(3)
    h, w, true = 80, 160, 9.3
    base = cv2.GaussianBlur(rng.uniform(0, 255, (h, w + 20)).astype(np.float32), (0, 0), 1.5)
    xs = np.arange(w, dtype=np.float32)
    left = np.clip(base[:, 10:10 + w], 0, 255).astype(np.uint8)
    right_f = np.stack([np.interp(xs + 10 + true, np.arange(w + 20), row) for row in base])
    d0 = np.full((h, w), 9.0, np.float32)
    valid = np.ones((h, w), bool)
    valid[:, :15] = False
    out = []
    for gain, off in ((1.0, 0.0), (1.2, -10.0), (0.8, 10.0)):
        right = np.clip(right_f * gain + off, 0, 255).astype(np.uint8)
        d, _ = SubpixelRefiner(w, h, iterations=2)(left, right, d0.copy(), valid)
        out.append(float(np.median(d[10:-10, 20:-10])))
    assert all(abs(v - true) <= 0.05 for v in out), out
