"""DepthGrid ground evidence: the contract (columns, pose, masks), files, and the exact scene truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sonify.errors import InputError, ParameterError
from sonify.grid import SKY_CLEAR_FRACTION, DepthGrid, ground_clear, load_grids, save_grids
from sonify.scene import Camera, Scene, SceneObject

CAM = Camera(height_m=1.2, pitch_deg=10.0, hfov_deg=60.0, vfov_deg=46.8, max_range_m=8.0)


def grid(**kw) -> DepthGrid:
    d = np.full((4, 5), np.inf, np.float32)
    d[1, 2] = 2.0
    base = dict(distance=d, confidence=np.ones((4, 5), np.float32), hfov_deg=60.0, vfov_deg=45.0, max_range_m=8.0,
                masks={"sky": np.zeros((4, 5), bool)}, columns={"ground_clear_m": np.array([8, 8, 2, np.nan, 3])},
                camera_height_m=1.2, camera_pitch_deg=10.0, camera_roll_deg=-2.0)
    base.update(kw)
    return DepthGrid(**base)


def test_round_trip_single_and_sequence(tmp_path):
    g = grid()
    g.save(tmp_path / "one.npz")
    back = DepthGrid.load(tmp_path / "one.npz")
    assert back.same_as(g) and back.columns["ground_clear_m"].dtype == np.float32
    assert back.pose == g.pose
    seq = [g, g.replace(t=0.1, camera_pitch_deg=12.0), g.replace(t=0.2, columns={"ground_clear_m": np.full(5, 1.0)})]
    save_grids(tmp_path / "seq.npz", seq)
    got = load_grids(tmp_path / "seq.npz")
    assert all(a.same_as(b) for a, b in zip(got, seq))
    assert got[1].camera_pitch_deg == 12.0


def test_old_files_load_with_unknown_pose(tmp_path):
    np.savez(tmp_path / "old.npz", distance=np.ones((2, 2), np.float32), confidence=np.ones((2, 2), np.float32),
             hfov_deg=60.0, vfov_deg=45.0)
    g = DepthGrid.load(tmp_path / "old.npz")
    assert math.isnan(g.camera_height_m) and g.columns == {}
    assert np.all(np.isnan(g.height_span_m()[0]))


def test_replace_and_at_time_keep_the_evidence():
    g = grid()
    for h in (g.replace(t=3.0), g.at_time(3.0)):
        assert h.pose == g.pose and np.array_equal(h.columns["ground_clear_m"], g.columns["ground_clear_m"],
                                                   equal_nan=True)
    assert not g.same_as(g.replace(camera_roll_deg=0.0))


@pytest.mark.parametrize("bad", [dict(columns={"ground_clear_m": np.ones(4)}),
                                 dict(columns={"ground_clear_m": np.full(5, 9.0)}),       # beyond max range
                                 dict(columns={"x": np.ones(5, np.int32)}),
                                 dict(camera_height_m=-1.0), dict(camera_pitch_deg=math.inf)])
def test_bad_evidence_refused(bad):
    with pytest.raises(ParameterError):
        grid(**bad)


def test_bad_file_pose_refused(tmp_path):
    g = grid()
    save_grids(tmp_path / "s.npz", [g, g.replace(t=1.0)])
    with np.load(tmp_path / "s.npz") as z:
        data = dict(z)
    data["camera_height_m"] = np.array([1.0, 1.0, 1.0])
    np.savez(tmp_path / "bad.npz", **data)
    with pytest.raises(InputError, match="pose"):
        load_grids(tmp_path / "bad.npz")


def test_height_span_matches_the_scene_geometry():
    """A wall 3 m ahead: the heights of each cell's rays at the wall's depth agree with the scene's
    hit points (the cell's top and bottom rays), also for a rolled camera."""
    for roll in (0.0, 6.0):
        cam = Camera(height_m=3.0, pitch_deg=0.0, roll_deg=roll, hfov_deg=60.0, vfov_deg=46.8, max_range_m=20.0)
        sc = Scene(camera=cam, objects=(SceneObject(kind="wall", start_m=(-20, 4.0), end_m=(20, 4.0), height_m=9.0),),
                   ground=False)
        g = sc.grid(6, 8, supersample=8)
        assert np.allclose(g.distance, 3.9)
        z = sc.cast(8 * 8, 6 * 8).points[..., 2].reshape(6, 8, 8, 8)
        lo, hi = g.height_span_m()
        assert np.allclose(lo, z.min(axis=(1, 3)), atol=0.08) and np.allclose(hi, z.max(axis=(1, 3)), atol=0.08)
        assert np.all(hi > lo)
    lo2, hi2 = g.height_span_m(depth=1.0)                      # at another depth: closer to the camera height
    assert np.all(np.abs(lo2 - 3.0) < np.abs(lo - 3.0) + 1e-9)


def test_open_street_truth():
    g = Scene(camera=CAM, name="open").grid(12, 16)
    assert np.allclose(g.columns["ground_clear_m"], CAM.max_range_m)
    above = g.ground_depth_m() > CAM.max_range_m
    assert above.any() and (~above).any()
    assert np.array_equal(g.masks["sky"], above)            # every cell above the horizon
    assert np.all(g.masks["ground"] <= ~above) and g.masks["ground"][-1].all()
    assert not g.masks["blind"].any()
    assert g.pose == {"camera_height_m": 1.2, "camera_pitch_deg": 10.0, "camera_roll_deg": 0.0}


def test_wall_truth_never_free_never_sky():
    cam = Camera(height_m=1.2, pitch_deg=20.0, hfov_deg=60.0, vfov_deg=46.8, max_range_m=8.0)
    sc = Scene(camera=cam, objects=(SceneObject(kind="wall", start_m=(-5, 1.6), end_m=(5, 1.6), height_m=3.0),))
    g = sc.grid(12, 16)
    base_z = 1.5 * math.cos(math.radians(20)) + 1.2 * math.sin(math.radians(20))   # the wall's foot, depth Z
    assert np.allclose(g.columns["ground_clear_m"], base_z, atol=0.06)
    assert not g.masks["sky"].any() and not g.free[:-1].any()


def test_box_blocks_only_its_columns():
    sc = Scene(camera=CAM, objects=(SceneObject(kind="box", x_m=0.0, y_m=3.2, width_m=0.8, length_m=0.4,
                                                height_m=1.2),))
    g = sc.grid(12, 16)
    gc = g.columns["ground_clear_m"]
    box_cols = g.obstacle.any(axis=0)
    assert np.allclose(gc[~box_cols], CAM.max_range_m)
    base_z = 3.0 * math.cos(math.radians(10)) + 1.2 * math.sin(math.radians(10))     # the box's foot, depth Z
    assert np.allclose(gc[box_cols], base_z, atol=0.06)
    assert base_z < SKY_CLEAR_FRACTION * CAM.max_range_m and not g.masks["sky"][:, box_cols].any()


def test_ground_clear_walk_rules():
    """Rows bottom-up: clear, short gap, clear, obstacle; no ground: NaN; obstacle first: NaN."""
    n = 10
    depth = np.linspace(7.5, 1, n)[:, None].repeat(4, axis=1)        # row 0 (top) farthest ...
    depth[0] = np.inf                                                  # ... above the horizon
    ground = np.zeros((n, 4))
    blocked = np.zeros((n, 4))
    beyond = np.zeros((n, 4))
    ground[6:, 0] = 1
    ground[4, 0] = 1
    ground[5, 0] = 0                                                   # a one-row gap
    blocked[2:4, 0] = 1
    blocked[9, 2] = 1                                                  # an obstacle before any ground
    ground[:9, 2] = 1
    ground[:, 3] = 1                                                   # clear to the top
    out = ground_clear(ground, blocked, beyond, depth, max_range_m=8.0, gap_rows=1)
    assert out[0] == pytest.approx(depth[4, 0]) and np.isnan(out[1]) and np.isnan(out[2]) and out[3] == 8.0
    assert np.isnan(ground_clear(ground, blocked, beyond, depth, 8.0, gap_rows=0)[1])
    assert ground_clear(ground, blocked, beyond, depth, 8.0, gap_rows=0)[0] == pytest.approx(depth[6, 0])
