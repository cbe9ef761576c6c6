"""Shared data for the stereo tests: the Middlebury Motorcycle pair and synthetic scenes (cached)."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

from sonify.scene import Camera, Hole, Scene, SceneObject

MOTO_F, MOTO_B, MOTO_DOFFS = 994.978, 0.193001, 31.086
VFOV = math.degrees(2 * math.atan(math.tan(math.radians(30)) * 0.75))   # square pixels at 4:3, hfov 60


@lru_cache(maxsize=1)
def motorcycle():
    skimage_data = pytest.importorskip("skimage.data")
    left, right, disp = skimage_data.stereo_motorcycle()
    return left[..., ::-1].copy(), right[..., ::-1].copy(), disp          # BGR like cv2.imread


def camera(max_range_m: float = 8.0, pitch_deg: float = 10.0, roll_deg: float = 0.0, height_m: float = 1.2) -> Camera:
    return Camera(height_m=height_m, pitch_deg=pitch_deg, roll_deg=roll_deg, hfov_deg=60.0, vfov_deg=VFOV,
                  max_range_m=max_range_m)


def box(x, y, w=0.6, h=1.2, **kw) -> SceneObject:
    return SceneObject(kind="box", x_m=x, y_m=y, width_m=w, length_m=0.4, height_m=h, **kw)


# Boxes from 0.5 to 8 m (front-face depth), spread so that none hides another.
SCENES = {
    "near": Scene(camera=camera(10.0), objects=(box(0.0, 0.7, 0.5, 0.9), box(-0.55, 1.6, 0.4, 1.0), box(0.9, 1.2, 0.4, 1.0)),
                  name="near"),
    "mid": Scene(camera=camera(10.0), objects=(box(-0.7, 2.5, 0.5), box(0.3, 3.5, 0.8, 1.4), box(1.8, 4.5, 0.8, 1.6)), name="mid"),
    "far": Scene(camera=camera(10.0), objects=(box(-1.2, 5.5, 1.0, 1.8), box(0.5, 6.5, 1.0, 1.8), box(2.6, 8.0, 1.2, 2.0)),
                 name="far"),
    "hole": Scene(camera=camera(8.0), holes=(Hole(x_m=0.0, y_m=2.6, width_m=1.2, length_m=1.0, depth_m=0.4),),
                  objects=(box(1.6, 5.0, 0.8, 1.5),), name="hole"),
    "empty": Scene(camera=camera(8.0), name="empty"),
    "rolled": Scene(camera=camera(8.0, roll_deg=8.0), objects=(box(-0.8, 3.0),), name="rolled"),
}


@lru_cache(maxsize=16)
def rendered(name: str, width: int = 640, height: int = 480, seed: int = 0, textured: bool = True):
    from sonify.stereo.synthetic import render_stereo
    return render_stereo(SCENES[name] if name in SCENES else WALL, width, height, seed=seed, textured=textured)


WALL = Scene(camera=camera(8.0),     # a frontal wall 3 m ahead filling the view above the ground
             objects=(SceneObject(kind="wall", start_m=(-5.0, 3.0), end_m=(5.0, 3.0), height_m=4.0, thickness_m=0.2),),
             ground=True, name="wall")


def observable_truth(fe, disp: np.ndarray) -> np.ndarray:
    """Full-resolution mask: ground-truth pixels whose disparity the front end's matcher can report
    at their column (d·mw/w <= max_disparity(u) + 0.5 px at the matching scale)."""
    w = disp.shape[1]
    mw = fe.match_size[0]
    top = fe.matcher.max_disparity(mw) + np.float32(0.5)
    top_full = top[np.minimum(np.arange(w) * mw // w, mw - 1)]
    with np.errstate(invalid="ignore"):
        return np.isfinite(disp) & (disp * (mw / w) <= top_full[None, :])


def interval_oracle(distance: np.ndarray, disp: np.ndarray, seen: np.ndarray, fb_full: float,
                    doffs: float = 0.0) -> tuple[float, float, float, int]:
    """(right, phantom, farther, cells) over the grid cells answered with a distance whose
    observable truth covers half the cell. An answer is right when its disparity (full-resolution
    px: ``fb_full / z - doffs``) lies between the surface covering 10 % of the cell (the 90th
    percentile of its true disparities) and its nearest real surface (the 99th percentile), each
    with 5 % slack; nearer than that is a phantom, farther is a near surface missed."""
    rows, cols = distance.shape
    h, w = disp.shape
    seen = seen & np.isfinite(disp)
    r_of = np.minimum(np.arange(h) * rows // h, rows - 1)
    c_of = np.minimum(np.arange(w) * cols // w, cols - 1)
    counts = {"right": 0, "phantom": 0, "farther": 0}
    for r in range(rows):
        for c in range(cols):
            block = np.ix_(r_of == r, c_of == c)
            d = disp[block][seen[block]]
            if d.size < 0.5 * seen[block].size or not np.isfinite(distance[r, c]):
                continue
            answer = fb_full / float(distance[r, c]) - doffs
            lo, hi = np.percentile(d, 90) * 0.95, np.percentile(d, 99) * 1.05
            counts["phantom" if answer > hi else "farther" if answer < lo else "right"] += 1
    n = max(sum(counts.values()), 1)
    return counts["right"] / n, counts["phantom"] / n, counts["farther"] / n, n
