"""Render depth grids made in Python: one grid held for a second, then a wall approaching.

    python examples/render_grid.py [OUT_FOLDER]

A DepthGrid holds distances in metres (NaN = unknown, +inf = free) over a field of view in
degrees. One grid is held and re-timed at `fps`; a list of grids plays at their own times (s).
Writes approach.wav (FLOAT) into OUT_FOLDER (default: the current folder) and prints the
loudness of each half second: louder as the wall comes nearer.
"""

import sys
from pathlib import Path

import numpy as np
import soundfile as sf

from sonify import api
from sonify.grid import DepthGrid

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
rows, cols = 15, 16


def wall(distance_m: float, t: float) -> DepthGrid:
    """A wall across the middle columns at ``distance_m``, free elsewhere, at time ``t`` s."""
    d = np.full((rows, cols), np.inf, dtype=np.float32)
    d[:, 5:11] = distance_m
    return DepthGrid(d, np.ones((rows, cols), np.float32), hfov_deg=60.0, vfov_deg=45.0, t=t)


one = api.render(wall(1.5, 0.0), preset="visual-system", duration=1.0)
print(f"one grid: {one.duration_s:.2f} s, peak {abs(one.audio).max():.3f}")

fps = 15.0
approach = [wall(5.0 - 4.0 * i / 44, i / fps) for i in range(45)]   # 5 m to 1 m in 3 s
r = api.render(approach, preset="visual-system", overrides=["encoder.max_distance_m=6"])
sf.write(out / "approach.wav", r.audio, r.sample_rate, subtype="FLOAT")
half = r.sample_rate // 2
levels = [float(np.sqrt(np.mean(r.audio[i:i + half] ** 2))) for i in range(0, r.audio.shape[0] - half + 1, half)]
print("rms per half second: " + " ".join(f"{x:.4f}" for x in levels))
