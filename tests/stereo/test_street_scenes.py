"""Random street scenes with exact truth: what the walker's grid must get right in general, not on
one hand-made scene. Each scene holds 1-4 boxes, poles, people and walls at 1-7.5 m, rendered as a
textured stereo pair (63 mm baseline, 640x480, f = 500 px, camera 1.2 m high pitched 10°) and
matched at 320x240 with the default front end; the truth is ``Scene.grid`` (36 rays a cell)."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

from sonify.params import build
from sonify.scene import Camera, Scene, SceneObject
from sonify.stereo.frontend import FrontEnd, FrontEndParams
from sonify.stereo.sources import StereoFrame
from sonify.stereo.synthetic import render_stereo

ROWS, COLS, N_SCENES, MAX_RANGE = 12, 16, 16, 8.0
CAM = Camera(height_m=1.2, pitch_deg=10.0, hfov_deg=math.degrees(2 * math.atan(320 / 500)),
             vfov_deg=math.degrees(2 * math.atan(240 / 500)), max_range_m=MAX_RANGE)


def street(i: int) -> Scene:
    rng = np.random.default_rng(100 + i)
    objs = []
    for _ in range(int(rng.integers(1, 5))):
        kind = rng.choice(["box", "pole", "person", "wall"], p=[0.4, 0.25, 0.2, 0.15])
        y = float(rng.uniform(1.0, 7.5))
        x = float(rng.uniform(-0.7, 0.7) * y * 0.6)
        if kind == "box":
            objs.append(SceneObject(kind="box", x_m=x, y_m=y, width_m=float(rng.uniform(0.3, 1.2)), length_m=0.4,
                                    height_m=float(rng.uniform(0.3, 1.8))))
        elif kind == "pole":
            objs.append(SceneObject(kind="pole", x_m=x, y_m=y, radius_m=float(rng.uniform(0.03, 0.12)),
                                    height_m=float(rng.uniform(1.0, 2.5))))
        elif kind == "person":
            objs.append(SceneObject(kind="person", x_m=x, y_m=y))
        else:
            objs.append(SceneObject(kind="wall", start_m=(x - 1.5, y), end_m=(x + 1.5, y + float(rng.uniform(-1, 1))),
                                    height_m=float(rng.uniform(0.5, 3.0))))
    return Scene(camera=CAM, objects=tuple(objs), name=f"street {i}")


@lru_cache(maxsize=N_SCENES)
def scene_and_render(i: int):
    sc = street(i)
    return sc, render_stereo(sc, 640, 480, seed=i, texture_seed=500 + i)


@lru_cache(maxsize=2 * N_SCENES)
def processed(i: int, match_width: int = 320):
    """(front-end result, grid, exact grid with 15 cm and with 30 cm obstacle height, render)."""
    sc, r = scene_and_render(i)
    fe = FrontEnd(build(FrontEndParams, {"max_range_m": MAX_RANGE, "match_width": match_width, "match_height": 0},
                        "test"), r.calibration, ROWS, COLS, CAM.height_m, CAM.pitch_deg)
    g = fe.process(StereoFrame(r.left, r.right, 0.0, sc.name))
    return fe.last, g, sc.grid(ROWS, COLS, min_height_m=0.15), sc.grid(ROWS, COLS, min_height_m=0.3), r


@pytest.mark.parametrize("match_width", [320, 640])
@pytest.mark.parametrize("i", range(N_SCENES))
def test_ground_plane_is_the_ground(i, match_width):
    """The fitted plane is the real ground (within 5 cm and 1°) or none at all, and no pixel of an
    object standing more than 20 cm above the ground is called ground. Before the surface's own
    vertical disparity gradient had to agree with the plane's, a near wall hiding the ground lent
    its base to a plane 24 cm too low: the wall's bottom row of cells came out free at 1.5 m."""
    res, _, _, _, r = processed(i, match_width)
    gr = res.ground
    if gr.plane is not None:
        assert abs(gr.height_m - CAM.height_m) <= 0.05 and abs(gr.pitch_deg - CAM.pitch_deg) <= 1.0, gr
    k = 640 // match_width
    lab, hm = r.label[::k, ::k], r.height_m[::k, ::k]
    on_objects = gr.ground & (lab > 0) & (hm > 0.2)
    assert on_objects.sum() <= 0.01 * max(1, gr.ground.sum())


def test_no_column_misses_a_near_obstacle():
    """In every column whose nearest true obstacle (> 30 cm high) is within 4 m, the grid reports a
    distance no farther than 1.1x it, or an unknown cell (unknown is never free)."""
    bad = []
    for i in range(N_SCENES):
        _, g, _, t30, _ = processed(i)
        zt = t30.distance.min(axis=0)
        reported = np.where(np.isnan(g.distance), 0.0, g.distance).min(axis=0)
        for c in np.flatnonzero(zt < 4.0):
            if reported[c] > 1.1 * zt[c]:
                bad.append((i, int(c), float(reported[c]), float(zt[c])))
    assert not bad


def test_cells_range_and_phantoms():
    """Over all scenes, cells whose truth is an obstacle and that are not blind: the answered ones
    within 3 % at the median and 8 % at the 95th percentile; under 1 % report an obstacle nearer
    than 0.7x the truth; under 2 % are unknown. Cells the truth calls free with no true obstacle
    among their 8 neighbours (not the one-cell spill beside an object's edge): under 1.5 % report an
    obstacle nearer than 0.7x the range. Measured over 30 scenes: 1.3 % / 4.8 %, 0.3 %, 1 %, 0.5 %."""
    errs, phantoms, unknown, cells, lone, free = [], 0, 0, 0, 0, 0
    for i in range(N_SCENES):
        _, g, t15, _, _ = processed(i)
        z, zt = g.distance, t15.distance
        obst = np.isfinite(zt) & ~g.masks["blind"]
        ans = obst & np.isfinite(z)
        cells += int(obst.sum())
        unknown += int((obst & np.isnan(z)).sum())
        errs.extend(np.abs(z[ans] / zt[ans] - 1).tolist())
        phantoms += int((ans & (z < 0.7 * zt)).sum())
        padded = np.pad(np.isfinite(zt), 1)
        near_obstacle = np.zeros_like(obst)
        for dr in (0, 1, 2):
            for dc in (0, 1, 2):
                near_obstacle |= padded[dr:dr + ROWS, dc:dc + COLS]
        isolated_free = np.isposinf(zt) & ~near_obstacle
        free += int(isolated_free.sum())
        lone += int((isolated_free & np.isfinite(z) & (z < 0.7 * MAX_RANGE)).sum())
    errs = np.array(errs)
    assert np.median(errs) <= 0.03 and np.percentile(errs, 95) <= 0.08, (np.median(errs), np.percentile(errs, 95))
    assert phantoms <= 0.01 * errs.size
    assert unknown <= 0.02 * cells
    assert lone <= 0.015 * free, (lone, free)
