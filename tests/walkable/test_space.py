"""sonify.walkable.space: footprints and corridors against the geometry of scenes and of segments.

Every expected value is computed from the scene's objects or from the segment's coordinates (no
encoder runs on an exact grid to make the truth)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sonify.errors import ParameterError
from sonify.modifiers import hide
from sonify.scene import Camera, Hole, Scene, SceneObject
from sonify.walkable import HOLE, OBSTACLE, UNKNOWN, UNSEEN, Body, Footprints, Space, footprints, walkable

CAM = Camera(height_m=1.2, pitch_deg=10.0, hfov_deg=60.0, vfov_deg=45.0, max_range_m=10.0)
SHAPE = (30, 64)


def segments(*segs) -> Footprints:
    """Footprints from (lat_lo, lat_hi, ahead) triples, standing 0..2 m high."""
    a = np.array(segs, dtype=np.float64).reshape(-1, 3)
    n = a.shape[0]
    return Footprints(lat_lo=a[:, 0], lat_hi=a[:, 1], ahead=a[:, 2], h_lo=np.zeros(n), h_hi=np.full(n, 2.0),
                      range_m=np.hypot(a[:, 0], a[:, 2]), kind=np.zeros(n, np.int8), cell=np.arange(n),
                      depth_m=a[:, 2].copy())


def space(fp, width=0.6) -> Space:
    return Space(fp=fp, body=Body(width_m=width), max_range_m=10.0, hfov_deg=60.0, t=0.0)


@pytest.mark.parametrize("edge, blocked", [(0.29, True), (0.31, False), (-0.29, True), (-0.31, False)])
def test_the_straight_corridor_is_the_body_width(edge, blocked):
    seg = (edge, edge + 1.0, 2.0) if edge > 0 else (edge - 1.0, edge, 2.0)
    f = space(segments(seg)).free_m(0.0)
    assert (f == pytest.approx(2.0)) if blocked else (f == 10.0)


def test_a_turned_corridor_measures_the_gap_across_the_heading():
    # two posts 1.0 m apart (faces at x = -0.48 and +0.48) 3 m ahead: headed straight between them a
    # 0.9 m corridor passes (0.48 > 0.45); turned 5 degrees, the right post lies
    # 0.48·cos 5 - 3·sin 5 = 0.22 m across the heading: inside the corridor
    posts = segments((-0.52, -0.48, 3.0), (0.48, 0.52, 3.0))
    s = space(posts, width=0.9)
    assert s.free_m(0.0) == 10.0 and s.free_m(5.0) == pytest.approx(3.0, abs=0.05)
    assert space(posts, width=1.0).free_m(0.0) == pytest.approx(3.0)   # 0.96 m between their faces < 1.0 m


def test_the_along_distance_is_measured_along_the_heading():
    th = math.radians(15.0)
    x, y = 2.0 * math.sin(th), 2.0 * math.cos(th)        # a small post 2 m away along 15 degrees
    f = space(segments((x - 0.01, x + 0.01, y))).free_m(15.0)
    assert f == pytest.approx(2.0, abs=0.01)


def test_lanes_beside_the_walker():
    wall = segments((-0.5, 0.5, 1.5))                    # 1 m wide, 1.5 m ahead
    free, _ = space(wall).lanes_free([0.0, -0.7, -0.85, 0.85])
    assert free[0] == pytest.approx(1.5) and free[1] == pytest.approx(1.5)   # [-1.0, -0.4] still hits it
    assert free[2] == 10.0 and free[3] == 10.0                              # [-1.15, -0.55] passes it


def grid_of(*objects, holes=(), camera=CAM, shape=SHAPE, **kw):
    return Scene(camera=camera, objects=tuple(objects), holes=tuple(holes)).grid(*shape, **kw)


@pytest.mark.parametrize("height, counts", [(0.07, False), (0.25, True)])
def test_the_lower_bound_of_the_height_band(height, counts):
    g = grid_of(SceneObject(kind="box", x_m=0.0, y_m=2.0, width_m=1.0, length_m=0.3, height_m=height))
    assert (walkable(g, Body()).free_m(0.0) < 2.5) == counts


@pytest.mark.parametrize("base, counts", [(2.2, False), (1.7, True)])
def test_the_upper_bound_of_the_height_band(base, counts):
    sign = SceneObject(kind="box", x_m=0.0, y_m=3.5, width_m=1.0, length_m=0.05, height_m=0.3, base_m=base)
    assert (walkable(grid_of(sign), Body()).free_m(0.0) < 4.0) == counts


def test_a_hole_always_counts_whatever_the_height_band():
    g = grid_of(holes=[Hole(x_m=0.0, y_m=2.5, width_m=3.0, length_m=1.0)])
    fp = walkable(g, Body()).fp
    assert np.any(fp.kind == HOLE)
    assert walkable(g, Body()).free_m(0.0) == pytest.approx(2.0, abs=0.25)  # the pit's near edge


def test_the_three_meanings_of_unknown():
    # open street with the sky unknown (a stereo camera sees no texture there): free
    g = grid_of()
    sky = g.replace(distance=np.where(g.mask("sky"), np.nan, g.distance).astype(np.float32))
    assert len(footprints(sky, Body())) == 0
    # a blank wall at 2 m (unknown where it is): blocks at its base, where the ground is seen clear to
    w = grid_of(SceneObject(kind="wall", start_m=(-4.0, 2.0), end_m=(4.0, 2.0), height_m=3.0, thickness_m=0.05))
    blank = w.replace(distance=np.where(np.isfinite(w.distance), np.nan, w.distance).astype(np.float32))
    fp = footprints(blank, Body())
    assert np.all(fp.kind == UNSEEN) and np.median(fp.ahead) == pytest.approx(2.0, abs=0.15)
    assert walkable(blank, Body()).free_m(0.0) == pytest.approx(2.0, abs=0.15)
    # no evidence at all (an old grid: no masks, no pose): blocks, never free
    from sonify.grid import DepthGrid

    old = DepthGrid(np.full((12, 16), np.nan, np.float32), np.zeros((12, 16), np.float32), 60.0, 45.0)
    fp = footprints(old, Body())
    assert len(fp) == 12 * 16 and np.all(fp.kind == UNKNOWN) and np.all(fp.ahead <= Body().unknown_near_m + 1e-9)


def test_hidden_cells_are_unknown_never_free():
    w = grid_of(SceneObject(kind="wall", start_m=(-4.0, 2.0), end_m=(4.0, 2.0), height_m=3.0, thickness_m=0.05))
    hidden = hide(w, np.ones(w.shape, bool))
    assert np.all(np.isposinf(hidden.distance))                   # silenced for the ear...
    assert walkable(hidden, Body()).free_m(0.0) == pytest.approx(2.0, abs=0.15)   # ...but still there


@pytest.mark.parametrize("x", [0.0, 0.35, -0.8])
def test_a_thin_pole_is_always_covered_and_a_wall_edge_sits_within_half_a_cell(x):
    r = 0.02
    fp = footprints(grid_of(SceneObject(kind="pole", x_m=x, y_m=3.0, radius_m=r, height_m=2.5), shape=(15, 16)), Body())
    for row in np.unique(fp.cell // 16):
        m = fp.cell // 16 == row
        lo, hi = fp.lat_lo[m].min(), fp.lat_hi[m].max()
        assert lo <= x - r + 0.01 and hi >= x + r - 0.01 and hi - lo >= 0.1   # never shrunk to a point
    wall = SceneObject(kind="wall", start_m=(x + 0.3, 3.0), end_m=(4.0, 3.0), height_m=2.5, thickness_m=0.05)
    fp = footprints(grid_of(wall, shape=(15, 16)), Body())
    assert fp.lat_lo.min() == pytest.approx(x + 0.3, abs=0.11)    # a 16-column cell at 3 m is ~0.22 m wide


def test_without_pose_every_obstacle_counts_and_bad_bodies_are_refused():
    from sonify.grid import DepthGrid

    d = np.full((12, 16), np.inf, np.float32)
    d[0, 8] = 2.0                                                # the top row: no pose says it is overhead
    g = DepthGrid(d, np.ones_like(d), 60.0, 45.0)
    assert len(footprints(g, Body())) == 1 and footprints(g, Body()).kind[0] == OBSTACLE
    with pytest.raises(ParameterError, match="width_m"):
        Body(width_m=0.0)
    with pytest.raises(ParameterError, match="min_height_m"):
        Body(min_height_m=2.5)
