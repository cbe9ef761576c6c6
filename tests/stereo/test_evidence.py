"""Ground evidence from the stereo front end against the exact scene truth on the same scenes."""

from __future__ import annotations

import math
from dataclasses import replace
from functools import lru_cache

import numpy as np
import pytest

from sonify.params import build
from sonify.scene import Scene, SceneObject
from sonify.stereo.frontend import FrontEnd, FrontEndParams
from sonify.stereo.sources import StereoFrame
from sonify.stereo.synthetic import render_stereo

from _stereo_data import camera

ROWS, COLS = 12, 16
SCENES = {
    "open": Scene(camera=camera(8.0), name="open"),
    "box": Scene(camera=camera(8.0), objects=(SceneObject(kind="box", x_m=0.0, y_m=3.0, width_m=0.8, length_m=0.4,
                                                          height_m=1.2),), name="box"),
    # a texture-less wall 1.5 m ahead (pitch 20 degrees: the ground in front of it is in view)
    "wall": Scene(camera=camera(8.0, pitch_deg=20.0), objects=(SceneObject(kind="wall", start_m=(-5, 1.6),
                                                                            end_m=(5, 1.6), height_m=3.0),), name="wall"),
}


@lru_cache(maxsize=4)
def run(name: str):
    sc = SCENES[name]
    r = render_stereo(sc, 640, 480, seed=0)
    if name == "wall":        # the wall blank (only sensor noise), the ground textured
        blank = render_stereo(sc, 640, 480, seed=0, textured=False)
        wall_r = render_stereo(sc, 640, 480, seed=0).label == 1
        right_lab = sc.cast(640, 480, intrinsics=(r.calibration.focal_px, r.calibration.focal_px, 320, 240),
                            offset_m=0.063).label == 1
        r = replace(r, left=np.where(wall_r, blank.left, r.left), right=np.where(right_lab, blank.right, r.right))
    fe = FrontEnd(build(FrontEndParams, {"max_range_m": sc.camera.max_range_m}, "test"), r.calibration, ROWS, COLS,
                  sc.camera.height_m, sc.camera.pitch_deg)
    res = None
    for i in range(2):
        res = fe.process_full(StereoFrame(r.left, r.right, 0.1 * i, name))
    return res.grid, sc.grid(ROWS, COLS), fe


def test_open_street_ground_clear_and_sky():
    g, t, _ = run("open")
    gc = g.columns["ground_clear_m"]
    assert np.all(t.columns["ground_clear_m"] == 8.0)
    assert np.all(gc >= 0.5 * 8.0) and np.median(gc) == 8.0       # clear far out in every column
    # the unknown/free cells above the horizon are sky, as in the truth; nothing below it is
    assert np.array_equal(g.masks["sky"], t.masks["sky"] & ~g.obstacle)
    assert g.masks["sky"].sum() >= 0.9 * t.masks["sky"].sum()
    assert not g.obstacle.any()
    assert (g.masks["ground"] == t.masks["ground"]).mean() >= 0.95


def test_textureless_wall_is_not_free_not_sky_and_bounds_the_ground():
    g, t, _ = run("wall")
    base_z = 1.5 * math.cos(math.radians(20)) + 1.2 * math.sin(math.radians(20))
    assert np.allclose(t.columns["ground_clear_m"], base_z, atol=0.06)
    gc = g.columns["ground_clear_m"]
    seen = ~np.isnan(gc)
    assert seen.sum() >= COLS - 2 and np.all(np.abs(gc[seen] - base_z) <= 0.1 * base_z)
    assert not g.masks["sky"].any()
    assert not g.free[:-1].any()                           # the wall rows: unknown or an obstacle, never free


def test_box_columns_bounded_at_its_foot():
    g, t, _ = run("box")
    tc, gc = t.columns["ground_clear_m"], g.columns["ground_clear_m"]
    box_cols = tc < 8.0
    assert box_cols.sum() >= 2
    assert np.all(np.abs(gc[box_cols] - tc[box_cols]) <= 0.05 * tc[box_cols])
    assert not g.masks["sky"][:, box_cols].any()


@pytest.mark.parametrize("name", sorted(SCENES))
def test_pose_and_blind_strip(name):
    g, t, fe = run(name)
    assert abs(g.camera_height_m - t.camera_height_m) < 0.06
    assert abs(g.camera_pitch_deg - t.camera_pitch_deg) < 1.5 and abs(g.camera_roll_deg) < 1.5
    assert not t.masks["blind"].any()
    # blind: the columns holding match columns u whose nearest observable depth exceeds min_range_m
    obs = g.columns["observable_m"]
    assert np.array_equal(g.masks["blind"][0], obs > fe.params.min_range_m * 1.001)
    assert g.masks["blind"][:, 0].all() and not g.masks["blind"][:, COLS // 2:].any()
    lo, hi = g.height_span_m()
    ob = g.obstacle
    assert np.all(hi[ob] > lo[ob]) and np.all(np.isnan(lo[~ob]))
