"""Live frame sources: frames at their own times on the wall clock, late frames skipped for the
newest that is due (never queued), a stopped source ends at once, and the ``--source`` spellings."""

import threading
import time

import numpy as np
import pytest

from sonify.errors import InputError, ParameterError
from sonify.grid import DepthGrid, save_grids
from sonify.live.sources import RecordingSource, SceneSource, open_source, parse_source
from sonify.preset import GridParams

from livetools import write_scene


def grid(t=0.0, value=1.0):
    d = np.full((15, 16), np.inf, np.float32)
    d[7, 8] = value
    return DepthGrid(d, np.ones((15, 16)), 60.0, 45.0, t=t)


class FakeClock:
    """A clock the consumer moves: frames are then always due or late, so nothing waits."""

    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_parse_source_spellings_and_errors():
    assert parse_source("camera:0") == ("camera", "0")
    assert parse_source("recording:a:b.npz") == ("recording", "a:b.npz")
    for bad in ("camera", "camera:", "webcam:0", "street.toml"):
        with pytest.raises(ParameterError) as e:
            parse_source(bad)
        assert "scene:..." in str(e.value) and "\n" not in str(e.value)


def test_scene_source_frames_at_fps_with_the_current_grid_params(tmp_path):
    scene = write_scene(tmp_path / "s.toml", duration=1.0)
    params = {"g": GridParams(rows=15, cols=16)}
    clock = FakeClock()
    src = SceneSource(scene, lambda: params["g"], fps=10.0, clock=clock)
    frames = []
    for capture, g in src:
        frames.append((capture, g))
        if len(frames) == 3:
            params["g"] = GridParams(rows=9, cols=12)  # a preset switch: the next frames follow it
        clock.now += 0.1
    assert len(frames) == 10
    assert [round(g.t, 6) for _, g in frames] == [round(i / 10, 6) for i in range(10)]
    assert [c for c, _ in frames] == pytest.approx([100.0 + i / 10 for i in range(10)])
    assert frames[2][1].distance.shape == (15, 16) and frames[3][1].distance.shape == (9, 12)
    assert src.identity["kind"] == "scene" and len(src.identity["sha256"]) == 64


def test_late_frames_are_skipped_for_the_newest_due(tmp_path):
    """A consumer 0.25 s slow at 10 fps: each next frame is the newest one due, those between are
    dropped, and the last frame of the duration still comes."""
    path = tmp_path / "one.npz"
    save_grids(path, [grid(t=7.0)])
    clock = FakeClock()
    src = RecordingSource(path, fps=10.0, duration_s=2.0, clock=clock)
    times = []
    for _, g in src:
        times.append(round(g.t, 6))
        clock.now += 0.25
    assert times == [0.0, 0.2, 0.5, 0.7, 1.0, 1.2, 1.5, 1.7, 1.9]  # int(elapsed · fps) / fps


def test_recording_sequence_plays_at_its_own_timestamps(tmp_path):
    path = tmp_path / "seq.npz"
    save_grids(path, [grid(t=t, value=1.0 + k) for k, t in enumerate((5.0, 5.1, 5.35, 6.0))])
    clock = FakeClock()
    src = RecordingSource(path, fps=30.0, clock=clock)
    got = []
    for capture, g in src:
        got.append((round(capture - 100.0, 6), g.t, float(g.distance[7, 8])))
        clock.now = capture  # on time: no frame is late
    assert got == [(0.0, 5.0, 1.0), (0.1, 5.1, 2.0), (0.35, 5.35, 3.0), (1.0, 6.0, 4.0)]
    assert src.identity["frames"] == 4 and src.identity["kind"] == "recording"


def test_single_grid_repeats_at_fps_with_its_time_replaced(tmp_path):
    path = tmp_path / "one.npz"
    save_grids(path, [grid(t=42.0)])
    clock = FakeClock()
    src = RecordingSource(path, fps=4.0, duration_s=1.0, clock=clock)
    ts = []
    for capture, g in src:
        ts.append(g.t)
        clock.now = capture
    assert ts == [0.0, 0.25, 0.5, 0.75]


def test_close_ends_a_waiting_source_at_once(tmp_path):
    path = tmp_path / "one.npz"
    save_grids(path, [grid()])
    src = RecordingSource(path, fps=0.5)  # real clock: the second frame is 2 s away; no duration
    got = []

    def consume():
        for item in src:
            got.append(item)

    th = threading.Thread(target=consume)
    th.start()
    time.sleep(0.2)
    t0 = time.perf_counter()
    src.close()
    th.join(2.0)
    assert not th.is_alive() and time.perf_counter() - t0 < 0.5 and len(got) == 1


def test_real_clock_pacing_holds_each_frame_until_its_time(tmp_path):
    path = tmp_path / "one.npz"
    save_grids(path, [grid()])
    src = RecordingSource(path, fps=20.0, duration_s=0.5)
    lateness = [time.perf_counter() - capture for capture, _ in src]
    assert len(lateness) == 10
    assert min(lateness) >= 0 and max(lateness) < 0.05


def test_open_source_picks_the_kind_and_file_errors_are_one_line(tmp_path):
    scene = write_scene(tmp_path / "s.toml")
    save_grids(tmp_path / "g.npz", [grid()])
    params = lambda: GridParams()
    assert isinstance(open_source(f"scene:{scene}", params), SceneSource)
    assert isinstance(open_source(f"recording:{tmp_path / 'g.npz'}", params), RecordingSource)
    with pytest.raises(InputError, match="no such scene file"):
        open_source(f"scene:{tmp_path / 'nope.toml'}", params)
    with pytest.raises(InputError, match=r"a recording is a grid file \(.npz\)"):
        open_source(f"recording:{scene}", params)
