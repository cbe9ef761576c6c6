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


def gamma(img: np.ndarray, g: float) -> np.ndarray:
    return np.clip(255.0 * (img / 255.0) ** g + 0.5, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("change", [lambda im: photometric(im, 1.2, -10.0), lambda im: photometric(im, 0.8, 10.0),
                                    lambda im: gamma(im, 0.8), lambda im: gamma(im, 1.25)],
                         ids=["+20%-10", "-20%+10", "gamma0.8", "gamma1.25"])
def test_level_matching_undoes_a_cameras_exposure(change):
    """The right view's levels mapped onto the left's: within half a grey level on average of the
    unchanged view (the change itself: 14-20 levels)."""
    from sonify.stereo.preprocess import match_levels

    rng = np.random.default_rng(0)
    a = cv2.GaussianBlur(rng.uniform(0, 255, (240, 320)).astype(np.float32), (0, 0), 2)
    a = np.clip((a - a.mean()) * 3 + 120, 0, 255).astype(np.uint8)
    b = change(a)
    assert np.abs(b.astype(int) - a).mean() > 10
    assert np.abs(match_levels(b, a).astype(int) - a).mean() <= 0.5


def street_cells_changed(change, match_levels: bool, seeds=(1, 2), frames=6) -> float:
    """The fraction of cells (12x16) whose answer (free / unknown / a distance within 10 %) differs
    between a pair with matched cameras and the same pair with the right view changed, over a
    walk toward boxes, poles and people at 2.5-7 m."""
    import tomllib

    from e2e.walktools import box, camera, pole

    changed = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        text = camera(2.5, f"s{seed}")
        for _ in range(3):
            x, y = rng.uniform(-2, 2), rng.uniform(2.5, 7)
            text += [pole(x, y, 0.05, speed=1.0), box(x, y, 0.5, 0.9, 0.5, speed=1.0),
                     f'[[object]]\nkind = "person"\nx_m = {x}\ny_m = {y}\nvelocity_mps = [0.0, -1.0]\n'][rng.integers(3)]
        sc = Scene.from_table(tomllib.loads(text))
        fes = None
        for k in range(frames):
            r = render_stereo(sc, 640, 480, t=0.3 * k, seed=k, texture_seed=100 + seed)
            if fes is None:
                fes = [FrontEnd(build(FrontEndParams, {"match_levels": match_levels}, "test"), r.calibration,
                                12, 16, 1.2, 10.0) for _ in range(2)]
            b = fes[0].process(StereoFrame(r.left, r.right, 0.3 * k, "a")).distance
            d = fes[1].process(StereoFrame(r.left, change(r.right), 0.3 * k, "b")).distance
            fb, fd = np.isfinite(b), np.isfinite(d)
            with np.errstate(invalid="ignore"):
                changed.append(((fb != fd) | (np.isinf(b) != np.isinf(d))
                                | (fb & fd & (np.abs(d - b) > 0.1 * np.minimum(d, b)))).mean())
    return float(np.mean(changed))


@lru_cache(maxsize=1)
def noise_control() -> float:
    """The same measure for 1 grey level of extra sensor noise in the right view (no exposure change)."""
    return street_cells_changed(lambda im: photometric(im, noise=1.0), True)


@pytest.mark.parametrize("change", [lambda im: photometric(im, 1.2, -10.0), lambda im: gamma(im, 1.25)],
                         ids=["+20%-10", "gamma1.25"])
def test_a_street_grid_holds_under_an_exposure_mismatch(change):
    """With the levels matched, a brighter right camera changes no more cells than 1 grey level of
    extra sensor noise does, measured in the same run (+20 %/-10: 1.4 % of cells against the
    noise's 1.8 %; without the matching 3.3 %)."""
    assert street_cells_changed(change, True) <= max(noise_control(), 0.01)
