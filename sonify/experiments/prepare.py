"""Checking one trial before anything is rendered: its preset resolved, its level fixed, its spec hashed.

:func:`prepare` turns a parsed :class:`~sonify.experiments.trials.Trial` into a :class:`Prepared`:

- the preset is resolved with the row's ``set.*`` overrides, then once more with the trial's
  reference level as ``audio.master_gain_db`` (dBFS: ``level_db``, or ``level_spl`` minus the
  headphone calibration's dB SPL at 0 dBFS). The encoder's level law works below that level, so a
  far object stays quieter than a near one; nothing is normalised;
- a level above full scale, below the engine's -80 dBFS floor or above the limiter ceiling is
  refused, the trial named, before any file is written (the hearing-safety ceiling is checked on
  the rendered signal's LAFmax per ear, sonify.experiments.rendering: a far object at a high
  reference level is not refused for a level it never reaches);
- an object trial's angles are mapped to the grid cell they fall in (:func:`target_cell`);
- everything that defines the stimulus (software version, the encoder's package and version,
  trial, resolved preset, level, input file hashes, WAV subtype, ceiling, calibration) is hashed
  into ``spec_sha256``: the key by which a re-run recognises a trial already rendered (with the
  WAV's length and sha256 recorded in its sidecar, sonify.experiments.manifest.done_row).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import sonify
from sonify.errors import ParameterError, SonifyError
from sonify.experiments.levels import Calibration, DEFAULT_CEILING_SPL
from sonify.experiments.trials import Trial
from sonify.files import sha256_file

SUBTYPES = ("FLOAT", "PCM_24")  # WAV sample formats that cannot clip a calibrated stimulus silently
ENGINE_FLOOR_DBFS = -80.0


@dataclass
class Options:
    """How a batch renders: the output folder, the headphone calibration (None: dBFS only), the
    ceiling (LAFmax per ear, dB(A)), the WAV subtype, whether each trial also gets a PNG, whether
    trials already rendered with the same spec are rendered again (``force``), and whether the files
    of trials no longer in the table are removed at the end (``prune``; else they are listed) and
    whether that removal is confirmed (``yes``; else it is asked for, or refused without a terminal)."""

    out_dir: Path
    calibration: Calibration | None = None
    ceiling_spl: float = DEFAULT_CEILING_SPL
    subtype: str = "FLOAT"
    png: bool = False
    force: bool = False
    prune: bool = False
    yes: bool = False


@dataclass
class Prepared:
    """A trial checked against its preset: everything rendering needs, and the spec hash.

    ``reference_dbfs`` is the engine's reference level (dBFS, peak of a 0 dB voice); ``inputs``
    maps each input-file column to its sha256; ``cell`` is (row, col) for object trials."""

    trial: Trial
    resolved: Any
    reference_dbfs: float
    spec_sha256: str
    inputs: dict[str, str] = field(default_factory=dict)
    cell: tuple[int, int] | None = None
    stimulus_sha256: str = ""

    @property
    def stem(self) -> str:
        """The output files' name without suffix: the trial id."""
        return self.trial.trial_id


_PRESET_CACHE: dict[tuple, Any] = {}


def _stamp(name: str) -> tuple:
    """What identifies a preset's content for the caches: its file (a path given, or the shipped
    file of that name) with its size and modification time, so an edited file is read again."""
    import os

    from sonify.presets import path as shipped

    f = name if os.path.isfile(name) else shipped(name)
    try:
        st = os.stat(f) if f is not None else None
    except OSError:
        st = None
    return (name, None if st is None else (os.path.abspath(f), st.st_size, st.st_mtime_ns))


def _load_preset(name: str):
    from sonify.preset import load_preset

    key = _stamp(name)
    if key not in _PRESET_CACHE:
        _PRESET_CACHE[key] = load_preset(name)
    return _PRESET_CACHE[key]


_RESOLVED_CACHE: dict[tuple, Any] = {}


def _resolve(trial: Trial, extra: Sequence[str]):
    """The resolved preset, cached per (preset file as it is now, overrides): a battery resolves
    each once (the encoder registry reads the installed entry points, ~7 ms a time); an edited
    preset file is read again."""
    from sonify.pipeline import resolve

    key = (_stamp(trial.preset), tuple(trial.overrides), tuple(extra))
    if key not in _RESOLVED_CACHE:
        try:
            pre = _load_preset(trial.preset).with_overrides(list(trial.overrides) + list(extra))
            _RESOLVED_CACHE[key] = resolve(pre)
        except SonifyError as e:
            raise type(e)(f"{trial.where()}: {e}") from None
    return _RESOLVED_CACHE[key]


_PACKAGES: dict[str, dict[str, str]] = {}


def encoder_packages(name: str) -> dict[str, str]:
    """``{encoder: "distribution version"}`` of the installed package providing encoder ``name``
    (its entry point's distribution, read by importlib.metadata), cached per process (~40 ms a
    read): hashed into the spec so upgrading a plug-in re-renders its stimuli."""
    from sonify.encoders import registry

    if name not in _PACKAGES:
        o = registry.origin(name)
        _PACKAGES[name] = {name: o.label()}
    return _PACKAGES[name]


def _reference_dbfs(trial: Trial, base, opts: Options) -> float:
    """The trial's reference level in dBFS, checked against full scale, the engine floor and the
    limiter ceiling."""
    where = trial.where()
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
    if ref < ENGINE_FLOOR_DBFS:
        raise ParameterError(f"{where}: level_spl = {trial.level_spl:g} dB SPL needs {ref:.1f} dBFS with this "
                             f"calibration ({cal.effective:g} dB SPL at 0 dBFS): below the engine's -80 dBFS floor")
    if ref > base.audio.ceiling_dbfs:
        raise ParameterError(f"{where}: reference level {ref:.1f} dBFS is above the limiter ceiling "
                             f"audio.ceiling_dbfs = {base.audio.ceiling_dbfs:g} dBFS: the nearest voice would be "
                             "limited (not normalised silently); lower the level or raise set.audio.ceiling_dbfs")
    return ref


def prepare(trial: Trial, opts: Options) -> Prepared:
    """Resolve the preset, fix the level, check the stimulus fits the view and the ceiling."""
    base = _resolve(trial, [])
    ref = _reference_dbfs(trial, base, opts)
    cal = opts.calibration
    resolved = _resolve(trial, [f"audio.master_gain_db={ref!r}"])
    cell = target_cell(trial, resolved) if trial.kind == "object" else None
    inputs = {k: sha256_file(getattr(trial, k)) for k in ("scene", "grid", "left", "right", "calib")
              if getattr(trial, k)}
    spec = {"software": sonify.__version__, "encoder_packages": encoder_packages(resolved.preset.encoder),
            "trial": trial.spec(), "preset": resolved.as_json(),
            "reference_dbfs": ref, "inputs": inputs, "subtype": opts.subtype, "ceiling_spl": opts.ceiling_spl,
            "calibration": None if cal is None else {"left": cal.left, "right": cal.right}}
    digest = hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()
    return Prepared(trial=trial, resolved=resolved, reference_dbfs=ref, spec_sha256=digest, inputs=inputs, cell=cell,
                    stimulus_sha256=stimulus_digest(spec))


#: Trial fields that name or label a row but do not change its sound: left out of the stimulus hash.
#: (``seed`` is recorded in each sidecar, but no stimulus reads it: nothing rendered is random.)
ROW_ONLY = ("trial_id", "meta", "expect_silence", "seed")


def stimulus_digest(spec: dict[str, Any]) -> str:
    """The sha256 of what makes the sound: the trial's spec without :data:`ROW_ONLY`. Rows (of one
    table or of several participants' tables) with the same digest get byte-identical WAVs, so a
    batch renders each digest once (sonify.experiments.batch). ``expect_silence`` is left out
    because it changes whether a row is refused, not what plays; each row is checked on its own."""
    trial = {k: v for k, v in spec["trial"].items() if k not in ROW_ONLY}
    return hashlib.sha256(json.dumps({**spec, "trial": trial}, sort_keys=True, default=str).encode()).hexdigest()


def view_tangents(camera) -> tuple[float, float]:
    """tan(half the horizontal field of view), tan(half the vertical one): the view's half-width
    and half-height on an image plane one metre in front of the camera."""
    return math.tan(math.radians(camera.hfov_deg) / 2), math.tan(math.radians(camera.vfov_deg) / 2)


def target_cell(trial: Trial, resolved) -> tuple[int, int]:
    """(row, col) of the preset's grid that the object's centre ray falls in; outside the view is an error.

    Angles are relative to the optical axis (azimuth negative = left, elevation positive = up);
    the edges of the view belong to the outer cells, and a ray on a boundary between cells to the
    cell right of / below it."""
    cam, g = resolved.camera, resolved.grid
    th, tv = view_tangents(cam)
    xn = math.tan(math.radians(trial.azimuth_deg))
    yn = -math.tan(math.radians(trial.elevation_deg))
    if abs(xn) > th * (1 + 1e-9) or abs(yn) > tv * (1 + 1e-9):
        raise ParameterError(f"{trial.where()}: azimuth_deg = {trial.azimuth_deg:g}, elevation_deg = "
                             f"{trial.elevation_deg:g} is outside the view of preset {trial.preset} "
                             f"({cam.hfov_deg:g} x {cam.vfov_deg:g} deg)")
    col = min(g.cols - 1, max(0, int(math.floor((xn / th + 1) / 2 * g.cols))))
    row = min(g.rows - 1, max(0, int(math.floor((yn / tv + 1) / 2 * g.rows))))
    return row, col
