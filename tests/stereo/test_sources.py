"""Sources: pairs, directories (both layouts, fps or timestamps.csv), SBS video, recordings,
cameras (absent here: a clear DeviceError), the synthetic source, and the errors users can cause."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from sonify.errors import DeviceError, InputError, ParameterError
from sonify.stereo.calibration import short_calibration
from sonify.stereo.sources import (CameraSource, DirectorySource, RecordingWriter, StereoFrame, SyntheticSource,
                            VideoSource, open_pair, open_recording, open_source, read_image)

from _stereo_data import SCENES


def pair(i: int, w: int = 64, h: int = 48):
    rng = np.random.default_rng(i)
    left = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
    return left, np.roll(left, -3, axis=1)


def write_pairs(d, n=3, layout="suffix", ext="png"):
    for i in range(n):
        l, r = pair(i)
        stem = f"f{i + 1}"
        if layout == "suffix":
            cv2.imwrite(str(d / f"{stem}_left.{ext}"), l)
            cv2.imwrite(str(d / f"{stem}_right.{ext}"), r)
        else:
            (d / "left").mkdir(exist_ok=True)
            (d / "right").mkdir(exist_ok=True)
            cv2.imwrite(str(d / "left" / f"{stem}.{ext}"), l)
            cv2.imwrite(str(d / "right" / f"{stem}.{ext}"), r)


def test_pair_of_files(tmp_path):
    write_pairs(tmp_path, 1)
    frames = list(open_pair(tmp_path / "f1_left.png", tmp_path / "f1_right.png", t=2.5))
    assert len(frames) == 1 and frames[0].t == 2.5
    assert np.array_equal(frames[0].left, pair(0)[0])
    assert "f1_left.png" in frames[0].identity


@pytest.mark.parametrize("layout", ["suffix", "folders"])
def test_directory_in_natural_stem_order_at_fps(tmp_path, layout):
    for i in (1, 2, 10):
        l, r = pair(i)
        if layout == "suffix":
            cv2.imwrite(str(tmp_path / f"f{i}_left.png"), l)
            cv2.imwrite(str(tmp_path / f"f{i}_right.png"), r)
        else:
            (tmp_path / "left").mkdir(exist_ok=True)
            (tmp_path / "right").mkdir(exist_ok=True)
            cv2.imwrite(str(tmp_path / "left" / f"f{i}.png"), l)
            cv2.imwrite(str(tmp_path / "right" / f"f{i}.png"), r)
    src = DirectorySource(tmp_path, fps=4.0)
    assert src.stems == ["f1", "f2", "f10"]
    frames = list(src)
    assert [f.t for f in frames] == [0.0, 0.25, 0.5]
    assert np.array_equal(frames[2].left, pair(10)[0])


def test_directory_timestamps_csv(tmp_path):
    write_pairs(tmp_path, 3)
    (tmp_path / "timestamps.csv").write_text("stem,t_s\nf1,0.0\nf2,0.05\nf3,0.3\n")
    assert [f.t for f in DirectorySource(tmp_path)] == [0.0, 0.05, 0.3]


@pytest.mark.parametrize("csv_text, match", [
    ("stem,t_s\nf1,0\nf2,x\nf3,1\n", "t_s = 'x' is not a number"),
    ("stem,t_s\nf1,0\nf2,0.5\n", "no time for stem 'f3'"),
    ("stem,t_s\nf1,0\nf2,0.5\nf3,0.5\n", "must increase strictly"),
])
def test_bad_timestamps(tmp_path, csv_text, match):
    write_pairs(tmp_path, 3)
    (tmp_path / "timestamps.csv").write_text(csv_text)
    with pytest.raises(InputError, match=match):
        DirectorySource(tmp_path)


def test_directory_errors(tmp_path):
    with pytest.raises(InputError, match="no such directory"):
        DirectorySource(tmp_path / "missing")
    with pytest.raises(InputError, match="no stereo pairs found"):
        DirectorySource(tmp_path)
    l, _ = pair(0)
    cv2.imwrite(str(tmp_path / "a_left.png"), l)
    with pytest.raises(InputError, match="stem 'a' has a left image but no right image"):
        DirectorySource(tmp_path)
    with pytest.raises(ParameterError):
        DirectorySource(tmp_path, fps=0)


def test_mismatched_sizes_name_the_file(tmp_path):
    l, r = pair(0)
    cv2.imwrite(str(tmp_path / "a_left.png"), l)
    cv2.imwrite(str(tmp_path / "a_right.png"), r[:, :-4])
    with pytest.raises(InputError, match=r"a_right.png: is 60x48 but .*a_left.png is 64x48"):
        list(DirectorySource(tmp_path))


def test_non_image_file_names_the_file(tmp_path):
    l, _ = pair(0)
    cv2.imwrite(str(tmp_path / "a_left.png"), l)
    (tmp_path / "a_right.png").write_text("hello")
    with pytest.raises(InputError, match="a_right.png: not an image file"):
        list(DirectorySource(tmp_path))
    with pytest.raises(InputError, match="no such image file"):
        read_image(tmp_path / "nothing.png")


def write_sbs_video(path, frames, fps=5.0):
    h, w = frames[0][0].shape[:2]
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), fps, (2 * w, h))
    assert vw.isOpened()
    for l, r in frames:
        vw.write(np.hstack([l, r]))
    vw.release()


def test_side_by_side_video_ends_cleanly(tmp_path):
    frames = [pair(i) for i in range(4)]
    p = tmp_path / "walk.avi"
    write_sbs_video(p, frames)
    got = list(VideoSource(p))
    assert len(got) == 4
    assert [round(f.t, 6) for f in got] == [0.0, 0.2, 0.4, 0.6]
    assert got[0].left.shape == (48, 64, 3)
    assert np.array_equal(got[1].left, frames[1][0])            # FFV1 is lossless
    assert list(VideoSource(p, max_frames=2))[-1].index == 1


def test_video_errors(tmp_path):
    with pytest.raises(InputError, match="no such video file"):
        VideoSource(tmp_path / "x.mp4")
    bad = tmp_path / "x.mp4"
    bad.write_text("not a video")
    with pytest.raises(InputError, match="not a video file"):
        VideoSource(bad)


def test_recording_write_and_replay(tmp_path):
    cal = short_calibration(100.0, 0.06, (64, 48))
    d = tmp_path / "rec"
    frames = [StereoFrame(*pair(i), t=0.1 * i + 0.013, identity=f"cam#{i}", index=i) for i in range(3)]
    with RecordingWriter(d, calibration=cal, source="camera:0") as rec:
        for f in frames:
            rec.write(f)
    meta = json.loads((d / "recording.json").read_text())
    assert meta["frames"] == 3 and meta["source"] == "camera:0"
    src = open_recording(d)
    back = list(src)
    assert [f.t for f in back] == [f.t for f in frames]
    assert all(np.array_equal(a.left, b.left) and np.array_equal(a.right, b.right) for a, b in zip(back, frames))
    assert src.calibration is not None and src.calibration.focal_px == 100.0
    assert isinstance(open_source(f"recording:{d}"), DirectorySource)
    assert open_source(str(d)).calibration is not None
    with pytest.raises(InputError, match="not empty"):
        RecordingWriter(d)
    seen = list(RecordingWriter(tmp_path / "rec3").tee(iter(frames)))
    assert len(seen) == 3 and len(list(open_recording(tmp_path / "rec3"))) == 3
    w2 = RecordingWriter(tmp_path / "rec2")
    w2.write(frames[1])
    with pytest.raises(ParameterError, match="must increase"):
        w2.write(frames[0])
    w2.close()


def test_camera_that_is_not_there():
    src = CameraSource("97")
    with pytest.raises(DeviceError, match="camera 97: cannot open"):
        list(src)
    with pytest.raises(ParameterError):
        CameraSource("0,1,2")


class _FakeCap:
    """A cv2.VideoCapture stand-in that delivers ``n`` frames and then nothing (unplugged)."""

    def __init__(self, n, frame):
        self.n, self.frame = n, frame

    def isOpened(self):
        return True

    def set(self, *a):
        return True

    def read(self):
        if self.n <= 0:
            return False, None
        self.n -= 1
        return True, self.frame.copy()

    def release(self):
        pass


def test_camera_disappearing_ends_cleanly(monkeypatch):
    sbs = np.hstack(pair(0))
    monkeypatch.setattr(cv2, "VideoCapture", lambda dev: _FakeCap(3, sbs))
    src = CameraSource("0", timeout_s=0.05)
    frames = list(src)
    assert len(frames) == 3 and frames[0].left.shape == (48, 64, 3)
    assert frames[0].identity == "camera:0#0"


def test_two_cameras(monkeypatch):
    l, r = pair(0)
    caps = iter([_FakeCap(2, l), _FakeCap(2, r)])
    monkeypatch.setattr(cv2, "VideoCapture", lambda dev: next(caps))
    frames = list(CameraSource("0,1", timeout_s=0.05))
    assert len(frames) == 2 and np.array_equal(frames[0].right, r)


def test_synthetic_source_has_truth_and_calibration():
    src = SyntheticSource(SCENES["mid"], fps=5.0, duration_s=0.4, width=160, height=120)
    frames = list(src)
    assert len(frames) == 2 and frames[1].t == pytest.approx(0.2)
    f = frames[0]
    assert f.left.shape == (120, 160) and set(f.truth) == {"disparity", "depth", "label"}
    assert src.calibration.image_size == (160, 120)
    assert src.mounting == (SCENES["mid"].camera.height_m, SCENES["mid"].camera.pitch_deg)


@pytest.mark.parametrize("spec, kind", [("pairs:{d}", DirectorySource), ("{d}", DirectorySource),
                                        ("video:{v}", VideoSource), ("{v}", VideoSource),
                                        ("scene:{s}", SyntheticSource), ("{s}", SyntheticSource),
                                        ("camera:3", CameraSource)])
def test_open_source_forms(tmp_path, spec, kind):
    d = tmp_path / "pairs"
    d.mkdir()
    write_pairs(d, 2)
    v = tmp_path / "sbs.avi"
    write_sbs_video(v, [pair(0)])
    s = tmp_path / "scene.toml"
    s.write_text('[scene]\nname = "s"\nduration_s = 1.0\n[[object]]\nkind = "box"\ny_m = 3.0\n')
    src = open_source(spec.format(d=d, v=v, s=s), fps=5.0)
    assert isinstance(src, kind)


def test_open_source_errors(tmp_path):
    with pytest.raises(InputError, match="no such file or directory"):
        open_source(str(tmp_path / "nope"))
    f = tmp_path / "notes.txt"
    f.write_text("x")
    with pytest.raises(InputError, match="not a stereo input"):
        open_source(str(f))
    with pytest.raises(InputError, match="needs an argument"):
        open_source("video:")
