"""Benchmark: the whole front end vs the bare OpenCV matcher on the same frames, one thread.

:func:`bench_frontend` returns a dict (for ``sonify bench --json``). For each matcher and matching
size it times, on the same synthetic frames in the same run with cv2.setNumThreads(1):

- ``matcher_ms``: the bare ``cv2.StereoBM/StereoSGBM.compute`` on grey images already at the
  matching size (same settings as the front end uses, without its padding: OpenCV's own output,
  which leaves the first numDisparities columns blind);
- ``frontend_ms``: ``FrontEnd.process`` (check, rectify, grey, resize, preprocess, full-width match
  of the left-padded pair, periodic-texture check, texture mask, sub-pixel step, ground RANSAC, grid);
- ``ratio`` = frontend / matcher, and ``fps`` = 1000 / frontend_ms;
- ``stages_ms``: the front end's own per-stage medians (prepare, preprocess, match, disparity,
  ground, grid; see FrontEndResult.timings_ms); the text report adds ``padded`` = its match stage
  over the bare matcher (the full-width padding's cost: the ratio's floor) and a line of stages.

Times are medians over the frames (after one warm-up); the machine's noise makes single runs vary.
Tests never assert wall times.
"""

from __future__ import annotations

import math
import platform
import time
from typing import Any, Sequence

import cv2
import numpy as np


def _scene():
    from sonify.scene import Camera, Scene, SceneObject
    vf = math.degrees(2 * math.atan(math.tan(math.radians(30)) * 0.75))
    cam = Camera(height_m=1.2, pitch_deg=10, hfov_deg=60, vfov_deg=vf, max_range_m=8)
    objs = (SceneObject(kind="box", x_m=-0.9, y_m=2.0, width_m=0.6, height_m=1.0),
            SceneObject(kind="box", x_m=1.2, y_m=4.5, width_m=1.0, height_m=1.6),
            SceneObject(kind="pole", x_m=0.2, y_m=3.0, radius_m=0.05, height_m=2.2),
            SceneObject(kind="person", x_m=-0.3, y_m=6.0, velocity_mps=(0.0, -0.8)))
    return Scene(camera=cam, objects=objs, name="bench")


def bench_frontend(frames: int = 15, sizes: Sequence[tuple[int, int]] = ((320, 240), (640, 480)),
                   matchers: Sequence[str] = ("sad", "sgbm"), input_size: tuple[int, int] = (640, 480),
                   seed: int = 0, overrides: dict[str, Any] | None = None, rectify: bool = True) -> dict[str, Any]:
    """Run the benchmark; ``overrides`` are extra ``[frontend]`` keys (e.g. {"subpixel_iterations": 0}).
    With ``rectify`` the front end gets the full-form calibration of the same ideal rig, so the
    per-frame cost includes the two cv2.remap calls a real calibrated camera needs."""
    from sonify.params import build
    from dataclasses import replace

    from sonify.stereo.frontend import FrontEnd, FrontEndParams
    from sonify.stereo.matching import make_matcher
    from sonify.stereo.sources import SyntheticSource
    from sonify.stereo.preprocess import resize, to_grey

    scene = _scene()
    src = SyntheticSource(scene, fps=10.0, duration_s=frames / 10.0, width=input_size[0], height=input_size[1],
                          seed=seed)
    data = list(src)
    from sonify.stereo.calibration import ideal_full_calibration
    calibration = ideal_full_calibration(src.calibration) if rectify else src.calibration
    old_threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    results = []
    try:
        for name in matchers:
            for mw, mh in sizes:
                fe = FrontEnd(build(FrontEndParams, {"matcher": name, "match_width": mw, "match_height": mh,
                                                      "max_range_m": 8.0, **(overrides or {})}, "bench"),
                              calibration, 12, 16, scene.camera.height_m, scene.camera.pitch_deg)
                grey = [(resize(to_grey(f.left), mw, mh), resize(to_grey(f.right), mw, mh)) for f in data]
                bare = make_matcher(name, replace(fe.matcher.settings, full_width=False))
                fe.process(data[0])
                bare.compute(*grey[0])
                t_fe, t_m, stages = [], [], []
                for f, (gl, gr) in zip(data, grey):   # interleaved, so both see the same machine load
                    a = time.perf_counter()
                    bare.compute(gl, gr)
                    b = time.perf_counter()
                    fe.process(f)
                    c = time.perf_counter()
                    t_m.append((b - a) * 1e3)
                    t_fe.append((c - b) * 1e3)
                    stages.append(fe.last.timings_ms)
                fe_ms, m_ms = float(np.median(t_fe)), float(np.median(t_m))
                results.append({"matcher": name, "match_size": [mw, mh], "frames": len(data),
                                "num_disparities": fe.num_disparities, "block_size": fe.block,
                                "matcher_ms": round(m_ms, 3), "frontend_ms": round(fe_ms, 3),
                                "ratio": round(fe_ms / m_ms, 3), "fps": round(1000.0 / fe_ms, 1),
                                "matcher_fps": round(1000.0 / m_ms, 1),
                                "stages_ms": {k: round(float(np.median([s[k] for s in stages])), 3)
                                              for k in stages[0]}})
    finally:
        cv2.setNumThreads(old_threads)
    return {"benchmark": "stereo front end vs bare OpenCV matcher", "threads": 1, "input_size": list(input_size),
            "overrides": dict(overrides or {}), "rectify": rectify,
            "cv2": cv2.__version__, "numpy": np.__version__, "machine": platform.machine(),
            "python": platform.python_version(), "results": results}


def format_report(report: dict[str, Any]) -> str:
    lines = [f"{report['benchmark']} (one thread, input {report['input_size'][0]}x{report['input_size'][1]}, "
             f"cv2 {report['cv2']})",
             f"{'matcher':8} {'match':>9} {'bare ms':>8} {'front ms':>9} {'ratio':>6} {'fps':>6} {'padded':>7}"]
    for r in report["results"]:
        st = r.get("stages_ms", {})
        # the front end's own (left-padded, full-width) match over the bare one: the floor of the ratio
        padded = st["match"] / r["matcher_ms"] if "match" in st and r["matcher_ms"] > 0 else float("nan")
        lines.append(f"{r['matcher']:8} {r['match_size'][0]:>4}x{r['match_size'][1]:<4} {r['matcher_ms']:>8.2f} "
                     f"{r['frontend_ms']:>9.2f} {r['ratio']:>6.2f} {r['fps']:>6.1f} {padded:>7.2f}")
        if st:
            lines.append("  stages ms: " + " ".join(f"{k} {v:.2f}" for k, v in st.items() if k != "total"))
    return "\n".join(lines)
