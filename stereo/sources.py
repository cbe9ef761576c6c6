"""Where stereo frames come from: files, directories, videos, cameras, recordings, scenes.

Every source is an iterable of :class:`StereoFrame` with a ``name`` (for messages and sidecars),
an optional ``calibration`` it knows by itself (the synthetic renderer, a recording), and
``close()``. A video that ends or a camera that stops delivering ends the iteration cleanly.

Forms (see :func:`open_source` for the CLI spelling):

- a pair of image files: :func:`open_pair`;
- a directory of pairs: ``<stem>_left.<ext>`` + ``<stem>_right.<ext>``, or ``left/<stem>.<ext>`` +
  ``right/<stem>.<ext>``; played in stem order at ``fps`` unless ``timestamps.csv`` (``stem,t_s``)
  gives the times: :class:`DirectorySource`;
- a side-by-side video (left half = left camera): :class:`VideoSource`;
- cameras via cv2.VideoCapture, one side-by-side device or two devices: :class:`CameraSource`;
- a recording (what a session saw, lossless): a directory of PNG pairs + ``timestamps.csv`` +
  ``recording.json`` written by :class:`RecordingWriter`, replayed by :func:`open_recording`;
- a scene (``.toml``) rendered by the synthetic stereo renderer: :class:`SyntheticSource`.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping

import cv2
import numpy as np

from sonify.errors import DeviceError, InputError, ParameterError
from sonify.scene import Scene
from sonify.stereo.calibration import Calibration, from_dict
from sonify.stereo.imageio import decode_image

IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".webp")
VIDEO_EXTS = (".mp4", ".avi", ".mkv", ".mov", ".m4v", ".webm", ".mpg", ".mpeg")


@dataclass(frozen=True, eq=False)
class StereoFrame:
    """One stereo pair: ``left`` and ``right`` images (grey or BGR uint8), time ``t`` in seconds,
    ``identity`` naming where it came from (file names, frame index), optional ground ``truth``."""

    left: np.ndarray
    right: np.ndarray
    t: float = 0.0
    identity: str = ""
    index: int = 0
    truth: Mapping[str, Any] | None = field(default=None, repr=False)

    def check(self) -> None:
        """InputError if the two views differ in size."""
        if self.left.shape[:2] != self.right.shape[:2]:
            raise InputError(f"{self.identity or 'stereo frame'}: left is {self.left.shape[1]}x{self.left.shape[0]} "
                             f"but right is {self.right.shape[1]}x{self.right.shape[0]}")


def read_image(path: str | os.PathLike) -> np.ndarray:
    """Read an image file (BGR or grey uint8); InputError naming the file when it is not one."""
    p = Path(path)
    img = decode_image(p, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError(f"{p}: not an image file OpenCV can read")
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    if img.dtype != np.uint8:
        raise InputError(f"{p}: unsupported pixel type {img.dtype}; expected 8-bit images")
    if img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    return img


def _pair_frame(lp: Path, rp: Path, t: float, index: int) -> StereoFrame:
    left, right = read_image(lp), read_image(rp)
    if left.shape[:2] != right.shape[:2]:
        raise InputError(f"{rp}: is {right.shape[1]}x{right.shape[0]} but {lp} is {left.shape[1]}x{left.shape[0]}; "
                         "a stereo pair needs equal sizes")
    return StereoFrame(left=left, right=right, t=t, identity=f"{lp} + {rp}", index=index)


class Source:
    """Base: iterate frames; ``calibration`` is what the source knows by itself (or None)."""

    name: str = ""
    calibration: Calibration | None = None
    mounting: tuple[float, float] | None = None     # (height_m, pitch_deg) when the source knows it

    def __iter__(self) -> Iterator[StereoFrame]:  # pragma: no cover - abstract
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class PairSource(Source):
    """One stereo pair of image files, one frame at time ``t``."""

    def __init__(self, left: str | os.PathLike, right: str | os.PathLike, t: float = 0.0) -> None:
        self.left, self.right, self.t = Path(left), Path(right), float(t)
        self.name = f"{self.left} + {self.right}"
        for p in (self.left, self.right):
            if not p.is_file():
                raise InputError(f"{p}: no such image file")

    def __iter__(self) -> Iterator[StereoFrame]:
        yield _pair_frame(self.left, self.right, self.t, 0)


def open_pair(left: str | os.PathLike, right: str | os.PathLike, t: float = 0.0) -> PairSource:
    return PairSource(left, right, t)


def _natural_key(stem: str):
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", stem)]


def _read_timestamps(path: Path, stems: list[str]) -> dict[str, float]:
    out: dict[str, float] = {}
    from sonify.files import read_text

    try:
        rows = list(csv.reader(io.StringIO(read_text(path, "timestamps file"), newline="")))
    except csv.Error as e:
        raise InputError(f"{path}: cannot read timestamps ({e})") from None
    for i, row in enumerate(rows, 1):
        if not row or (i == 1 and row[0].strip().lower() == "stem"):
            continue
        if len(row) != 2:
            raise InputError(f"{path}:{i}: expected 'stem,t_s', got {','.join(row)!r}")
        try:
            t = float(row[1])
        except ValueError:
            raise InputError(f"{path}:{i}: t_s = {row[1]!r} is not a number") from None
        if not math.isfinite(t):
            raise InputError(f"{path}:{i}: t_s must be finite")
        out[row[0].strip()] = t
    missing = [s for s in stems if s not in out]
    if missing:
        raise InputError(f"{path}: no time for stem {missing[0]!r} ({len(missing)} stems missing)")
    ts = [out[s] for s in stems]
    if any(b <= a for a, b in zip(ts, ts[1:])):
        raise InputError(f"{path}: times must increase strictly in stem order")
    return out


class DirectorySource(Source):
    """A directory of stereo pairs (see the module docstring), in natural stem order."""

    def __init__(self, directory: str | os.PathLike, fps: float = 10.0, *, calibration: Calibration | None = None) -> None:
        d = Path(directory)
        if not d.is_dir():
            raise InputError(f"{d}: no such directory of stereo pairs")
        if not (fps > 0 and math.isfinite(fps)):
            raise ParameterError(f"fps = {fps} is not allowed: must be > 0")
        self.directory, self.fps = d, float(fps)
        self.name = str(d)
        self.calibration = calibration
        pairs: dict[str, tuple[Path, Path]] = {}
        if (d / "left").is_dir() and (d / "right").is_dir():
            lefts = {p.stem: p for p in (d / "left").iterdir() if p.suffix.lower() in IMAGE_EXTS}
            rights = {p.stem: p for p in (d / "right").iterdir() if p.suffix.lower() in IMAGE_EXTS}
        else:
            lefts, rights = {}, {}
            for p in d.iterdir():
                if p.suffix.lower() not in IMAGE_EXTS:
                    continue
                m = re.fullmatch(r"(.+)_(left|right)", p.stem, flags=re.IGNORECASE)
                if m:
                    (lefts if m.group(2).lower() == "left" else rights)[m.group(1)] = p
        unpaired = sorted(set(lefts) ^ set(rights), key=_natural_key)
        if unpaired:
            s = unpaired[0]
            have, lack = ("left", "right") if s in lefts else ("right", "left")
            raise InputError(f"{d}: stem {s!r} has a {have} image but no {lack} image")
        for s in lefts:
            pairs[s] = (lefts[s], rights[s])
        if not pairs:
            raise InputError(f"{d}: no stereo pairs found; expected <stem>_left.<ext> and <stem>_right.<ext> "
                             "or left/<stem>.<ext> and right/<stem>.<ext>")
        self.stems = sorted(pairs, key=_natural_key)
        self.pairs = pairs
        ts_path = d / "timestamps.csv"
        if ts_path.is_file():
            ts = _read_timestamps(ts_path, self.stems)
            self.times = [ts[s] for s in self.stems]
        else:
            self.times = [i / self.fps for i in range(len(self.stems))]

    def __len__(self) -> int:
        return len(self.stems)

    def __iter__(self) -> Iterator[StereoFrame]:
        for i, s in enumerate(self.stems):
            lp, rp = self.pairs[s]
            yield _pair_frame(lp, rp, self.times[i], i)


def _split_sbs(frame: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    w = frame.shape[1]
    if w % 2:
        raise InputError(f"{what}: a side-by-side frame needs an even width, got {w}")
    return frame[:, : w // 2], frame[:, w // 2:]


class VideoSource(Source):
    """A side-by-side stereo video file (left half = left camera); ends cleanly at the last frame."""

    def __init__(self, path: str | os.PathLike, fps: float | None = None, max_frames: int | None = None) -> None:
        p = Path(path)
        if not p.is_file():
            raise InputError(f"{p}: no such video file")
        self.path, self.name = p, str(p)
        self.fps_override = fps
        self.max_frames = max_frames
        cap = cv2.VideoCapture(str(p))
        ok = cap.isOpened()
        frame = cap.read()[1] if ok else None
        cap.release()
        if frame is None:
            raise InputError(f"{p}: not a video file OpenCV can read")
        _split_sbs(frame, str(p))

    def __iter__(self) -> Iterator[StereoFrame]:
        cap = cv2.VideoCapture(str(self.path))
        try:
            fps = self.fps_override or cap.get(cv2.CAP_PROP_FPS) or 0.0
            if not (fps and math.isfinite(fps) and fps > 0):
                fps = 30.0
            i = 0
            while self.max_frames is None or i < self.max_frames:
                ok, frame = cap.read()
                if not ok or frame is None:
                    return
                left, right = _split_sbs(frame, str(self.path))
                yield StereoFrame(left=left, right=right, t=i / fps, identity=f"{self.path}#{i}", index=i)
                i += 1
        finally:
            cap.release()


class CameraSource(Source):
    """Live cameras through cv2.VideoCapture: one side-by-side device (``"0"``) or two (``"0,1"``).

    Stops cleanly (no exception, no hang on our side) when a device stops delivering frames for
    ``timeout_s``; fails with DeviceError if a device cannot be opened.
    """

    def __init__(self, devices: str | int | tuple, width: int | None = None, height: int | None = None,
                 timeout_s: float = 2.0, max_frames: int | None = None) -> None:
        if isinstance(devices, (int, str)):
            parts = [p.strip() for p in str(devices).split(",") if p.strip()]
        else:
            parts = [str(p) for p in devices]
        if len(parts) not in (1, 2):
            raise ParameterError(f"camera: give one side-by-side device or two devices 'L,R', got {devices!r}")
        self.devices = [int(p) if p.isdigit() else p for p in parts]
        self.name = "camera:" + ",".join(parts)
        self.size = (width, height)
        self.timeout_s = float(timeout_s)
        self.max_frames = max_frames
        self.caps: list = []

    def open(self) -> None:
        """Open the devices now (a DeviceError before anything else starts); idempotent."""
        if self.caps:
            return
        for dev in self.devices:
            cap = cv2.VideoCapture(dev)
            if not cap.isOpened():
                for c in self.caps:
                    c.release()
                self.caps = []
                raise DeviceError(f"camera {dev!r}: cannot open the device (is it connected? see 'v4l2-ctl --list-devices')")
            cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # the newest frame, not one the driver queued (if it can)
            for prop in ("CAP_PROP_OPEN_TIMEOUT_MSEC", "CAP_PROP_READ_TIMEOUT_MSEC"):
                if hasattr(cv2, prop):
                    cap.set(getattr(cv2, prop), self.timeout_s * 1000)
            if self.size[0] and self.size[1]:
                w = self.size[0] * (2 if len(self.devices) == 1 else 1)
                cap.set(cv2.CAP_PROP_FRAME_WIDTH, w)
                cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.size[1])
            self.caps.append(cap)

    def _read(self):
        frames = []
        for cap in self.caps:
            ok, f = cap.read()
            if not ok or f is None:
                return None
            frames.append(f)
        return frames

    def __iter__(self) -> Iterator[StereoFrame]:
        self.open()
        t0 = time.monotonic()
        i = 0
        try:
            while self.max_frames is None or i < self.max_frames:
                start = time.monotonic()
                frames = self._read()
                while frames is None and time.monotonic() - start < self.timeout_s:
                    time.sleep(0.01)
                    frames = self._read()
                if frames is None:
                    return          # the camera disappeared: end cleanly
                if len(frames) == 1:
                    left, right = _split_sbs(frames[0], self.name)
                else:
                    left, right = frames
                    if left.shape[:2] != right.shape[:2]:
                        raise DeviceError(f"{self.name}: the two cameras deliver {left.shape[1]}x{left.shape[0]} and "
                                          f"{right.shape[1]}x{right.shape[0]}; set both to one size")
                yield StereoFrame(left=left, right=right, t=time.monotonic() - t0, identity=f"{self.name}#{i}", index=i)
                i += 1
        finally:
            self.close()

    def close(self) -> None:
        for c in self.caps:
            c.release()
        self.caps = []


# --- recordings --------------------------------------------------------------------------------------

RECORDING_MARKER = "recording.json"


class RecordingWriter:
    """Write the frames a session saw, losslessly: ``DIR/000000_left.png`` ..., ``timestamps.csv``
    (``stem,t_s``) and ``recording.json`` (format, frame count, calibration if given). The marker file
    is written last, so an interrupted recording is still a readable directory of pairs."""

    def __init__(self, directory: str | os.PathLike, calibration: Calibration | None = None, source: str = "") -> None:
        d = Path(directory)
        if d.exists() and any(d.iterdir()):
            raise InputError(f"{d}: recording directory exists and is not empty")
        d.mkdir(parents=True, exist_ok=True)
        self.directory, self.calibration, self.source = d, calibration, source
        self.count = 0
        self._ts = open(d / "timestamps.csv", "w", newline="", encoding="utf-8")
        self._ts.write("stem,t_s\n")
        self._last_t = -math.inf

    def write(self, frame: StereoFrame) -> None:
        if not frame.t > self._last_t:
            raise ParameterError(f"recording: frame times must increase ({frame.t} after {self._last_t})")
        stem = f"{self.count:06d}"
        for side, img in (("left", frame.left), ("right", frame.right)):
            if not cv2.imwrite(str(self.directory / f"{stem}_{side}.png"), img):
                raise InputError(f"{self.directory}: cannot write {stem}_{side}.png")
        self._ts.write(f"{stem},{frame.t!r}\n")
        self._ts.flush()
        self._last_t = frame.t
        self.count += 1

    def tee(self, source) -> Iterator[StereoFrame]:
        """Pass the frames of ``source`` through, recording each one (``sonify live`` recording)."""
        try:
            for frame in source:
                self.write(frame)
                yield frame
        finally:
            self.close()

    def close(self) -> None:
        if self._ts.closed:
            return
        self._ts.close()
        meta = {"format": "sonify-stereo-recording", "version": 1, "frames": self.count, "source": self.source,
                "calibration": self.calibration.to_dict() if self.calibration is not None else None}
        tmp = self.directory / (RECORDING_MARKER + ".tmp")
        tmp.write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")
        os.replace(tmp, self.directory / RECORDING_MARKER)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_recording(directory: str | os.PathLike) -> DirectorySource:
    """Replay a recording: its frames at their recorded times, with its calibration if it has one."""
    d = Path(directory)
    marker = d / RECORDING_MARKER
    cal = None
    if marker.is_file():
        try:
            meta = json.loads(marker.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as e:
            raise InputError(f"{marker}: not a valid recording marker ({e.__class__.__name__})") from None
        if not isinstance(meta, dict) or meta.get("format") != "sonify-stereo-recording":
            raise InputError(f"{marker}: not a sonify stereo recording")
        if meta.get("calibration") is not None:
            cal = from_dict(meta["calibration"], where=f"{marker} calibration")
    elif not d.is_dir():
        raise InputError(f"{d}: no such recording directory")
    if not (d / "timestamps.csv").is_file():
        raise InputError(f"{d}: a recording needs timestamps.csv")
    return DirectorySource(d, calibration=cal)


# --- synthetic ---------------------------------------------------------------------------------------

class SyntheticSource(Source):
    """Frames of a scene from the synthetic stereo renderer, with exact ground truth in ``truth``."""

    def __init__(self, scene: Scene, fps: float = 10.0, duration_s: float | None = None, *, width: int = 640,
                 height: int = 480, baseline_m: float = 0.063, noise_sigma: float = 2.0, seed: int = 0,
                 sky: str = "blank") -> None:
        from sonify.stereo.synthetic import synthetic_calibration
        if not (fps > 0 and math.isfinite(fps)):
            raise ParameterError(f"fps = {fps} is not allowed: must be > 0")
        self.scene, self.fps = scene, float(fps)
        self.duration_s = scene.duration_s if duration_s is None else float(duration_s)
        self.size = (int(width), int(height))
        self.baseline_m, self.noise_sigma, self.seed, self.sky = baseline_m, noise_sigma, seed, sky
        self.name = f"scene:{scene.name}"
        self.calibration = synthetic_calibration(scene, width, height, baseline_m)
        self.mounting = (scene.camera.height_m, scene.camera.pitch_deg)

    def __len__(self) -> int:
        return max(1, int(math.floor(self.duration_s * self.fps + 1e-9)))

    def frame(self, i: int) -> StereoFrame:
        from sonify.stereo.synthetic import render_stereo
        t = i / self.fps
        r = render_stereo(self.scene, self.size[0], self.size[1], t, baseline_m=self.baseline_m,
                          noise_sigma=self.noise_sigma, seed=self.seed + i, sky=self.sky)
        return StereoFrame(left=r.left, right=r.right, t=t, identity=f"{self.name}#{i}", index=i,
                           truth={"disparity": r.disparity, "depth": r.depth, "label": r.label})

    def __iter__(self) -> Iterator[StereoFrame]:
        for i in range(len(self)):
            yield self.frame(i)


# --- one entry point for the CLI -------------------------------------------------------------------

def open_source(spec: str, *, fps: float = 10.0, right: str | None = None) -> Source:
    """Open a source from a CLI argument.

    Prefixed: ``camera:0`` / ``camera:0,1``, ``video:FILE``, ``pairs:DIR``, ``scene:FILE.toml``,
    ``recording:DIR``. Unprefixed: a directory (a recording if it holds recording.json, else pairs),
    a ``.toml`` scene, a video file by extension, or with ``right`` given, a left image file.
    """
    kinds = ("camera", "video", "pairs", "scene", "recording")
    m = re.fullmatch(r"([a-z]+):(.*)", spec)
    if m and m.group(1) in kinds:
        kind, arg = m.group(1), m.group(2)
        if not arg:
            raise InputError(f"{spec}: {kind}: needs an argument")
    elif right is not None:
        return open_pair(spec, right)
    else:
        p = Path(spec)
        if p.is_dir():
            kind = "recording" if (p / RECORDING_MARKER).is_file() else "pairs"
        elif p.suffix.lower() == ".toml":
            kind = "scene"
        elif p.suffix.lower() in VIDEO_EXTS:
            kind = "video"
        elif not p.exists():
            raise InputError(f"{spec}: no such file or directory")
        else:
            raise InputError(f"{spec}: not a stereo input; expected a directory of pairs, a side-by-side video "
                             f"({', '.join(VIDEO_EXTS)}), a scene (.toml), a recording, or --left/--right images")
        arg = spec
    if kind == "camera":
        return CameraSource(arg)
    if kind == "video":
        return VideoSource(arg)
    if kind == "pairs":
        return DirectorySource(arg, fps=fps)
    if kind == "recording":
        return open_recording(arg)
    return SyntheticSource(Scene.load(arg), fps=fps)
