"""Full-width matching: every column u is matched for disparities d <= u; only the truly
unobservable (a surface nearer than f·B/(u + doffs) at column u) stays unknown."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from sonify.params import build
from sonify.stereo.calibration import short_calibration
from sonify.stereo.frontend import FrontEnd, FrontEndParams
from sonify.stereo.matching import MATCHERS, MatcherSettings, make_matcher
from sonify.stereo.sources import StereoFrame

from _stereo_data import MOTO_B, MOTO_DOFFS, MOTO_F, motorcycle
from test_matching import shifted_pair


@pytest.mark.parametrize("name", sorted(MATCHERS))
def test_left_strip_matched_where_observable(name):
    d = 12
    left, right = shifted_pair(d)
    m = make_matcher(name, MatcherSettings(num_disparities=48, block_size=7, full_width=True))
    raw, disp, valid = m.disparity(left, right)
    assert m.blind_columns == 0
    assert valid[10:-10, d + 6:48].mean() > 0.9                  # OpenCV's blind strip, observable here
    assert np.allclose(np.nanmedian(disp[10:-10, d + 6:48]), d, atol=0.1)
    u = np.arange(left.shape[1])[None, :]
    assert not np.any(valid & (np.nan_to_num(disp) > u + 0.5))   # never a match outside the right image
    assert not valid[:, : d - 1].any()                           # the surface at d=12 is invisible there


def test_max_disparity_per_column():
    m = make_matcher("sgbm", MatcherSettings(num_disparities=32, block_size=5, full_width=True, censor_px=0.0))
    top = m.max_disparity(50)
    assert top[0] == -1 and top[2] == 0 and top[10] == 8 and top[33] == 31 and top[49] == 31   # u - block // 2
    m = make_matcher("sgbm", MatcherSettings(num_disparities=32, block_size=5, full_width=True))   # censor 1 px
    top = m.max_disparity(50)
    assert top[2] == -1 and top[3] == 0 and top[10] == 7 and top[34] == 31 and top[49] == 31
    bare = make_matcher("sgbm", MatcherSettings(num_disparities=32, block_size=5))
    assert np.all(bare.max_disparity(50)[:32] == -1) and bare.max_disparity(50)[40] == 31


def moto_result(matcher: str):
    left, right, disp = motorcycle()
    h, w = disp.shape
    cal = short_calibration(MOTO_F, MOTO_B, (w, h), doffs=MOTO_DOFFS, source="motorcycle")
    p = build(FrontEndParams, {"matcher": matcher, "match_scale": 0.5, "ground": False, "min_range_m": 1.5,
                               "max_range_m": 20.0}, "test")
    fe = FrontEnd(p, cal, 12, 16, 1.2, 10.0)
    res = fe.process_full(StereoFrame(left, right, 0.0, "motorcycle"))
    mw, mh = fe.match_size
    gt = cv2.resize(np.where(np.isfinite(disp), disp, 0).astype(np.float32), (mw, mh),
                    interpolation=cv2.INTER_NEAREST) * np.float32(mw / w)
    gt_ok = cv2.resize(np.isfinite(disp).astype(np.uint8), (mw, mh), interpolation=cv2.INTER_NEAREST).astype(bool)
    return fe, res, gt, gt_ok


@pytest.mark.parametrize("matcher", ["sgbm", "sad"])
def test_motorcycle_full_width(matcher):
    """Half resolution: most pixels with ground truth get a disparity, the left half too (it was
    OpenCV's blind strip), at the usual error rate; the unobservable stay invalid."""
    fe, res, gt, gt_ok = moto_result(matcher)
    mw = fe.match_size[0]
    u = np.arange(mw)[None, :]
    v = res.valid & gt_ok
    left_half = np.zeros_like(gt_ok)
    left_half[:, : mw // 2] = True
    strip = np.zeros_like(gt_ok)
    strip[:, : fe.num_disparities] = True
    observable = gt_ok & (gt <= fe.matcher.max_disparity(mw)[None, :] + 0.5)   # what the front end claims to see
    bad = v & (np.abs(res.disparity_or_zero - gt) > 2)
    frac, frac_left = v.sum() / gt_ok.sum(), (v & left_half).sum() / (gt_ok & left_half).sum()
    frac_strip = (v & strip & observable).sum() / (strip & observable).sum()
    bad_strip = (bad & strip).sum() / (v & strip).sum()
    print(f"{matcher}: valid {frac:.1%} of ground-truth pixels, left half {frac_left:.1%}, "
          f"observable strip {frac_strip:.1%}; > 2 px off {bad.sum() / v.sum():.1%} (strip {bad_strip:.1%})")
    want = 0.86 if matcher == "sgbm" else 0.75                  # measured 89.0 % and 78.5 %
    assert frac >= want and frac_left >= want - 0.03 and frac_strip >= want - 0.05   # 86.0 / 83.9 %
    assert bad.sum() / v.sum() <= 0.08 and bad_strip <= 0.10      # measured 6.8 / 7.9 % (sgbm)
    unobservable = gt_ok & strip & ~observable
    assert (res.valid & unobservable).sum() <= 0.1 * unobservable.sum()


def test_observable_depth_per_column():
    fe, res, _, _ = moto_result("sgbm")
    z = res.observable_depth_m
    mw = fe.match_size[0]
    assert z is fe.observable_depth_m and z.shape == (mw,)
    g = fe.geometry
    u = np.arange(mw)
    reach = u - fe.block // 2 - fe.matcher.settings.censor_px
    want = g.fb / (np.minimum(reach, fe.num_disparities - 1) + g.doffs)
    want[reach < 0] = np.inf
    assert np.allclose(z, want, rtol=1e-5)
    fin = z[np.isfinite(z)]
    assert np.isinf(z[: fe.block // 2]).all() and np.all(np.diff(fin) <= 0) and z[-1] == pytest.approx(g.fb / (fe.num_disparities - 1 + g.doffs))
    # nothing reported nearer than a column can observe
    d = np.where(res.valid, res.disparity_or_zero, -1)
    assert np.all(d.max(axis=0) <= fe.matcher.max_disparity(mw) + 0.5)
