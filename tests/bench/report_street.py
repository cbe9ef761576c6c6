"""Report (not a test, not collected): the front end and varde-belt on N random street scenes.

    python tests/bench/report_street.py [--scenes 30] [--match-width 320]

The scenes are those of tests/stereo/test_street_scenes.py (boxes, poles, people and walls at
1-7.5 m; exact truth from ``Scene.grid``). Printed over all scenes, on cells outside the blind
columns:
  obstacle cells   cells the truth (15 cm obstacle height) calls an obstacle
  unknown          of those, NaN in the grid
  p50 / p95        relative range error of the answered ones; "> 10 %" how many are off by more
  phantom          answered cells nearer than 0.7x the truth
  missed < 3 m     truth obstacle nearer than 3 m (30 cm height) reported free
  false obstacle   truth free, grid an obstacle nearer than 0.7x max range; "lone": no true
                   obstacle among the cell's 8 neighbours (not the one-cell spill at an edge)
  plane            scenes with a fitted ground plane; the worst height (m) and pitch (deg) error
  belt             scenes where varde-belt's motor duties from the grid equal those from the truth
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", "stereo"), os.path.join(HERE, "..")]

from test_street_scenes import CAM, COLS, MAX_RANGE, ROWS, processed, street  # noqa: E402
from e2e.test_street_belt import decide  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=30)
    ap.add_argument("--match-width", type=int, default=320, choices=(320, 640))
    a = ap.parse_args(argv)
    errs, n = [], dict(obstacle=0, unknown=0, phantom=0, missed=0, false=0, lone=0, planes=0, belt=0)
    dh = dp = 0.0
    for i in range(a.scenes):
        res, g, t15, t30, _ = processed(i, a.match_width)
        z, zt = g.distance, t15.distance
        obst = np.isfinite(zt) & ~g.masks["blind"]
        ans = obst & np.isfinite(z)
        n["obstacle"] += int(obst.sum())
        n["unknown"] += int((obst & np.isnan(z)).sum())
        errs.extend(np.abs(z[ans] / zt[ans] - 1).tolist())
        n["phantom"] += int((ans & (z < 0.7 * zt)).sum())
        n["missed"] += int((np.isfinite(t30.distance) & (t30.distance < 3.0) & np.isposinf(z) & ~g.masks["blind"]).sum())
        false = np.isposinf(zt) & np.isfinite(z) & (z < 0.7 * MAX_RANGE)
        padded = np.pad(np.isfinite(zt), 1)
        near = np.zeros_like(false)
        for dr in range(3):
            for dc in range(3):
                near |= padded[dr:dr + ROWS, dc:dc + COLS]
        n["false"] += int(false.sum())
        n["lone"] += int((false & ~near).sum())
        if res.ground.plane is not None:
            n["planes"] += 1
            dh = max(dh, abs(res.ground.height_m - CAM.height_m))
            dp = max(dp, abs(res.ground.pitch_deg - CAM.pitch_deg))
        n["belt"] += decide(g)[1] == decide(street(i).grid(ROWS, COLS))[1]
    e = np.array(errs)
    print(f"{a.scenes} random street scenes, matching {a.match_width} px wide, {ROWS}x{COLS} grid")
    print(f"  obstacle cells {n['obstacle']}  unknown {n['unknown']}  p50 {np.median(e):.1%}  "
          f"p95 {np.percentile(e, 95):.1%}  > 10 % {int((e > 0.1).sum())}  phantom {n['phantom']}")
    print(f"  missed < 3 m {n['missed']}  false obstacle {n['false']} (lone {n['lone']})")
    print(f"  plane {n['planes']} of {a.scenes} (worst height error {dh:.3f} m, pitch {dp:.2f} deg)")
    print(f"  belt: varde-belt duties equal to the truth's in {n['belt']} of {a.scenes}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
