"""``sonify stimuli``: a trial table in, one calibrated WAV + JSON sidecar per trial out.

For each trial (see :mod:`sonify.experiments.trials` for the table):

1. the preset is resolved with the row's ``set.*`` overrides and its level (``level_db``, or
   ``level_spl`` through the headphone calibration, :mod:`sonify.experiments.levels`) as the engine's reference
   level ``audio.master_gain_db``: the encoder's level law works below it, so a far object stays
   quieter than a near one. Nothing is normalised: a level that the limiter would have to catch,
   or a stimulus louder than the SPL ceiling, is refused with the trial named;
2. the stimulus becomes a timeline of DepthGrids (an object placed in an empty scene in front of
   the preset's camera so that it lands in the intended cell, a scene, a grid file or a stereo
   pair) and goes through the same encoder and AudioEngine as the walker's (sonify.pipeline);
3. the engine is pre-rolled with the first frame's voices (so the stimulus starts mid-stream, as
   the walker hears it, not with the engine's own fade-in) and the result gets a raised-cosine
   onset and offset of ``ramp_ms``;
4. the WAV (FLOAT or PCM_24) and its sidecar appear together, atomically; the sidecar records the
   hash of everything that defines the stimulus (``spec_sha256``). A re-run skips every trial whose
   sidecar carries the same hash and whose files are all there, so an interrupted batch resumes
   and a finished one renders nothing. ``manifest.csv`` is rebuilt at the end of every run.

Rendering is deterministic: the same table (and inputs, preset, calibration) gives byte-identical
files, with any number of ``--jobs``.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import io
import json
import math
import sys
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

import sonify
from sonify.errors import InputError, ParameterError, SonifyError
from sonify.files import atomic_paths, sha256_file, sidecar_path
from sonify.experiments.levels import Calibration, DEFAULT_CEILING_SPL, loudest_spl, spl_report
from sonify.experiments.trials import Trial, parse_table

MANIFEST = "manifest.csv"
SUBTYPES = ("FLOAT", "PCM_24")
PREROLL_MARGIN_S = 0.02
BATTERY_DIR = "batteries"
MANIFEST_COLUMNS = (
    "trial_id", "row", "file", "sha256", "duration_s", "sample_rate", "peak_dbfs", "rms_dbfs",
    "left_rms_dbfs", "right_rms_dbfs", "spl_max_db", "reference_dbfs", "ramp_ms", "limited_blocks",
    "kind", "preset", "encoder", "azimuth_deg", "elevation_deg", "distance_m", "cell_row", "cell_col",
    "belt_pattern", "input", "seed", "overrides", "belt_csv", "belt_wav", "png", "spec_sha256", "meta",
    "parameters",
)


@dataclass
class Options:
    out_dir: Path
    calibration: Calibration | None = None
    ceiling_spl: float = DEFAULT_CEILING_SPL
    subtype: str = "FLOAT"
    png: bool = False
    force: bool = False


@dataclass
class Prepared:
    """A trial checked against its preset: everything rendering needs, and the spec hash."""

    trial: Trial
    resolved: Any
    reference_dbfs: float
    spec_sha256: str
    inputs: dict[str, str] = field(default_factory=dict)
    cell: tuple[int, int] | None = None

    @property
    def stem(self) -> str:
        return self.trial.trial_id



# --- preparing (checking) trials ---------------------------------------------------------------------

_PRESET_CACHE: dict[str, Any] = {}


def _load_preset(name: str):
    from sonify.preset import load_preset

    if name not in _PRESET_CACHE:
        _PRESET_CACHE[name] = load_preset(name)
    return _PRESET_CACHE[name]


_RESOLVED_CACHE: dict[tuple, Any] = {}


def _resolve(trial: Trial, extra: Sequence[str]):
    """The resolved preset, cached per (preset, overrides): a battery resolves each once (the
    encoder registry reads the installed entry points, ~7 ms a time)."""
    from sonify.pipeline import resolve

    key = (trial.preset, tuple(trial.overrides), tuple(extra))
    if key not in _RESOLVED_CACHE:
        try:
            pre = _load_preset(trial.preset).with_overrides(list(trial.overrides) + list(extra))
            _RESOLVED_CACHE[key] = resolve(pre)
        except SonifyError as e:
            raise type(e)(f"{trial.where()}: {e}") from None
    return _RESOLVED_CACHE[key]


def prepare(trial: Trial, opts: Options) -> Prepared:
    """Resolve the preset, fix the level, check the stimulus fits the view and the ceiling."""
    where = trial.where()
    base = _resolve(trial, [])
    cal = opts.calibration
    if trial.level_spl is not None:
        if cal is None:
            raise ParameterError(f"{where}: level_spl = {trial.level_spl:g} needs a headphone calibration "
                                 "(--calibration CAL.json)")
        ref = trial.level_spl - cal.effective
    elif trial.level_db is not None:
        ref = trial.level_db
    else:
        ref = base.audio.master_gain_db
    ref = round(ref, 6)
    if ref > 0:
        raise ParameterError(f"{where}: level_spl = {trial.level_spl:g} dB SPL needs {ref:+.1f} dBFS with this "
                             f"calibration ({cal.effective:g} dB SPL at 0 dBFS): above full scale")
    if ref < -80:
        raise ParameterError(f"{where}: level_spl = {trial.level_spl:g} dB SPL needs {ref:.1f} dBFS with this "
                             f"calibration ({cal.effective:g} dB SPL at 0 dBFS): below the engine's -80 dBFS floor")
    if ref > base.audio.ceiling_dbfs:
        raise ParameterError(f"{where}: reference level {ref:.1f} dBFS is above the limiter ceiling "
                             f"audio.ceiling_dbfs = {base.audio.ceiling_dbfs:g} dBFS: the nearest voice would be "
                             "limited (not normalised silently); lower the level or raise set.audio.ceiling_dbfs")
    if cal is not None and ref + cal.effective > opts.ceiling_spl + 1e-9:
        raise ParameterError(f"{where}: level {ref + cal.effective:.1f} dB SPL exceeds the ceiling "
                             f"{opts.ceiling_spl:g} dB SPL (ITU-T H.870 80 dB(A) for 40 h/week); refused")
    resolved = _resolve(trial, [f"audio.master_gain_db={ref!r}"])
    cell = None
    if trial.kind == "object":
        cell = target_cell(trial, resolved)
    inputs = {k: sha256_file(getattr(trial, k)) for k in ("scene", "grid", "left", "right", "calib")
              if getattr(trial, k)}
    spec = {"software": sonify.__version__, "trial": trial.spec(), "preset": resolved.as_json(),
            "reference_dbfs": ref, "inputs": inputs, "subtype": opts.subtype, "ceiling_spl": opts.ceiling_spl,
            "calibration": None if cal is None else {"left": cal.left, "right": cal.right}}
    digest = hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()
    return Prepared(trial=trial, resolved=resolved, reference_dbfs=ref, spec_sha256=digest, inputs=inputs, cell=cell)


# --- stimuli as scenes -----------------------------------------------------------------------------------

def _view_tangents(camera) -> tuple[float, float]:
    return math.tan(math.radians(camera.hfov_deg) / 2), math.tan(math.radians(camera.vfov_deg) / 2)


def target_cell(trial: Trial, resolved) -> tuple[int, int]:
    """(row, col) of the preset's grid that the object's centre ray falls in; outside the view is an error."""
    cam, g = resolved.camera, resolved.grid
    th, tv = _view_tangents(cam)
    xn = math.tan(math.radians(trial.azimuth_deg))
    yn = -math.tan(math.radians(trial.elevation_deg))
    if abs(xn) > th * (1 + 1e-9) or abs(yn) > tv * (1 + 1e-9):  # the edges belong to the outer cells
        raise ParameterError(f"{trial.where()}: azimuth_deg = {trial.azimuth_deg:g}, elevation_deg = "
                             f"{trial.elevation_deg:g} is outside the view of preset {trial.preset} "
                             f"({cam.hfov_deg:g} x {cam.vfov_deg:g} deg)")
    col = min(g.cols - 1, max(0, int(math.floor((xn / th + 1) / 2 * g.cols))))
    row = min(g.rows - 1, max(0, int(math.floor((yn / tv + 1) / 2 * g.rows))))
    return row, col


def object_scene(trial: Trial, resolved, duration_s: float):
    """An empty scene (no ground) with one thin upright square plate facing the camera, its front
    face at depth ``distance_m`` along the optical axis.

    Without ``size_m`` the plate is half the smaller side of the cell that (azimuth, elevation)
    falls in and sits at that cell's centre: it sounds as exactly that one cell (the cue depends only
    on the cell), even for angles near a cell edge. With ``size_m`` it is centred on the given ray
    and may cover several cells, as a real object of that size would."""
    from sonify.scene import Scene, SceneObject

    cam, g = resolved.camera, resolved.grid
    th, tv = _view_tangents(cam)
    row, col = target_cell(trial, resolved)
    z = trial.distance_m
    xn = math.tan(math.radians(trial.azimuth_deg))
    yn = -math.tan(math.radians(trial.elevation_deg))
    size = trial.size_m
    if size is None:
        size = 0.5 * z * min(2 * th / g.cols, 2 * tv / g.rows)
        xn = ((col + 0.5) / g.cols * 2 - 1) * th
        yn = ((row + 0.5) / g.rows * 2 - 1) * tv
    ax = cam.axes()
    p = np.array([0.0, 0.0, cam.height_m]) + z * (xn * ax[0] + yn * ax[1] + ax[2])
    thick = max(0.001, 0.02 * size)
    # The scene has no ground, so the camera's height only matters to Scene.grid's "points lower
    # than min_height_m above the ground count as ground": when a low elevation meets a long
    # distance, camera and plate are lifted together until the plate is clear of it.
    lift = max(0.0, g.min_height_m + 0.01 - float(p[2] - size / 2))
    cam_used = dataclasses.replace(cam, height_m=cam.height_m + lift) if lift else cam
    plate = SceneObject(kind="box", name=f"stimulus {trial.trial_id}", x_m=float(p[0]), y_m=float(p[1] + thick / 2),
                        width_m=float(size), length_m=float(thick), height_m=float(size),
                        base_m=float(p[2] + lift - size / 2),
                        velocity_mps=(float(trial.lateral_mps), -float(trial.approach_mps)))
    scene = Scene(camera=cam_used, objects=(plate,), ground=False, name=f"trial {trial.trial_id}", duration_s=duration_s)
    identity = {"kind": "object", "azimuth_deg": trial.azimuth_deg, "elevation_deg": trial.elevation_deg,
                "distance_m": trial.distance_m, "size_m": round(size, 6), "approach_mps": trial.approach_mps,
                "lateral_mps": trial.lateral_mps, "cell": [row, col],
                "placed_at": "cell centre" if trial.size_m is None else "the given angles",
                "world_centre_m": [round(float(v), 6) for v in p]}
    return scene, identity


def pattern_scene(trial: Trial, resolved, duration_s: float):
    """A belt training pattern as obstacles: the camera's view in thirds (left, centre, right); every
    third but the free one (none for ``blocked``) is filled by a wall at depth ``distance_m`` that
    reaches from below the view up to 0.15 m under the camera (clear of the head-height band)."""
    from sonify.scene import Scene, SceneObject

    cam = resolved.camera
    th, _ = _view_tangents(cam)
    z = trial.distance_m
    lift = 20.0  # no ground: camera and walls lifted clear of min_height_m (see object_scene)
    cam_used = dataclasses.replace(cam, height_m=cam.height_m + lift)
    base = resolved.grid.min_height_m + 0.01
    top = cam_used.height_m - 0.15
    thirds = {"left": (-th, -th / 3), "centre": (-th / 3, th / 3), "right": (th / 3, th)}
    walls = []
    for name, (lo, hi) in thirds.items():
        if name == trial.belt_pattern:
            continue
        x0, x1 = lo * z * 1.3 if lo == -th else lo * z, hi * z * 1.3 if hi == th else hi * z
        walls.append(SceneObject(kind="box", name=f"block {name}", x_m=(x0 + x1) / 2, y_m=z + 0.05,
                                 width_m=abs(x1 - x0) - 0.01, length_m=0.1, height_m=top - base, base_m=base))
    scene = Scene(camera=cam_used, objects=tuple(walls), ground=False, name=f"trial {trial.trial_id}",
                  duration_s=duration_s)
    return scene, {"kind": "pattern", "belt_pattern": trial.belt_pattern, "distance_m": z}


def timeline_for(prep: Prepared):
    """The trial's timeline of DepthGrids, through sonify.pipeline."""
    from sonify import pipeline

    t, r = prep.trial, prep.resolved
    if t.kind in ("object", "pattern"):
        build = object_scene if t.kind == "object" else pattern_scene
        scene, identity = build(t, r, t.duration_s)
        timeline = pipeline.scene_timeline(scene, r, t.fps, t.duration_s, identity)
        if not any(any(o.velocity_mps) for o in scene.objects):
            # Nothing moves: every frame's grid is the first one's (the same ray cast), so cast once.
            first = next(iter(timeline.grids()))
            times = [float(x) for x in pipeline._frame_times(t.duration_s, t.fps)]
            timeline.grids = lambda: (first.at_time(x) for x in times)
        return timeline
    try:
        if t.kind == "stereo":
            try:
                return pipeline.open_input(t.left, r, fps=t.fps, duration_s=t.duration_s, right=t.right, calib=t.calib)
            except TypeError:
                raise InputError("stereo pairs are not supported by this build yet (the stereo front end, "
                                 "issue 3, routes them through sonify.pipeline.open_input)") from None
        return pipeline.open_input(getattr(t, t.kind), r, fps=t.fps, duration_s=t.duration_s)
    except SonifyError as e:
        raise type(e)(f"{t.where()}: {e}") from None


# --- rendering one trial -----------------------------------------------------------------------------

def raised_cosine(n_total: int, n_ramp: int) -> np.ndarray | None:
    """Onset/offset envelope: 0.5 - 0.5 cos(pi k / n) over the first and last ``n_ramp`` samples."""
    if n_ramp <= 0:
        return None
    n_ramp = min(n_ramp, n_total // 2)
    k = np.arange(n_ramp)
    up = 0.5 - 0.5 * np.cos(np.pi * k / n_ramp)
    env = np.ones(n_total)
    env[:n_ramp] = up
    env[n_total - n_ramp:] = up[::-1]
    return env


def _render_audio(prep: Prepared, timeline, snapshots: int):
    """Pre-rolled engine, the cue stream, the offline renderer and the belt renderer (as in
    sonify.pipeline.render_offline). Returns (rendered, belt schedule, kept snapshots)."""
    from sonify.cues import Cues
    from sonify.pipeline import offline_block, render_with
    from sonify.audio.engine import AudioEngine

    r = prep.resolved
    sr = r.audio.sample_rate
    engine = AudioEngine(r.audio, block=offline_block(sr, timeline.fps))
    first_grid = next(iter(timeline.grids()), None)
    if first_grid is not None:
        first = r.encoder.encode(first_grid, r.new_encoder_state())
        engine.set_cues(Cues(first.t, first.bank, None, ()))  # voices only: events sound in the stimulus
        left = int(math.ceil((r.audio.ramp_ms * 1e-3 + PREROLL_MARGIN_S) * sr))
        scratch = np.zeros((engine.block, 2), np.float32)
        while left > 0:
            n = min(engine.block, left)
            engine.render(n, out=scratch[:n])
            left -= n
    engine.limited_blocks = 0
    return render_with(engine, timeline, r, snapshots)


def render_trial(prep: Prepared, opts: Options) -> dict[str, Any]:
    """Render, check and write one trial; returns its manifest row. Raises SonifyError (one line)."""
    from sonify.pipeline import make_sidecar
    from sonify.audio.wav import rms_dbfs, write_wav

    t, r, cal = prep.trial, prep.resolved, opts.calibration
    timeline = timeline_for(prep)
    rendered, schedule, kept = _render_audio(prep, timeline, 2 if opts.png else 0)
    sr = rendered.sample_rate
    audio = rendered.audio.astype(np.float64)
    if cal is not None:
        audio *= 10 ** (np.array(cal.channel_trim_db) / 20)
    env = raised_cosine(len(audio), int(round(t.ramp_ms * 1e-3 * sr)))
    if env is not None:
        audio *= env[:, None]
    audio = audio.astype(np.float32)
    spl = None
    if cal is not None:
        spl = spl_report(audio, sr, cal)
        loud = loudest_spl(spl)
        if loud > opts.ceiling_spl + 1e-9:
            raise ParameterError(f"{t.where()}: the rendered stimulus reaches {loud:.1f} dB SPL (loudest 125 ms), "
                                 f"over the ceiling {opts.ceiling_spl:g} dB SPL; refused, nothing written")
    final = dataclasses.replace(rendered, audio=audio)
    side = make_sidecar(r, timeline, final, seed=t.seed, subtype=opts.subtype,
                        calibration=None if cal is None else cal.as_json())
    side.update({
        "trial": {"trial_id": t.trial_id, "kind": t.kind, "meta": dict(t.meta)},
        "spec_sha256": prep.spec_sha256,
        "reference_dbfs": prep.reference_dbfs,
        "reference_spl": None if cal is None else round(prep.reference_dbfs + cal.effective, 3),
        "ramp_ms": t.ramp_ms, "ramp": "raised-cosine onset and offset",
        "ceiling_spl": opts.ceiling_spl if cal is not None else None,
        "spl": spl,
        "left_rms_dbfs": _round(rms_dbfs(audio[:, 0])), "right_rms_dbfs": _round(rms_dbfs(audio[:, 1])),
    })
    out = opts.out_dir
    wav = out / f"{prep.stem}.wav"
    extra: dict[str, str] = {}
    if schedule.motors > 0:
        extra.update(write_belt(prep, schedule, side, out))
    if opts.png:
        png = out / f"{prep.stem}.png"
        write_trial_png(prep, kept, png)
        extra["png"] = png.name
    side["outputs"] = extra
    write_wav(wav, audio, sr, subtype=opts.subtype, sidecar=side)
    return manifest_row(prep, wav, side)


def _round(x: float) -> float | None:
    return round(x, 3) if math.isfinite(x) else None


def write_belt(prep: Prepared, schedule, side: dict[str, Any], out: Path) -> dict[str, str]:
    """A preset whose encoder drives belt motors also gets ``ID.belt.csv`` (the schedule,
    ``t_s,motor,duty``) and ``ID.belt.wav`` (one channel per motor, PWM or carrier from ``[belt]``)
    with ``ID.belt.json`` (the schedule as JSON, the WAV's format and the trial)."""
    t = prep.trial
    csv_path, wav_path = out / f"{prep.stem}.belt.csv", out / f"{prep.stem}.belt.wav"
    meta = {"audio_wav": f"{prep.stem}.wav", "trial_id": t.trial_id, "spec_sha256": prep.spec_sha256,
            "preset": side["preset"], "input": side["input"], "events": side["events"]}
    schedule.write_csv(csv_path)
    schedule.write_wav(wav_path, sidecar=meta)
    return {"belt_csv": csv_path.name, "belt_wav": wav_path.name, "belt_json": wav_path.with_suffix(".json").name}


# --- pictures -------------------------------------------------------------------------------------------

def _row_freqs(prep: Prepared, rows: int):
    return prep.resolved.encoder.row_frequencies_hz(rows)


def voice_lines(prep: Prepared, cues, limit: int = 10) -> list[str]:
    """The cue map as text: pitch, side (pan gains) and level of the loudest voices."""
    from sonify.encoders.tonal import nearest_octave_name
    from sonify.audio.engine import pan_gains

    bank = cues.bank
    head = []
    if cues.haptic is not None:
        head.append(f"belt ({cues.haptic.layout}): " + ", ".join(
            f"motor {m} {100 * d:.0f} %" for m, d in enumerate(cues.haptic.duty)))
    if cues.events:
        head.append("events: " + ", ".join(e.name for e in cues.events))
    if not len(bank):
        return head + ["no voices"]
    order = np.argsort(-bank.gain, kind="stable")[:limit]
    gl, gr = pan_gains(prep.resolved.audio, bank.azimuth_deg[order], bank.freq_hz[order])
    lines = []
    for j, i in enumerate(order):
        key = bank.keys[i]
        where = f"cell {key[1]},{key[2]}" if isinstance(key, tuple) and len(key) == 3 else str(key)
        lv = 20 * math.log10(max(bank.gain[i], 1e-9)) + prep.reference_dbfs
        lines.append(f"{where}: {nearest_octave_name(bank.freq_hz[i])} {bank.freq_hz[i]:.1f} Hz, "
                     f"azimuth {bank.azimuth_deg[i]:+.1f} deg (L {abs(gl[j]):.2f} R {abs(gr[j]):.2f}), "
                     f"{lv:.1f} dBFS")
    if len(bank) > limit:
        lines.append(f"... and {len(bank) - limit} more voices")
    return head + lines


def _text_band(lines: Sequence[str], width: int):
    import cv2

    band = np.full((16 * len(lines) + 8, width, 3), 255, np.uint8)
    for i, line in enumerate(lines):
        cv2.putText(band, line, (4, 16 * i + 16), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    return band


def trial_image(prep: Prepared, snapshots: list, title: str | None = None):
    from sonify.render.picture import draw_snapshots

    grid, cues = snapshots[-1]
    img = draw_snapshots(snapshots, _row_freqs(prep, grid.rows),
                         title=title or f"trial {prep.trial.trial_id} - preset {prep.resolved.preset.name}")
    band = _text_band(voice_lines(prep, cues), img.shape[1])
    return np.concatenate([img, band], axis=0)


def write_trial_png(prep: Prepared, snapshots: list, path: Path) -> None:
    from sonify.render.picture import write_png

    if not snapshots:
        snapshots = middle_snapshot(prep)
    write_png(path, trial_image(prep, snapshots))


def middle_snapshot(prep: Prepared) -> list:
    """(grid, cues) at the middle of the trial, without rendering audio."""
    from sonify.pipeline import encode

    tl = timeline_for(prep)
    mid = tl.t0 + tl.duration_s / 2
    last = None
    for grid, c in encode(tl, prep.resolved):
        last = (grid, c)
        if grid.t >= mid - 1e-9:
            break
    return [last] if last else []


def write_sheet(preps: Sequence[Prepared], path: Path, title: str, columns: int = 4) -> None:
    """One contact sheet: a tile per trial (its grid and cue map at the middle, the loudest voices
    as text), ``columns`` tiles a row, in table order."""
    import cv2

    from sonify.render.picture import write_png

    tiles = []
    for p in preps:
        snaps = middle_snapshot(p)
        if not snaps:
            continue
        img = trial_image(p, snaps, title=f"{p.trial.trial_id} (row {p.trial.row})")
        scale = 480 / img.shape[1]
        tiles.append(cv2.resize(img, (480, max(1, int(round(img.shape[0] * scale)))), interpolation=cv2.INTER_AREA))
    if not tiles:
        raise ParameterError(f"{path}: no trials to draw")
    h = max(t.shape[0] for t in tiles)
    tiles = [np.pad(t, ((0, h - t.shape[0] + 6), (3, 3), (0, 0)), constant_values=255) for t in tiles]
    blank = np.full_like(tiles[0], 255)
    while len(tiles) % columns:
        tiles.append(blank)
    rows = [np.concatenate(tiles[i:i + columns], axis=1) for i in range(0, len(tiles), columns)]
    sheet = np.concatenate(rows, axis=0)
    head = _text_band([title], sheet.shape[1])
    write_png(path, np.concatenate([head, sheet], axis=0))


# --- manifest ---------------------------------------------------------------------------------------

def manifest_row(prep: Prepared, wav: Path, side: dict[str, Any]) -> dict[str, Any]:
    t = prep.trial
    spl = side.get("spl")
    outputs = side.get("outputs", {})
    return {
        "trial_id": t.trial_id, "row": t.row, "file": wav.name, "sha256": sha256_file(wav),
        "duration_s": side["duration_s"], "sample_rate": side["sample_rate"], "peak_dbfs": side["peak_dbfs"],
        "rms_dbfs": side["rms_dbfs"], "left_rms_dbfs": side.get("left_rms_dbfs"),
        "right_rms_dbfs": side.get("right_rms_dbfs"),
        "spl_max_db": None if not spl else loudest_spl(spl), "reference_dbfs": prep.reference_dbfs,
        "ramp_ms": t.ramp_ms, "limited_blocks": side["limited_blocks"], "kind": t.kind, "preset": t.preset,
        "encoder": side["encoder"], "azimuth_deg": t.azimuth_deg, "elevation_deg": t.elevation_deg,
        "distance_m": t.distance_m, "cell_row": None if prep.cell is None else prep.cell[0],
        "cell_col": None if prep.cell is None else prep.cell[1], "belt_pattern": t.belt_pattern,
        "input": next((getattr(t, k) for k in ("scene", "grid", "left") if getattr(t, k)), ""),
        "seed": t.seed, "overrides": ";".join(t.overrides), "belt_csv": outputs.get("belt_csv", ""),
        "belt_wav": outputs.get("belt_wav", ""), "png": outputs.get("png", ""), "spec_sha256": prep.spec_sha256,
        "meta": json.dumps(dict(t.meta), sort_keys=True) if t.meta else "",
        "parameters": json.dumps(side["preset"]["parameters"], sort_keys=True, separators=(",", ":")),
    }


def write_manifest(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(MANIFEST_COLUMNS), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in MANIFEST_COLUMNS})
    with atomic_paths(path) as (tmp,):
        tmp.write_text(buf.getvalue(), encoding="utf-8")


def done_row(prep: Prepared, opts: Options) -> dict[str, Any] | None:
    """The manifest row of a trial already rendered with the same spec (all its files present), else None."""
    if opts.force:
        return None
    wav = opts.out_dir / f"{prep.stem}.wav"
    side_path = sidecar_path(wav)
    if not (wav.is_file() and side_path.is_file()):
        return None
    try:
        side = json.loads(side_path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    if side.get("spec_sha256") != prep.spec_sha256:
        return None
    outputs = side.get("outputs", {})
    if opts.png and not outputs.get("png"):
        return None
    if any(not (opts.out_dir / name).is_file() for name in outputs.values()):
        return None
    return manifest_row(prep, wav, side)


LOCK_NAME = ".sonify-stimuli.lock"


@contextlib.contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """One batch at a time per output folder (an advisory flock on ``DIR/.sonify-stimuli.lock``,
    released by the kernel if the process dies): a second run into the same folder is refused."""
    import fcntl

    f = open(out / LOCK_NAME, "a+")
    try:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(f"{out}: another sonify stimuli run is writing to this folder") from None
        yield
    finally:
        f.close()


def clean_stale_temps(out: Path, stems: Sequence[str]) -> int:
    """Remove the temporary files (``.NAME.XXXX.tmp``, sonify.files.atomic_paths) a killed run left
    for this batch's outputs. Called with the folder lock held, so no live writer owns them."""
    prefixes = tuple(f".{s}." for s in stems) + (f".{MANIFEST}.",)
    n = 0
    for p in out.glob(".*.tmp"):
        if p.name.startswith(prefixes):
            p.unlink(missing_ok=True)
            n += 1
    return n


# --- progress ------------------------------------------------------------------------------------------

class Progress:
    """stderr progress. ``bar``: one self-rewriting line of text ``[####----] 3/16``; ``plain``: one
    line per trial (for screen readers and logs); ``none``. No meaning is carried by colour."""

    def __init__(self, mode: str, total: int, stream=None) -> None:
        self.stream = stream or sys.stderr
        if mode == "auto":
            mode = "bar" if getattr(self.stream, "isatty", lambda: False)() else "plain"
        self.mode, self.total, self.done = mode, total, 0
        self.counts = {"rendered": 0, "unchanged": 0, "failed": 0}

    def update(self, trial_id: str, status: str, detail: str = "") -> None:
        self.done += 1
        self.counts[status] = self.counts.get(status, 0) + 1
        if self.mode == "plain":
            self.stream.write(f"[{self.done}/{self.total}] {trial_id}: {status}{': ' + detail if detail else ''}\n")
        elif self.mode == "bar":
            width = 30
            fill = int(width * self.done / max(1, self.total))
            c = self.counts
            self.stream.write(f"\r[{'#' * fill}{'-' * (width - fill)}] {self.done}/{self.total} trials, "
                              f"{c['rendered']} rendered, {c['unchanged']} unchanged, {c['failed']} failed")
            if self.done == self.total:
                self.stream.write("\n")
        self.stream.flush()


# --- the batch ------------------------------------------------------------------------------------------

_JOBS: list[Prepared] = []
_OPTS: Options | None = None


def _run_one(i: int) -> tuple[int, dict[str, Any] | None, str | None, float]:
    t0 = time.perf_counter()
    try:
        return i, render_trial(_JOBS[i], _OPTS), None, time.perf_counter() - t0
    except SonifyError as e:
        return i, None, str(e), time.perf_counter() - t0


@dataclass
class BatchResult:
    total: int
    rendered: int
    unchanged: int
    failures: list[str]
    rows: list[dict[str, Any]]
    seconds: float
    manifest: Path


def load_trials(table: str | Path | None, battery: str | None, limit: int | None) -> tuple[list[Trial], str]:
    if battery:
        text, name = battery_table(battery)
        trials = parse_table(Path(name), text=text, name=name)
    else:
        trials = parse_table(table)
        name = str(table)
    if limit is not None:
        if limit < 1:
            raise ParameterError(f"--limit {limit} is not allowed: must be >= 1")
        trials = trials[:limit]
    return trials, name


def run_batch(trials: Sequence[Trial], opts: Options, *, jobs: int = 1, progress: str = "auto",
              sheet: Path | None = None, title: str = "", stream=None) -> BatchResult:
    """Check every trial first (nothing is written if any row is bad), then render what is missing
    or changed, with ``jobs`` processes; write the manifest (and the sheet) at the end."""
    if not 1 <= jobs <= 64:
        raise ParameterError(f"--jobs {jobs} is not allowed: must be within 1..64")
    if opts.subtype not in SUBTYPES:
        raise ParameterError(f"--subtype {opts.subtype} is not allowed for stimuli: {', '.join(SUBTYPES)} "
                             "(PCM_16 clips silently)")
    start = time.perf_counter()
    preps = [prepare(t, opts) for t in trials]
    out = opts.out_dir
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    with folder_lock(out):
        return _run_locked(preps, opts, jobs, progress, sheet, title, stream, start)


def _run_locked(preps, opts, jobs, progress, sheet, title, stream, start) -> BatchResult:
    global _JOBS, _OPTS
    out = opts.out_dir
    clean_stale_temps(out, [p.stem for p in preps])
    rows: dict[int, dict[str, Any]] = {}
    bar = Progress(progress, len(preps), stream)
    todo = []
    for i, p in enumerate(preps):
        row = done_row(p, opts)
        if row is None:
            todo.append(i)
        else:
            rows[i] = row
            bar.update(p.trial.trial_id, "unchanged")
    failures: list[str] = []
    _JOBS, _OPTS = list(preps), opts

    def record(i, row, err, secs):
        if err is None:
            rows[i] = row
            bar.update(preps[i].trial.trial_id, "rendered", f"{secs:.2f} s, peak {_fmt(row['peak_dbfs'])} dBFS")
        else:
            failures.append(err)
            bar.update(preps[i].trial.trial_id, "failed", err)

    if jobs == 1 or len(todo) <= 1:
        for i in todo:
            record(*_run_one(i))
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        ctx = mp.get_context("fork")
        with ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=ctx) as pool:
            futures = [pool.submit(_run_one, i) for i in todo]
            for f in as_completed(futures):
                record(*f.result())
    ordered = [rows[i] for i in sorted(rows)]
    manifest = out / MANIFEST
    write_manifest(manifest, ordered)
    if sheet is not None and ordered:
        done = {r["trial_id"] for r in ordered}
        write_sheet([p for p in preps if p.trial.trial_id in done], sheet, title or f"{len(ordered)} stimuli")
    return BatchResult(total=len(preps), rendered=len(todo) - len(failures), unchanged=len(preps) - len(todo),
                       failures=failures, rows=ordered, seconds=time.perf_counter() - start, manifest=manifest)


def _fmt(x) -> str:
    return "-inf" if x is None else f"{x:.1f}"


# --- batteries ------------------------------------------------------------------------------------------

def _battery_root():
    return resources.files("sonify") / "data" / BATTERY_DIR


def battery_index() -> dict[str, dict[str, Any]]:
    from sonify.params import tomllib

    return tomllib.loads((_battery_root() / "index.toml").read_text(encoding="utf-8"))["battery"]


def battery_names() -> list[str]:
    return sorted(battery_index())


def battery_table(name: str) -> tuple[str, str]:
    """(CSV text, a name for messages) of a shipped battery."""
    index = battery_index()
    if name not in index:
        raise ParameterError(f"unknown battery {name!r}; shipped batteries: {', '.join(sorted(index))} "
                             "(--battery list describes them)")
    info = index[name]
    needs = info.get("needs_module")
    if needs:
        import importlib.util

        if importlib.util.find_spec(needs) is None:
            raise ParameterError(f"battery {name} needs {info.get('needs_text', needs)}, which this build does "
                                 "not have yet")
    text = (_battery_root() / info["file"]).read_text(encoding="utf-8")
    return text, f"battery {name}"


def describe_batteries() -> list[str]:
    lines = []
    for name, info in sorted(battery_index().items()):
        text = (_battery_root() / info["file"]).read_text(encoding="utf-8")
        n = max(0, len([ln for ln in text.splitlines() if ln.strip()]) - 1)
        lines.append(f"{name}: {n} trials; {info['description']}")
    return lines
