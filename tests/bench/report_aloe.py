"""Report (not a test, not collected): the stereo front end on Middlebury 2006 "Aloe" (opencv-doc).

    python tests/bench/report_aloe.py [--data DIR]

DIR holds aloeL.jpg, aloeR.jpg and aloeGT.png as the opencv-doc package ships them
(``usr/share/doc/opencv-doc/examples/data``). These are the full-size views (1282x1110) and
aloeGT.png is the left view's disparity in full-size pixels (0 = unknown; checked against block
matches: right x = left x - d). Geometry: f = 3740 px, B = 160 mm at full size. The dataset's
doffs is not shipped here, so doffs = 0: every error below is a relative *disparity* error, which
equals the relative depth error only for the real doffs (relative depth error = relative error of
d + doffs); the metric depths themselves (2.8-14 m here) are not the scene's.

Evaluation as for Motorcycle (tests/stereo/test_statistic.py): matching at half size, ground
removal off (a close-up of a plant: the street camera prior has no ground to find), and the truth
per cell = the same statistic on the ground truth at the matching scale, restricted to the pixels
each match column can observe. Printed per grid (rows x cols) and statistic:
  cells with GT   cells whose pixels are >= 50 % known in aloeGT.png
  answered        of those, the fraction with a distance or free (not NaN)
  p95             95th percentile of |z - z_true| / z_true over the answered finite cells
  phantom         cells reported nearer than 0.7x the nearest true surface in the cell (the
                  "nearest" statistic over all its known GT pixels, observable or not);
                  "vs px": nearer than 0.7x the cell's nearest known GT pixel (a leaf covering
                  under the statistic's 5 % support is a real surface, not a phantom)
"""

from __future__ import annotations

import argparse
import os
import sys

import cv2
import numpy as np

from sonify.stereo import grid as gridmod
from sonify.stereo.calibration import from_dict
from sonify.stereo.frontend import frontend_from_preset
from sonify.stereo.sources import StereoFrame

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "stereo"))
from _stereo_data import observable_truth  # noqa: E402

DATA = "/usr/share/doc/opencv-doc/examples/data"   # apt-get install opencv-doc
FOCAL_PX, BASELINE_M, DOFFS = 3740.0, 0.160, 0.0     # full size; doffs unknown here (see above)
SCALE = 0.5
GRIDS = ((12, 16), (16, 15))                           # rows x cols, as the Motorcycle tests
STATISTICS = ("nearest", "p90")
PHANTOM = 0.7


def load(data: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(left BGR, right BGR, GT disparity in full-size px with NaN = unknown)."""
    paths = [os.path.join(data, n) for n in ("aloeL.jpg", "aloeR.jpg", "aloeGT.png")]
    left, right = cv2.imread(paths[0]), cv2.imread(paths[1])
    gt = cv2.imread(paths[2], cv2.IMREAD_UNCHANGED)
    if left is None or right is None or gt is None:
        sys.exit(f"report_aloe: cannot read the Aloe images in {data}")
    disp = gt.astype(np.float32)
    disp[gt == 0] = np.nan
    return left, right, disp


def evaluate(left, right, disp, rows: int, cols: int, statistic: str) -> dict:
    h, w = disp.shape
    cal = from_dict({"focal_px": FOCAL_PX, "baseline_m": BASELINE_M, "cx": (w - 1) / 2, "cy": (h - 1) / 2,
                     "doffs": DOFFS, "image_size": [w, h]}, "aloe")
    # min_range 2.5 m covers the nearest GT disparity (211 px full, 105.5 px at half); all GT is
    # nearer than 14 m, so max_range 20 m leaves nothing legitimately free.
    fe = frontend_from_preset({"frontend": {"match_scale": SCALE, "ground": False, "statistic": statistic,
                                            "min_range_m": 2.5, "max_range_m": 20.0},
                               "grid": {"rows": rows, "cols": cols}}, cal, "aloe")
    g = fe.process(StereoFrame(left, right, 0.0, "aloe"))
    ok = np.isfinite(disp)
    has = gridmod.cell_any_fraction(ok, rows, cols) >= 0.5 * gridmod.cell_index(h, w, rows, cols)[1].reshape(rows, cols)
    seen = observable_truth(fe, disp)
    s = fe.match_size[0] / w
    d_max = float(disp[ok].max() * s)
    fb = FOCAL_PX * s * BASELINE_M

    def truth(mask: np.ndarray, stat: str) -> np.ndarray:
        st = gridmod.disparity_grid(np.where(mask, disp * s, 0), mask, mask, rows, cols, stat, d_max=d_max,
                                    nearest=fe.nearest)
        with np.errstate(divide="ignore"):
            return fb / (st.value + DOFFS * s)

    zt = truth(seen, statistic)                 # same statistic, observable pixels
    z_near = truth(ok, "nearest")               # nearest true surface, all known pixels
    z_min = truth(ok, "min")                    # nearest known GT pixel (a leaf too small for "nearest")
    z = g.distance
    answered = has & ~np.isnan(z)
    both = has & np.isfinite(z) & np.isfinite(zt)
    err = np.abs(z[both] - zt[both]) / zt[both]
    with np.errstate(invalid="ignore"):
        phantom = has & np.isfinite(z) & np.isfinite(z_near) & (z < PHANTOM * z_near)
        phantom_px = has & np.isfinite(z) & np.isfinite(z_min) & (z < PHANTOM * z_min)
    return {"cells": int(has.sum()), "answered": float(answered.sum() / max(has.sum(), 1)),
            "free": int((has & np.isposinf(z)).sum()), "blind": int((has & g.masks["blind"]).sum()),
            "compared": int(both.sum()), "p95": float(np.percentile(err, 95)) if err.size else float("nan"),
            "median": float(np.median(err)) if err.size else float("nan"), "phantom": int(phantom.sum()),
            "phantom_px": int(phantom_px.sum()),
            "match": fe.match_size, "nd": fe.num_disparities}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=DATA, help="folder with aloeL.jpg, aloeR.jpg, aloeGT.png")
    a = ap.parse_args()
    left, right, disp = load(a.data)
    print(f"Aloe {disp.shape[1]}x{disp.shape[0]}, GT disparity {np.nanmin(disp):.0f}-{np.nanmax(disp):.0f} px, "
          f"matching at {SCALE}; doffs = 0: errors are relative disparity errors")
    print(f"{'grid':>6} {'statistic':>9} {'GT cells':>8} {'answered':>8} {'free':>4} {'blind':>5} "
          f"{'compared':>8} {'median':>7} {'p95':>7} {'phantom':>7} {'vs px':>5}")
    for rows, cols in GRIDS:
        for stat in STATISTICS:
            r = evaluate(left, right, disp, rows, cols, stat)
            print(f"{rows:>3}x{cols:<2} {stat:>9} {r['cells']:>8} {r['answered'] * 100:>7.1f}% {r['free']:>4} "
                  f"{r['blind']:>5} {r['compared']:>8} {r['median'] * 100:>6.1f}% {r['p95'] * 100:>6.1f}% "
                  f"{r['phantom']:>7} {r['phantom_px']:>5}")
    print(f"(matching {r['match'][0]}x{r['match'][1]}, {r['nd']} disparities; phantom = nearer than "
          f"{PHANTOM}x the nearest true surface in the cell; vs px: than its nearest known GT pixel)")


if __name__ == "__main__":
    main()
