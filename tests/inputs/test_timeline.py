"""Timelines: the frames a render gets, at which times, for how long."""

import hashlib

import numpy as np
import pytest

from sonify.grid import DepthGrid, save_grids
from sonify.inputs.timeline import frame_times, grid_file_timeline, grids_timeline, scene_timeline
from sonify.pipeline import resolve
from sonify.preset import load_preset
from sonify.scene import Scene

PERSON = {"scene": {"name": "approach", "duration_s": 3.0},
          "camera": {"height_m": 1.2, "pitch_deg": 10.0, "max_range_m": 8.0},
          "object": [{"kind": "person", "x_m": 0.0, "y_m": 6.0, "velocity_mps": [0.0, -1.0]}]}


def _scene(moving=True):
    table = {k: (v if k != "object" else [dict(o) for o in v]) for k, v in PERSON.items()}
    if not moving:
        table["object"][0]["velocity_mps"] = [0.0, 0.0]
    return Scene.from_table(table)


def _grid(t, d=2.0):
    return DepthGrid(np.full((15, 16), d, np.float32), np.ones((15, 16)), 60.0, 45.0, t=t)


@pytest.mark.parametrize("fps, duration, n", [(15.0, 1.0, 15), (10.0, 1.25, 13), (30.0, 0.1, 3), (7.0, 2.0, 14)])
def test_frame_times_cover_the_duration_at_the_fps(fps, duration, n):
    t = frame_times(duration, fps)
    assert len(t) == n  # 1.0 s at 15 fps is 15 frames, not 16 (no float round-up)
    assert t[0] == 0.0 and t[-1] < duration
    np.testing.assert_allclose(np.diff(t), 1.0 / fps)


def test_a_scene_timeline_yields_frames_at_the_requested_fps_for_the_requested_duration():
    r = resolve(load_preset("visual-system"))
    tl = scene_timeline(_scene(), r, 12.0, 1.5, {"kind": "scene"})
    grids = list(tl.grids())
    assert tl.duration_s == 1.5 and tl.fps == 12.0 and tl.t0 == 0.0
    assert len(grids) == 18
    np.testing.assert_allclose([g.t for g in grids], np.arange(18) / 12.0)
    assert all(g.shape == (r.grid.rows, r.grid.cols) for g in grids)
    # the person walks towards the camera at 1 m/s: the nearest obstacle gets nearer
    nearest = [float(np.nanmin(np.where(np.isfinite(g.distance), g.distance, np.nan))) for g in (grids[0], grids[-1])]
    assert nearest[0] - nearest[1] == pytest.approx(17 / 12.0, abs=0.3)


def test_a_scene_timeline_defaults_to_the_scene_duration_and_a_static_scene_is_gridded_once():
    r = resolve(load_preset("visual-system"))
    tl = scene_timeline(_scene(moving=False), r, 10.0, None, {})
    grids = list(tl.grids())
    assert tl.duration_s == 3.0 and len(grids) == 30
    np.testing.assert_array_equal(grids[0].distance, grids[-1].distance)
    assert grids[-1].t == pytest.approx(2.9)


def test_one_grid_is_held_for_two_seconds_at_the_fps():
    tl = grids_timeline([_grid(5.0)], {"kind": "grid"}, 10.0, None)
    grids = list(tl.grids())
    assert tl.duration_s == 2.0 and tl.t0 == 0.0 and len(grids) == 20
    np.testing.assert_allclose([g.t for g in grids], np.arange(20) / 10.0)
    assert list(tl.grids())[3].t == pytest.approx(0.3)  # grids() starts afresh on each call


def test_a_grid_sequence_plays_at_its_own_times():
    seq = [_grid(10.0 + 0.2 * k, d=1.0 + k) for k in range(5)]
    tl = grids_timeline(seq, {}, 15.0, None)  # the fps argument does not re-time a sequence
    assert tl.t0 == pytest.approx(10.0) and tl.fps == pytest.approx(5.0)
    assert tl.duration_s == pytest.approx(1.0)  # first to last plus one step
    assert [g.t for g in tl.grids()] == [g.t for g in seq]
    assert grids_timeline(seq, {}, 15.0, 0.5).duration_s == 0.5


def test_a_grid_file_timeline_records_the_file_sha256_and_frame_count(tmp_path):
    path = tmp_path / "g.npz"
    save_grids(path, [_grid(0.1 * k) for k in range(3)])
    tl = grid_file_timeline(path, 15.0, None)
    assert tl.identity == {"kind": "grid", "path": str(path), "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
                           "frames": 3}
    assert tl.frames is None and len(list(tl.grids())) == 3 and tl.fps == pytest.approx(10.0)  # streamed
