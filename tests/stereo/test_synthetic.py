"""Synthetic stereo renderer: exact disparity really is the correspondence; texture and noise."""

from __future__ import annotations

import numpy as np
import pytest

from sonify.errors import ParameterError
from sonify.stereo.synthetic import render_stereo, synthetic_calibration

from _stereo_data import SCENES, rendered


def test_ground_truth_disparity_is_the_correspondence():
    r = rendered("mid")
    h, w = r.left.shape
    ys, xs = np.mgrid[40:h - 40:7, 100:w - 40:7]
    d = r.disparity[ys, xs]
    xr = np.rint(xs - d).astype(int)
    ok = (d > 0) & (xr >= 0)
    # the same world point: intensities agree up to noise (σ = 2 per view) where the truth is smooth
    diff = np.abs(r.left[ys, xs].astype(int) - r.right[ys, np.clip(xr, 0, w - 1)].astype(int))[ok]
    assert np.median(diff) <= 4
    rnd = np.abs(r.left[ys, xs].astype(int) - r.right[ys, np.clip(xr + 7, 0, w - 1)].astype(int))[ok]
    assert np.median(rnd) > 2 * np.median(diff)


def test_depth_label_and_calibration_consistent():
    r = rendered("mid")
    cal = r.calibration
    z = r.depth
    hit = np.isfinite(z)
    assert np.allclose(r.disparity[hit], cal.focal_px * cal.baseline_m / z[hit], rtol=1e-5)
    assert np.all(r.disparity[~hit] == 0) and np.all(r.label[~hit] == -1)
    assert cal.image_size == (640, 480) and cal.doffs == 0
    assert synthetic_calibration(SCENES["mid"]).focal_px == pytest.approx(cal.focal_px)


def test_noise_is_independent_and_seeded():
    a = render_stereo(SCENES["empty"], 96, 72, seed=1)
    b = render_stereo(SCENES["empty"], 96, 72, seed=1)
    c = render_stereo(SCENES["empty"], 96, 72, seed=2)
    assert np.array_equal(a.left, b.left) and not np.array_equal(a.left, c.left)
    flat = render_stereo(SCENES["empty"], 96, 72, noise_sigma=0.0, textured=False)
    sky = flat.label == -1
    assert flat.left[sky].std() < 15 and flat.left[~sky].std() < 1.0


def test_textureless_and_far_sky():
    far = render_stereo(SCENES["empty"], 96, 72, sky="far", noise_sigma=0.0)
    blank = render_stereo(SCENES["empty"], 96, 72, sky="blank", noise_sigma=0.0)
    sky = blank.label == -1
    assert np.abs(np.diff(far.left.astype(float), axis=1))[sky[:, 1:]].mean() > \
        np.abs(np.diff(blank.left.astype(float), axis=1))[sky[:, 1:]].mean()


def test_bad_arguments():
    with pytest.raises(ParameterError):
        render_stereo(SCENES["empty"], 8, 8)
    with pytest.raises(ParameterError):
        render_stereo(SCENES["empty"], 64, 48, sky="cloudy")
