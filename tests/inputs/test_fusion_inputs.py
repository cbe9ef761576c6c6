"""sonify.inputs.fusion_input: depth directories and range CSVs read and checked (one-line
errors naming the file and line), readings matched to frame times within the tolerance, and a
stereo timeline fused with them (measured against the scene's exact grid)."""

import math

import numpy as np
import pytest

from sonify.errors import InputError, ParameterError
from sonify.inputs.fusion_input import DepthFrames, RangeReadings, open_fusion
from sonify.inputs.stereo_input import stereo_timeline
from sonify.pipeline import resolve
from sonify.preset import load_preset
from sonify.stereo.fusion import drop_ground

from fusiontools import write_blank_wall, write_depth_dir, write_range_csv


@pytest.fixture(scope="module")
def wall(tmp_path_factory):
    return write_blank_wall(tmp_path_factory.mktemp("wall"))


def grid_of(wall, fusion=None, preset="sound-of-vision"):
    resolved = resolve(load_preset(preset))
    tl = stereo_timeline(str(wall["left"]), resolved, 15.0, None, right=str(wall["right"]),
                         calib=str(wall["calib"]), fusion=fusion)
    return tl.frames[0], tl, resolved


def test_depth_frame_fills_the_cells_stereo_left_unknown(wall, tmp_path):
    stereo, _, _ = grid_of(wall)
    d = write_depth_dir(tmp_path / "depth", {"f0": wall["depth"]})
    fused, tl, _ = grid_of(wall, open_fusion(str(d), None, 15.0))
    # an obstacle to the front end: higher than its ground tolerance (15 cm) above the ground
    tol = tl.frontend.params.ground_tolerance_m
    truth = wall["scene"].grid(*stereo.shape, min_height_m=tol)
    rows, cols = stereo.shape
    h, w = wall["label"].shape
    # the share of each cell's pixels on the wall above that (a sliver under 10 % of a cell is not an
    # obstacle to the depth image's reduction, by its rule): the cells it fills at least a quarter of
    wall_px = (wall["label"] == 1) & (wall["height"] >= tol)
    cover = wall_px.reshape(rows, h // rows, cols, w // cols).mean(axis=(1, 3))
    gap = np.isnan(stereo.distance) & (cover >= 0.25)
    assert gap.sum() >= 40                       # stereo alone: the blank wall is unknown
    err = np.abs(fused.distance[gap] - truth.distance[gap]) / truth.distance[gap]
    assert np.all(err <= 0.05), err.max()
    # the depth frame's ground readings are free: it adds no obstacle where the truth is free
    added = np.isfinite(fused.distance) & ~np.isfinite(stereo.distance)
    assert not np.any(added & truth.free)
    all_ground = (wall["label"] == 0).reshape(rows, h // rows, cols, w // cols).all(axis=(1, 3))
    seen_ground = all_ground & np.isnan(stereo.distance)
    assert seen_ground.any() and np.isposinf(fused.distance[seen_ground]).all()   # unknown -> measured free
    assert tl.identity["fusion"][0]["kind"] == "depth" and tl.identity["fusion"][0]["frames_fused"] == 1
    assert len(tl.identity["fusion"][0]["sha256"]) == 64


def test_npy_frame_and_a_resized_frame_give_the_same_cells(wall, tmp_path):
    import cv2

    z = wall["depth"]
    npy = tmp_path / "npy"
    npy.mkdir()
    np.save(npy / "a.npy", np.where(np.isfinite(z), z, 0).astype(np.float32))
    half = write_depth_dir(tmp_path / "half", {"a": cv2.resize(z, (z.shape[1] // 2, z.shape[0] // 2),
                                                               interpolation=cv2.INTER_NEAREST)})
    g1, _, _ = grid_of(wall, open_fusion(str(npy), None, 15.0))
    g2, _, _ = grid_of(wall, open_fusion(str(half), None, 15.0))
    both = np.isfinite(g1.distance) & np.isfinite(g2.distance)
    assert both.sum() >= 40
    assert np.allclose(g1.distance[both], g2.distance[both], rtol=0.03)


def test_a_depth_frame_of_another_aspect_ratio_is_refused(wall, tmp_path):
    d = write_depth_dir(tmp_path / "d", {"a": np.full((100, 100), 2.0, np.float32)})
    with pytest.raises(InputError, match="aspect ratio"):
        grid_of(wall, open_fusion(str(d), None, 15.0))


def test_range_reading_sets_the_beam_cells_and_a_stale_one_is_not_used(wall, tmp_path):
    stereo, _, _ = grid_of(wall)
    csv = write_range_csv(tmp_path / "r.csv", [(0.0, 1.2, 0, 0, 20)])
    g, tl, _ = grid_of(wall, open_fusion(None, str(csv), 15.0))
    r, c = g.rows // 2, g.cols // 2
    assert g.distance[r, c] == pytest.approx(1.2, abs=0.01)
    assert np.isnan(stereo.distance[r, c])
    assert tl.identity["fusion"][0]["frames_fused"] == 1
    old = write_range_csv(tmp_path / "old.csv", [(-0.5, 1.2, 0, 0, 20)])   # 0.5 s before the frame
    g_old, tl_old, _ = grid_of(wall, open_fusion(None, str(old), 15.0))
    np.testing.assert_array_equal(g_old.distance, stereo.distance)
    assert tl_old.identity["fusion"][0]["frames_fused"] == 0
    g_tol, _, _ = grid_of(wall, open_fusion(None, str(old), 15.0, tolerance_s=0.6))
    assert g_tol.distance[r, c] == pytest.approx(1.2, abs=0.01)


def test_matching_takes_the_latest_reading_within_the_tolerance_never_a_future_one(tmp_path):
    csv = write_range_csv(tmp_path / "r.csv", [(0.0, 1.0, 0, 0, 20), (0.3, 2.0, 0, 0, 20), (0.5, None, 0, 0, 20)])
    rr = RangeReadings(str(csv))
    assert rr.readings[2].range_m is None
    at = [rr.index_at(t, 0.2) for t in (-0.1, 0.0, 0.15, 0.25, 0.3, 0.45, 0.5, 0.71, 0.8)]
    assert at == [None, 0, 0, None, 1, 1, 2, None, None]


@pytest.mark.parametrize("text, message", [
    ("t_s,range_m\n0,1\n", "expected the header"),
    ("t_s,range_m,azimuth_deg,elevation_deg,beam_deg\n0,x,0,0,20\n", ":2: range_m = 'x' is not a number"),
    ("t_s,range_m,azimuth_deg,elevation_deg,beam_deg\n0,1,0,0\n", ":2: expected 5 values"),
    ("t_s,range_m,azimuth_deg,elevation_deg,beam_deg\n0,-1,0,0,20\n", "must be > 0 m"),
    ("t_s,range_m,azimuth_deg,elevation_deg,beam_deg\n0,1,0,0,200\n", "beam_deg"),
    ("t_s,range_m,azimuth_deg,elevation_deg,beam_deg\n1,1,0,0,20\n0,1,0,0,20\n", "increase strictly"),
    ("t_s,range_m,azimuth_deg,elevation_deg,beam_deg\n", "no range readings"),
])
def test_bad_range_csv_is_one_line(tmp_path, text, message):
    p = tmp_path / "r.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=message) as e:
        RangeReadings(str(p))
    assert "\n" not in str(e.value)


def test_bad_depth_directories(tmp_path):
    import cv2

    with pytest.raises(InputError, match="no such --depth"):
        DepthFrames(str(tmp_path / "none"), 15.0)
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no depth frames"):
        DepthFrames(str(tmp_path / "empty"), 15.0)
    d = write_depth_dir(tmp_path / "d", {"a": np.ones((4, 4)), "b": np.ones((4, 4))}, {"a": 0.0})
    with pytest.raises(InputError, match="no time for depth frame 'b'"):
        DepthFrames(str(d), 15.0)
    e = tmp_path / "e"
    e.mkdir()
    cv2.imwrite(str(e / "a.png"), np.full((4, 4), 9, np.uint8))
    with pytest.raises(InputError, match="16-bit"):
        DepthFrames(str(e), 15.0).frame(0)
    f = write_depth_dir(tmp_path / "f", {"a": np.ones((4, 4)), "b": np.ones((4, 4))})
    assert DepthFrames(str(f), 10.0).times == [0.0, 0.1]
    with pytest.raises(ParameterError, match="--fusion-tolerance"):
        open_fusion(str(f), None, 15.0, tolerance_s=-1)


def test_drop_ground_keeps_obstacles_and_frees_the_ground():
    f, cy, h, pitch = 300.0, 119.5, 1.2, 10.0
    v = np.arange(240, dtype=np.float64)[:, None]
    # the ground's depth along each row (rows below the horizon), from the same geometry
    p = math.radians(pitch)
    a = math.sin(p) + (v - cy) / f * math.cos(p)
    with np.errstate(divide="ignore"):
        ground = np.where(a > 0, h / a, np.inf) * np.ones((1, 320))
    z = ground.copy()
    z[:, :100] = np.minimum(z[:, :100], 2.0)          # a wall 2 m ahead on the left
    out = drop_ground(z.astype(np.float32), f, cy, h, pitch, 0.15)
    assert np.all(np.isposinf(out[:, 100:][np.isfinite(ground[:, 100:])]))
    wall_rows = (ground[:, 0] > 2.3)                  # wall pixels well above the ground line
    assert np.all(out[wall_rows, :100] == pytest.approx(2.0))


def test_live_fusion_skips_a_bad_depth_frame_and_the_stereo_grid_plays_on(wall, tmp_path, capsys):
    """Offline a bad depth frame is an error; live (strict off) the frame plays with stereo alone,
    the skip is counted and warned about once: one bad frame never stops the walker's sound."""
    d = write_depth_dir(tmp_path / "d", {"a": np.full((100, 100), 2.0, np.float32)})
    alone, _, _ = grid_of(wall)
    fusion = open_fusion(str(d), None, 15.0)
    fusion.strict = False
    fused, _, _ = grid_of(wall, fusion)
    assert np.array_equal(np.isnan(fused.distance), np.isnan(alone.distance))
    assert np.allclose(fused.distance[np.isfinite(alone.distance)], alone.distance[np.isfinite(alone.distance)])
    assert fusion.skipped == 1 and fusion.used["depth"] == 0
    assert fusion.identity()[0]["frames_skipped"] == 1
    err = capsys.readouterr().err
    assert err.count("warning") == 1 and "aspect ratio" in err
