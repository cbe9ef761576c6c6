"""Matchers: one interface by name, int16×16 handling, invalid values, blind strip, texture mask."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from sonify.errors import ParameterError
from sonify.stereo.matching import (MATCHERS, MatcherSettings, SubpixelRefiner, disparity_from_raw, lr_consistent,
                             make_matcher, right_disparity, round_up16, steep_ramps, texture_mask)


def shifted_pair(d: int = 12, h: int = 120, w: int = 160, seed: int = 0):
    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(rng.integers(0, 255, (h, w + d)).astype(np.uint8), (3, 3), 0.8)
    left = base[:, :w]                 # a point at base column p: left x = p, right x = p − d
    right = base[:, d:d + w]
    return np.ascontiguousarray(left), np.ascontiguousarray(right)


@pytest.mark.parametrize("name", sorted(MATCHERS))
def test_constant_shift_recovered(name):
    left, right = shifted_pair(12)
    m = make_matcher(name, MatcherSettings(num_disparities=32, block_size=7))
    raw, d, valid = m.disparity(left, right)
    assert raw.dtype == np.int16
    inner = valid[10:-10, 40:-10]
    assert inner.mean() > 0.9
    assert np.allclose(np.nanmedian(d[10:-10, 40:-10]), 12.0, atol=0.1)


@pytest.mark.parametrize("name", sorted(MATCHERS))
def test_blind_strip_is_invalid(name):
    left, right = shifted_pair(8)
    m = make_matcher(name, MatcherSettings(num_disparities=48, block_size=7, min_disparity=0))
    _, d, valid = m.disparity(left, right)
    assert m.blind_columns == 48
    assert not valid[:, :48].any() and np.all(np.isnan(d[:, :48]))


def test_raw_conversion_invalid_values():
    raw = np.array([[-16, 0, 16, 17, 800]], np.int16)
    d, valid = disparity_from_raw(raw, 0, 16)
    assert valid.tolist() == [[False] * 5]                 # all inside the 16-column blind strip
    raw = np.zeros((1, 20), np.int16)
    raw[0, 16:] = [-16, 0, 16, 17]
    d, valid = disparity_from_raw(raw, 0, 16)
    assert valid[0, 16:].tolist() == [False, True, True, True]    # -16 = (minD - 1)·16 is invalid
    assert d[0, 18] == 1.0 and d[0, 19] == pytest.approx(17 / 16) and np.isnan(d[0, 16])
    raw2 = np.full((1, 40), (4 - 1) * 16, np.int16)               # minDisparity 4: invalid is 48
    d2, v2 = disparity_from_raw(raw2, 4, 16)
    assert not v2.any()


def test_unknown_matcher_and_bad_settings():
    with pytest.raises(ParameterError, match="matcher = 'wls' is not allowed: must be one of sad, sgbm"):
        make_matcher("wls")
    with pytest.raises(ParameterError, match="multiple of 16"):
        make_matcher("sad", MatcherSettings(num_disparities=40))
    with pytest.raises(ParameterError, match="odd"):
        make_matcher("sgbm", MatcherSettings(block_size=4))
    with pytest.raises(ParameterError, match="p1_per_px2"):
        make_matcher("sgbm", MatcherSettings(p1_per_px2=16.0, p2_per_px2=16.0))


def test_sgbm_smoothness_scales_with_the_block():
    m = make_matcher("sgbm", MatcherSettings(block_size=3, p1_per_px2=4.0, p2_per_px2=16.0))
    assert (m._cv.getP1(), m._cv.getP2()) == (36, 144)
    m = make_matcher("sgbm", MatcherSettings(block_size=5))
    assert (m._cv.getP1(), m._cv.getP2()) == (200, 800)      # OpenCV's documented 8·b², 32·b²


def test_texture_mask_rejects_blank_keeps_texture():
    rng = np.random.default_rng(0)
    blank = np.clip(128 + rng.normal(0, 1.5, (60, 80)), 0, 255).astype(np.uint8)
    textured = shifted_pair(0, 60, 80)[0]
    assert texture_mask(blank, 11, 3.0, 2.0).mean() < 0.01
    assert texture_mask(textured, 11, 3.0, 2.0).mean() > 0.95
    assert texture_mask(blank, 11, 0.0).all()


def test_subpixel_refinement_fixes_fractional_shift():
    rng = np.random.default_rng(3)
    h, w, true = 80, 120, 9.3
    base = cv2.GaussianBlur(rng.uniform(0, 255, (h, w + 20)).astype(np.float32), (0, 0), 1.5)
    xs = np.arange(w, dtype=np.float32)
    left = base[:, 10:10 + w]
    right = np.stack([np.interp(xs + 10 + true, np.arange(w + 20), row) for row in base]).astype(np.float32)
    # right(x) = base(x + 10 + true) = left(x + true) → left(x) = right(x - true)
    d0 = np.full((h, w), 9.0, np.float32)
    valid = np.ones((h, w), bool)
    valid[:, :15] = False
    ref = SubpixelRefiner(w, h, iterations=2)
    d, v = ref(left, right, d0, valid)
    assert np.median(d[10:-10, 20:-10]) == pytest.approx(true, abs=0.03)
    assert v is valid or np.array_equal(v, valid)


def test_full_left_right_check_removes_occlusions():
    left, right = shifted_pair(10)
    m = make_matcher("sgbm", MatcherSettings(num_disparities=32, block_size=5))
    raw, d, valid = m.disparity(left, right)
    rr = right_disparity(m, left, right)
    ok = lr_consistent(d, rr, valid)
    assert ok[10:-10, 40:-40].mean() > 0.9                # (the mirrored match is blind at the right edge)
    wrong = np.where(valid, d + 5, np.nan)
    assert not lr_consistent(wrong, rr, valid)[10:-10, 40:-40].any()


def test_round_up16():
    assert [round_up16(x) for x in (0, 1, 16, 16.5, 47)] == [16, 16, 16, 32, 48]


def ramp_row(values):
    d = np.array([values], np.float32)
    return steep_ramps(d, np.isfinite(d), 2, 0.5)[0], np.nan_to_num(d)


def test_steep_ramps_of_raw_sixteenths_is_the_float_form():
    """The front end passes the matcher's raw int16 (sixteenths of a px): the same mask as the float
    form of raw / 16, thresholds on and between sixteenths included, noisy and smooth maps."""
    rng = np.random.default_rng(3)
    for trial in range(6):
        raw = rng.integers(-16, 16 * 80, size=(60, 90)).astype(np.int16)
        if trial % 2:
            raw = cv2.GaussianBlur(raw.astype(np.float32), (0, 0), 2.0).astype(np.int16)
        valid = (raw >= 0) & (rng.random(raw.shape) > 0.1)
        for step, thr in ((2, 0.5), (3, 0.3 + 3 * 0.063 / 0.5), (3, 2.0625), (4, 1.0)):
            want = steep_ramps(raw.astype(np.float32) / 16, valid, step, thr)
            assert np.array_equal(steep_ramps(raw, valid, step, thr), want), (trial, step, thr)


def test_steep_ramps_flags_the_fill_not_edges_poles_or_slopes():
    """steep_ramps(d, valid, step=2, max_rise=0.5 px): a ramp rising on both sides is flagged, its
    last pixel before an invalid band too; a step edge, a 2-px pole, a lone outlier, a slanted
    surface under the bound and a flat surface are kept."""
    nan = np.nan
    flags, _ = ramp_row([4, 4, 4, 4, 4.8, 5.6, 6.4, 7.2, nan, nan, nan, 14, 14, 14, 14, 14])
    assert list(np.flatnonzero(flags)) == [4, 5, 6, 7]            # the fill; not the flat ends
    flags, _ = ramp_row([4] * 6 + [14] * 8)                         # a step edge
    assert not flags.any()
    flags, _ = ramp_row([4] * 6 + [14, 14] + [4] * 6)               # a 2-px pole in front of a wall
    assert not flags.any()
    flags, _ = ramp_row([4] * 6 + [9] + [4] * 6)                    # a lone outlier: up, then down
    assert not flags.any()
    flags, _ = ramp_row([4 + 0.2 * k for k in range(14)])           # a slope of 0.2 px/px: 0.4 per step
    assert not flags.any()
    flags, _ = ramp_row([nan, nan, 4, 4, nan, nan])                 # isolated valid pixels stay
    assert not flags.any()
