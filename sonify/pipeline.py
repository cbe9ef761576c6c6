"""The pipeline: source -> DepthGrid -> encoder -> Cues -> renderer, wired from a preset.

Only this module and :mod:`sonify.cli.main` import the plug-in packages (``stereo``, ``encoders``);
everything else depends on the contracts alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

import sonify
from sonify.encoders import registry
from sonify.encoders.base import Encoder
from sonify.cues import Cues
from sonify.errors import InputError, ParameterError
from sonify.files import sha256_file
from sonify.grid import DepthGrid, load_grids
from sonify.haptics.belt import BeltParams, BeltRenderer, BeltSchedule
from sonify.render.offline import Rendered, render_timeline
from sonify.params import build, to_table
from sonify.preset import GridParams, Preset
from sonify.scene import Camera, Scene
from sonify.audio.engine import AudioEngine, AudioParams

DEFAULT_FPS = 15.0
DEFAULT_GRID_DURATION_S = 2.0


@dataclass
class Resolved:
    """A preset with every section checked and built into its parameter object."""

    preset: Preset
    encoder: Encoder
    grid: GridParams
    camera: Camera
    audio: AudioParams
    belt: BeltParams

    def new_encoder_state(self) -> Any:
        return self.encoder.new_state()

    def as_json(self) -> dict[str, Any]:
        return {"name": self.preset.name, "origin": self.preset.origin, "encoder": self.preset.encoder,
                "overrides": list(self.preset.overrides),
                "parameters": {"grid": to_table(self.grid), "camera": to_table(self.camera),
                               "encoder": to_table(self.encoder.params), "audio": to_table(self.audio),
                               "belt": to_table(self.belt)}}


def resolve(preset: Preset) -> Resolved:
    """Check every section of ``preset`` (unknown keys, types, ranges) and build its objects."""
    where = preset.origin
    cls = registry.get(preset.encoder)
    enc_params = build(cls.Params, preset.section("encoder"), f"{where} [encoder]")
    grid = build(GridParams, preset.section("grid"), f"{where} [grid]")
    camera = build(Camera, preset.section("camera"), f"{where} [camera]")
    audio = build(AudioParams, preset.section("audio"), f"{where} [audio]")
    belt = build(BeltParams, preset.section("belt"), f"{where} [belt]")
    from sonify.stereo import FrontEndParams  # checked now, so `presets check` catches a bad [frontend]

    build(FrontEndParams, preset.section("frontend"), f"{where} [frontend]")
    return Resolved(preset=preset, encoder=cls(enc_params), grid=grid, camera=camera, audio=audio, belt=belt)


# --- inputs -----------------------------------------------------------------------------------------

@dataclass
class Timeline:
    """Grids in time order (lazily), the span to render, and what the input was (for the sidecar)."""

    grids: Callable[[], Iterator[DepthGrid]]
    t0: float
    duration_s: float
    identity: dict[str, Any] = field(default_factory=dict)
    scene: Scene | None = None
    fps: float = DEFAULT_FPS
    frontend: Any = None  # the stereo front end that made the grids, if any (for pictures)
    frames: list[DepthGrid] | None = None  # the input's own grids, before a single one is held


def _frame_times(duration_s: float, fps: float) -> np.ndarray:
    return np.arange(int(math.ceil(duration_s * fps - 1e-9))) / fps


def scene_timeline(scene: Scene, resolved: Resolved, fps: float, duration_s: float | None,
                   identity: dict[str, Any]) -> Timeline:
    duration = scene.duration_s if duration_s is None else duration_s
    g = resolved.grid

    static = all(o.velocity_mps == (0.0, 0.0) for o in scene.objects)

    def grids() -> Iterator[DepthGrid]:
        still = None
        for t in _frame_times(duration, fps):
            if still is None or not static:
                still = scene.grid(g.rows, g.cols, float(t), supersample=g.supersample, min_height_m=g.min_height_m)
                yield still
            else:  # nothing moves: the same grid at a new time
                yield still.at_time(float(t))

    return Timeline(grids=grids, t0=0.0, duration_s=duration, identity=identity, scene=scene, fps=fps)


def grid_file_timeline(path: Path, fps: float, duration_s: float | None) -> Timeline:
    grids = load_grids(path)
    identity = {"kind": "grid", "path": str(path), "sha256": sha256_file(path), "frames": len(grids)}
    return grids_timeline(grids, identity, fps, duration_s)


def grids_timeline(grids: list[DepthGrid], identity: dict[str, Any], fps: float,
                   duration_s: float | None) -> Timeline:
    """One grid: held and re-timed at ``fps`` (default 2 s). A sequence: at its own times."""
    if len(grids) == 1:
        one = grids[0]
        duration = DEFAULT_GRID_DURATION_S if duration_s is None else duration_s

        def repeat() -> Iterator[DepthGrid]:
            for t in _frame_times(duration, fps):
                yield one.at_time(float(t))

        return Timeline(grids=repeat, t0=0.0, duration_s=duration, identity=identity, fps=fps, frames=grids)
    times = np.array([g.t for g in grids])
    step = float(np.median(np.diff(times)))
    duration = float(times[-1] - times[0] + step) if duration_s is None else duration_s
    return Timeline(grids=lambda: iter(grids), t0=float(times[0]), duration_s=duration, identity=identity,
                    fps=1.0 / step, frames=grids)


# --- stereo inputs ----------------------------------------------------------------------------------

STEREO_VIDEO = (".mp4", ".avi", ".mkv", ".mov", ".m4v", ".webm")


def stereo_frontend(resolved: Resolved, calibration: Any, mounting: tuple[float, float] | None = None):
    """The preset's stereo front end ([frontend], [grid] rows/cols, [camera] mounting prior)."""
    from sonify import stereo

    frontend = resolved.preset.section("frontend")
    # [grid] min_height_m (LeChal's 15 cm) means the same for stereo as for scenes: anything lower
    # above the ground plane is ground.
    tolerance = frontend.get("ground_tolerance_m", stereo.FrontEndParams().ground_tolerance_m)
    if isinstance(tolerance, (int, float)) and resolved.grid.min_height_m > tolerance:
        frontend["ground_tolerance_m"] = resolved.grid.min_height_m
    tables = {"frontend": frontend, "grid": to_table(resolved.grid), "camera": to_table(resolved.camera)}
    return stereo.frontend_from_preset(tables, calibration, where=resolved.preset.origin, mounting=mounting)


def _calibration_for(source: Any, calib: str | None, spec: str):
    from sonify import stereo

    if calib is not None:
        return stereo.load_calibration(calib)
    if getattr(source, "calibration", None) is not None:
        return source.calibration
    raise InputError(f"{spec}: a stereo input needs --calib CALIB.json (focal length and baseline)")


def _files_sha256(paths: list[Path]) -> str:
    import hashlib

    h = hashlib.sha256()
    for p in paths:
        h.update(sha256_file(p).encode())
    return h.hexdigest()


def open_stereo(spec: str, resolved: Resolved, fps: float, *, right: str | None = None,
                calib: str | None = None):
    """(source, front end, identity) for a stereo INPUT: a pair (``right`` given), a directory of
    pairs, a recording directory, a side-by-side video, or a ``camera:``/``video:``/``pairs:``/
    ``recording:`` spec."""
    from sonify import stereo

    source = stereo.open_source(spec, fps=fps, right=right)
    try:
        cal = _calibration_for(source, calib, spec)
        fe = stereo_frontend(resolved, cal, mounting=getattr(source, "mounting", None))
    except BaseException:
        source.close()
        raise
    path = Path(spec.partition(":")[2] if ":" in spec and not Path(spec).exists() else spec)
    files = [path] + ([Path(right)] if right else [])
    if path.is_dir():
        files = sorted(p for p in path.rglob("*") if p.is_file())
    identity = {"kind": "stereo", "source": source.name or spec, "path": str(path),
                "sha256": _files_sha256(files) if all(f.is_file() for f in files) else None,
                "calibration": calib}
    return source, fe, identity


class StereoLiveSource:
    """A live stereo source for ``sonify live``: (capture time on ``time.perf_counter``, DepthGrid)
    pairs. Cameras run as fast as frames arrive; files (video, pairs, recordings) are paced at
    their own timestamps. The front end is the starting preset's ([frontend], [grid], [camera])."""

    def __init__(self, spec: str, preset: str, overrides: list[str], calib: str | None, fps: float,
                 duration_s: float | None = None) -> None:
        import threading

        from sonify.preset import load_preset

        resolved = resolve(load_preset(preset).with_overrides(overrides))
        self.source, self.frontend, self.identity = open_stereo(spec, resolved, fps, calib=calib)
        self.live = spec.startswith("camera:")
        if self.live:
            self.source.open()  # a missing camera is reported before the audio starts
        self.duration_s = duration_s
        self._stop = threading.Event()

    def close(self) -> None:
        self._stop.set()
        self.source.close()

    def __iter__(self) -> Iterator[tuple[float, DepthGrid]]:
        import time

        start = time.perf_counter()
        first = None
        for frame in self.source:
            if self._stop.is_set():
                return
            first = frame.t if first is None else first
            due = frame.t - first
            if self.duration_s is not None and due >= self.duration_s:
                return
            if self.live:
                captured = time.perf_counter()
            else:  # a file: wait for the frame's time, as a camera would deliver it
                captured = start + due
                wait = captured - time.perf_counter()
                if wait > 0 and self._stop.wait(wait):
                    return
            yield captured, self.frontend.process(frame)


def stereo_timeline(spec: str, resolved: Resolved, fps: float, duration_s: float | None, *,
                    right: str | None = None, calib: str | None = None) -> Timeline:
    """Run the front end over every frame of a stereo input; the grids then play at their times."""
    source, fe, identity = open_stereo(spec, resolved, fps, right=right, calib=calib)
    grids: list[DepthGrid] = []
    with source:
        for frame in source:
            if duration_s is not None and grids and frame.t - grids[0].t >= duration_s:
                break
            grids.append(fe.process(frame))
    if not grids:
        raise InputError(f"{spec}: the stereo input has no frames")
    identity["frames"] = len(grids)
    timeline = grids_timeline(grids, identity, fps, duration_s)
    timeline.frontend = fe
    return timeline


def open_input(spec: str, resolved: Resolved, fps: float = DEFAULT_FPS, duration_s: float | None = None,
               *, right: str | None = None, calib: str | None = None) -> Timeline:
    """An INPUT of ``sonify render``/``grid``: a grid file (.npz), a scene file (.toml), or a stereo
    input (a left image with ``right``, a directory of pairs or a recording, a side-by-side
    video, or a prefixed ``pairs:``/``video:``/``recording:`` spec) with ``calib``."""
    if not (math.isfinite(fps) and 0 < fps <= 1000):
        raise ParameterError(f"--fps {fps} is not allowed: must be > 0 and <= 1000")
    if duration_s is not None and not (math.isfinite(duration_s) and 0 < duration_s <= 24 * 3600):
        raise ParameterError(f"--duration {duration_s} is not allowed: must be > 0 s and <= 24 h")
    path = Path(spec)
    kind = spec.partition(":")[0]
    if right is not None or (not path.exists() and kind in ("pairs", "video", "recording", "camera")):
        return stereo_timeline(spec, resolved, fps, duration_s, right=right, calib=calib)
    if not path.exists():
        raise InputError(f"{spec}: no such input file")
    suffix = path.suffix.lower()
    if path.is_dir() or suffix in STEREO_VIDEO:
        return stereo_timeline(spec, resolved, fps, duration_s, calib=calib)
    if suffix == ".npz":
        return grid_file_timeline(path, fps, duration_s)
    if suffix == ".toml":
        scene = Scene.load(path)
        identity = {"kind": "scene", "path": str(path), "sha256": sha256_file(path)}
        return scene_timeline(scene, resolved, fps, duration_s, identity)
    raise InputError(f"{spec}: unknown input kind {suffix or '(no extension)'}; allowed: a grid file (.npz), "
                     "a scene file (.toml), a directory of stereo pairs, a side-by-side video, or --left/--right")


# --- running ----------------------------------------------------------------------------------------

def encode(timeline: Timeline, resolved: Resolved) -> Iterator[tuple[DepthGrid, Cues]]:
    """Each grid of the timeline with the cues the preset's encoder makes of it."""
    state = resolved.new_encoder_state()
    for grid in timeline.grids():
        yield grid, resolved.encoder.encode(grid, state)


@dataclass
class OfflineResult:
    """The audio, the belt schedule (``schedule.motors == 0`` when the encoder drives no belt),
    a few (grid, cues) snapshots for pictures, and the sidecar."""

    rendered: Rendered
    schedule: BeltSchedule
    snapshots: list[tuple[DepthGrid, Cues]]
    sidecar: dict[str, Any]


def render_with(engine: AudioEngine, timeline: Timeline, resolved: Resolved, snapshots: int = 0
                ) -> tuple[Rendered, BeltSchedule, list[tuple[DepthGrid, Cues]]]:
    """The timeline's cues through ``engine`` (as it stands: fresh, or pre-rolled by a caller) and
    the belt renderer: (audio, belt schedule, ``snapshots`` evenly spaced (grid, cues) pairs)."""
    kept: list[tuple[DepthGrid, Cues]] = []
    wanted = [timeline.t0 + (i + 0.5) * timeline.duration_s / snapshots for i in range(snapshots)]
    belt = BeltRenderer(resolved.belt)
    end = timeline.t0 + timeline.duration_s

    def cues() -> Iterator[Cues]:
        for grid, c in encode(timeline, resolved):
            if len(kept) < len(wanted) and grid.t >= wanted[len(kept)] - 1e-9:
                kept.append((grid, c))
            if c.t < end:
                belt.feed(c.t - timeline.t0, c.haptic)  # belt times, like audio, start at 0
            yield c

    rendered = render_timeline(cues(), engine, timeline.duration_s, t0=timeline.t0)
    return rendered, belt.finish(end_t=timeline.duration_s), kept


def render_offline(timeline: Timeline, resolved: Resolved, *, snapshots: int = 0,
                   seed: int | None = None) -> OfflineResult:
    """Render the timeline to audio; keep ``snapshots`` evenly spaced (grid, cues) pairs for pictures."""
    engine = AudioEngine(resolved.audio, block=offline_block(resolved.audio.sample_rate, timeline.fps))
    rendered, schedule, kept = render_with(engine, timeline, resolved, snapshots)
    sidecar = make_sidecar(resolved, timeline, rendered, seed=seed, calibration=timeline_calibration(timeline))
    return OfflineResult(rendered=rendered, schedule=schedule, snapshots=kept, sidecar=sidecar)


def render_offline_remote(timeline: Timeline, resolved: Resolved, script: Any, rmap: Any, *,
                          overrides: list[str] = (), snapshots: int = 0, seed: int | None = None) -> OfflineResult:
    """Render the timeline with presets switched by a remote script (a :class:`sonify.remote.control.MidiScript`)
    at its times: each message takes effect at the first frame at or after it, with the live
    session's crossfade, announcement and safety cues (:mod:`sonify.session.conductor`), so the WAV is what
    the walker would have heard with the same presses. ``rmap`` (a RemoteMap) lists the presets."""
    from sonify.remote.control import QUIET, ControlState, RemoteControl
    from sonify.session.conductor import Conductor, Mixer, build_slots, session_presets

    names, start = session_presets(resolved.preset.origin, rmap)
    block = offline_block(resolved.audio.sample_rate, timeline.fps)
    slots = build_slots(names, list(overrides), block, rmap)
    slots[start].resolved, slots[start].state = resolved, resolved.new_encoder_state()
    mixer = Mixer(slots, start)
    control = RemoteControl(rmap, len(slots))
    quiet = names.index(QUIET) if QUIET in names else None
    state = ControlState.for_map(rmap, len(slots), start, quiet)
    conductor = Conductor(slots, mixer, state, control)
    sr = mixer.sr
    total = int(round(timeline.duration_s * sr))
    audio = np.zeros((total, 2), dtype=np.float32)
    pos = 0
    kept: list[tuple[DepthGrid, Cues]] = []
    wanted = [(i + 0.5) * timeline.duration_s / snapshots for i in range(snapshots)]

    def advance(until: int) -> None:
        nonlocal pos
        while pos < until:
            n = min(block, until - pos)
            mixer.render(n, audio[pos:pos + n], pos / sr)
            pos += n

    if timeline.scene is not None:  # a scene is gridded with whichever preset is current
        def frames() -> Iterator[DepthGrid]:
            for t in _frame_times(timeline.duration_s, timeline.fps):
                g = conductor.grid_params()
                yield timeline.scene.grid(g.rows, g.cols, float(t), supersample=g.supersample,
                                          min_height_m=g.min_height_m)
    else:
        frames = timeline.grids
    belt = BeltRenderer(resolved.belt)
    for grid in frames():
        t = grid.t - timeline.t0
        first = max(0, int(round(t * sr)))
        if first >= total:
            break
        advance(first)
        script.feed_until(t, control)
        conductor.step((t, grid), force=True)
        belt.feed(t, conductor.haptic)  # the belt follows the preset of the moment, like the audio
        slot = slots[state.index]
        if len(kept) < len(wanted) and t >= wanted[len(kept)] - 1e-9:  # quiet: the grid, no voices
            kept.append((grid, Cues(t, ()) if slot.resolved is None else
                         slot.resolved.encoder.encode(grid, slot.resolved.new_encoder_state())))
    advance(total)
    rendered = Rendered(audio=audio, sample_rate=sr, events=mixer.events(), frames=mixer.frames,
                        limited_blocks=sum(s.engine.limited_blocks for s in slots))
    sidecar = make_sidecar(resolved, timeline, rendered, seed=seed)
    sidecar["remote"] = {"script": str(script.path), "sha256": sha256_file(script.path), "map": rmap.origin,
                         "presets": [{"index": s.number, "name": s.name} for s in slots],
                         "messages": dict(control.counts), "switches": conductor.counts["switches"]}
    return OfflineResult(rendered=rendered, schedule=belt.finish(end_t=timeline.duration_s), snapshots=kept,
                         sidecar=sidecar)


def timeline_calibration(timeline: Timeline) -> dict[str, Any] | None:
    """The stereo calibration behind a timeline's grids, for the sidecar (None for grids/scenes)."""
    fe = timeline.frontend
    return None if fe is None else fe.calibration.to_dict()


def offline_block(sample_rate: int, fps: float) -> int:
    """One engine block per frame when a frame is a whole number of samples (the fast path:
    no partial blocks), else 4096."""
    per_frame = sample_rate / fps
    if abs(per_frame - round(per_frame)) < 1e-6 and 64 <= round(per_frame) <= 8192:
        return int(round(per_frame))
    return 4096


def _finite_or_none(x: float) -> float | None:
    return round(x, 3) if math.isfinite(x) else None


def make_sidecar(resolved: Resolved, timeline: Timeline, rendered: Rendered, *, seed: int | None,
                 subtype: str = "FLOAT", calibration: Any = None) -> dict[str, Any]:
    from sonify.audio.wav import peak_dbfs, rms_dbfs

    return {
        "software": {"name": "sonify", "version": sonify.__version__},
        "preset": resolved.as_json(),
        "encoder": resolved.preset.encoder,
        "sample_rate": rendered.sample_rate,
        "channels": int(rendered.audio.shape[1]),
        "subtype": subtype,
        "duration_s": round(timeline.duration_s, 6),
        "frames": rendered.frames,
        "input": timeline.identity,
        "seed": seed,
        "calibration": calibration,
        "peak_dbfs": _finite_or_none(peak_dbfs(rendered.audio)),
        "rms_dbfs": _finite_or_none(rms_dbfs(rendered.audio)),
        "limited_blocks": rendered.limited_blocks,
        "events": rendered.events,
    }
