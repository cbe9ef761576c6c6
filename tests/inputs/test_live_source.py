"""A stereo file as a live source: frames paced at their own times, like a camera delivers them."""

import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from sonify.inputs.live_source import StereoLiveSource

STEREO = Path(__file__).resolve().parents[2] / "samples" / "stereo"


def _pairs(folder, n):
    folder.mkdir()
    for i in range(n):
        for side in ("left", "right"):
            shutil.copy(STEREO / f"street_{side}.png", folder / f"{i:03d}_{side}.png")
    return str(folder)


def test_a_pairs_directory_is_paced_at_the_fps_and_stops_at_the_duration(tmp_path):
    src = StereoLiveSource(_pairs(tmp_path / "p", 4), "visual-system", [], str(STEREO / "street_calib.json"),
                           fps=10.0, duration_s=0.25)
    assert not src.live and src.identity["kind"] == "stereo"
    t0 = time.perf_counter()
    got = list(src)
    elapsed = time.perf_counter() - t0
    src.close()
    # frames at 0, 0.1, 0.2 s (the one at 0.3 s is past the duration): each delivered or, on a busy
    # machine where the first frame's start-up outlasts 0.1 s, dropped at capture, never queued
    assert len(got) + src.dropped_frames == 3 and len(got) >= 1
    captured = np.array([c for c, _ in got])
    offsets = (captured - captured[0]) / 0.1  # stamped at their own times: whole frame steps ...
    np.testing.assert_allclose(offsets, np.round(offsets), atol=1e-7)
    assert np.all(np.diff(offsets) >= 1 - 1e-7) and offsets[-1] <= 2 + 1e-7
    assert elapsed >= 0.1 * offsets[-1] - 0.01  # ... and not delivered before them
    assert all(g.shape == (15, 16) for _, g in got)


def test_close_ends_the_iteration(tmp_path):
    src = StereoLiveSource(_pairs(tmp_path / "p", 3), "visual-system", [], str(STEREO / "street_calib.json"),
                           fps=10.0)
    it = iter(src)
    next(it)
    src.close()
    with pytest.raises(StopIteration):
        next(it)


def test_a_frame_the_front_end_cannot_process_is_skipped_and_later_frames_still_play(tmp_path, monkeypatch, capsys):
    """One bad frame must not end the walker's guidance: it is skipped, counted and warned about
    once, and the frames after it are delivered."""
    import sonify.inputs.live_source as live_source

    real = live_source.process
    calls = {"n": 0}

    def flaky(fe, frame, fusion):
        calls["n"] += 1
        if calls["n"] == 2:
            raise ValueError("corrupt frame")
        return real(fe, frame, fusion)

    monkeypatch.setattr(live_source, "process", flaky)
    # 4 fps: a frame every 250 ms, which the front end meets on a busy machine too, so no frame is
    # dropped as stale (that rule has its own test below) and each one's fate is this test's
    src = StereoLiveSource(_pairs(tmp_path / "p", 4), "visual-system", [], str(STEREO / "street_calib.json"),
                           fps=4.0)
    got = list(src)
    src.close()
    assert len(got) == 3 and src.frame_errors == 1
    assert src.identity["frames_skipped"] == 1
    err = capsys.readouterr().err
    assert err.count("warning") == 1 and "corrupt frame" in err and "later frames still play" in err


@pytest.mark.parametrize("wrong", ["identical", "swapped"])
def test_a_wrong_pair_live_is_skipped_with_one_warning_and_never_a_free_grid(tmp_path, capsys, wrong):
    """Live, the wrong pairs the offline commands refuse (the same picture twice, the cameras
    swapped) give no grid at all: no all-free grid reaches the encoder (the session's sensor-lost
    cue sounds instead), one warning is printed, the frames are counted, and the good frames
    after them play."""
    folder = tmp_path / "p"
    folder.mkdir()
    for i in range(5):
        bad = i < 3
        left, right = "street_left.png", "street_right.png"
        if bad:
            left, right = (left, left) if wrong == "identical" else (right, left)
        shutil.copy(STEREO / left, folder / f"{i:03d}_left.png")
        shutil.copy(STEREO / right, folder / f"{i:03d}_right.png")
    src = StereoLiveSource(str(folder), "visual-system", [], str(STEREO / "street_calib.json"), fps=4.0)
    got = list(src)  # (4 fps: no frame dropped as stale on a busy machine, as above)
    src.close()
    assert len(got) == 2 and src.frame_errors == 3, (len(got), src.frame_errors)
    err = capsys.readouterr().err
    assert err.count("warning") == 1, err
    assert ("same picture" if wrong == "identical" else "look swapped") in err, err
    for _, g in got:                      # the good frames: the street's real content, not all free
        assert np.isfinite(g.distance).any()


def test_a_slow_front_end_drops_frames_instead_of_queueing_them(tmp_path, monkeypatch):
    """A front end five times slower than the frames (0.17 s a frame at 30 fps): it always runs on
    the newest capture, so the grids' age when ready stays near one run of it instead of growing
    frame by frame (queued, the last of 45 frames would come ~6 s late), and every frame is either
    delivered or counted as dropped."""
    import sonify.inputs.live_source as live_source

    real = live_source.process

    def slow(fe, frame, fusion):
        time.sleep(0.17)
        return real(fe, frame, fusion)

    monkeypatch.setattr(live_source, "process", slow)
    src = StereoLiveSource(_pairs(tmp_path / "p", 45), "visual-system", [], str(STEREO / "street_calib.json"),
                           fps=30.0)
    assert src.frame_interval_s == pytest.approx(1 / 30)
    ages = [time.perf_counter() - captured for captured, _ in src]
    assert src.dropped_frames >= 25 and len(ages) + src.dropped_frames + src.frame_errors == 45
    assert max(ages) < 1.0  # bounded: one front-end run plus a frame interval, with slack
