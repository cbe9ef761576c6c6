"""Middlebury 2006 "Aloe" (as Debian's opencv-doc ships it) against the interval oracle.

The pair and its ground truth come from ``apt-get install opencv-doc`` (.ci/run installs it);
``SONIFY_ALOE_DIR`` names another folder holding aloeL.jpg, aloeR.jpg and aloeGT.png. Geometry
and loading as tests/bench/report_aloe.py (f = 3740 px, B = 160 mm at full size, doffs unknown
so 0: the oracle compares disparities, which doffs does not change)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from sonify.stereo.calibration import from_dict
from sonify.stereo.frontend import frontend_from_preset
from sonify.stereo.sources import StereoFrame

from _stereo_data import interval_oracle, observable_truth

DATA = os.environ.get("SONIFY_ALOE_DIR", "/usr/share/doc/opencv-doc/examples/data")
FOCAL_PX, BASELINE_M = 3740.0, 0.160


def aloe():
    import cv2

    paths = [os.path.join(DATA, n) for n in ("aloeL.jpg", "aloeR.jpg", "aloeGT.png")]
    if not all(os.path.isfile(p) for p in paths):
        pytest.skip(f"no Aloe pair in {DATA} (apt-get install opencv-doc, or set SONIFY_ALOE_DIR)")
    left, right = cv2.imread(paths[0]), cv2.imread(paths[1])
    gt = cv2.imread(paths[2], cv2.IMREAD_UNCHANGED).astype(np.float32)
    gt[gt == 0] = np.nan
    return left, right, gt


#: measured (right, phantom, farther) on the 12x16 grid, nearest statistic, 2026-12-18: both
#: resolutions meet the requirement (>= 90 % right, <= 1 % phantom, <= 5 % farther). Full
#: resolution used to read 91.3 / 0 / 8.7 %: the leaves' nearest surfaces are slanted, so at full
#: resolution their disparities spread over 5-10 px and a fixed ±0.5 px support window held only
#: 0.1-3 % of the cell (under the 5 % support); the window is now at least ±1 % of d
#: (``nearest_window_frac``).
MEASURED = {0.5: (0.983, 0.0, 0.017), 1.0: (0.989, 0.0, 0.011)}


@pytest.mark.parametrize("scale", [0.5, 1.0])
def test_aloe_interval_oracle(scale, record_property):
    left, right, disp = aloe()
    h, w = disp.shape
    cal = from_dict({"focal_px": FOCAL_PX, "baseline_m": BASELINE_M, "cx": (w - 1) / 2, "cy": (h - 1) / 2,
                     "doffs": 0.0, "image_size": [w, h]}, "aloe")
    fe = frontend_from_preset({"frontend": {"match_scale": scale, "ground": False, "min_range_m": 2.5,
                                            "max_range_m": 20.0}, "grid": {"rows": 12, "cols": 16}}, cal, "aloe")
    g = fe.process(StereoFrame(left, right, 0.0, "aloe"))
    right_, phantom, farther, n = interval_oracle(g.distance, disp, observable_truth(fe, disp), FOCAL_PX * BASELINE_M)
    record_property("oracle", (right_, phantom, farther, n))
    print(f"aloe 12x16 at {scale}: right {right_:.1%} phantom {phantom:.1%} farther {farther:.1%} ({n} cells)")
    assert n >= 150
    m_right, m_phantom, m_farther = MEASURED[scale]
    assert right_ >= min(0.90, m_right - 0.01)
    assert phantom <= max(0.01, m_phantom + 0.006)
    assert farther <= max(0.05, m_farther + 0.006)
    assert right_ >= 0.90 and phantom <= 0.01 and farther <= 0.05
