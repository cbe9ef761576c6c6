"""Rendering one trial: its timeline through a pre-rolled engine, ramps, the checks, WAV + sidecar.

1. The engine is pre-rolled with the first frame's voices for its own glide (``audio.ramp_ms``)
   plus ``PREROLL_MARGIN_S`` (s) (so the stimulus starts mid-stream, as the walker hears it, not with the
   engine's own fade-in); the cue stream then goes through the same offline renderer and belt
   renderer as ``sonify render`` (sonify.render.offline);
2. with a headphone calibration the louder channel is trimmed to the quieter one; then a
   raised-cosine onset and offset of ``ramp_ms``;
3. calibrated, LZFmax and LAFmax (dB SPL, per ear and binaural: sonify.experiments.levels) are
   measured on the signal as it goes to the headphone, and a stimulus whose LAFmax in either ear
   exceeds the ceiling (dB(A)) refused; the sidecar states the level law (reference, distance law);
4. the WAV (FLOAT or PCM_24), its sidecar, the belt files and the PNG (when there are any) are
   one output set (:func:`publish_trial`): written under temporaries, then renamed into place
   together, so a full disk or a signal leaves the trial whole or absent. The sidecar records
   ``spec_sha256`` (sonify.experiments.prepare) and the length and sha256 of the WAV and of each
   side file (sonify.experiments.manifest.seal), which a re-run checks before calling a trial
   unchanged.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from sonify.errors import ParameterError
from sonify.experiments.levels import LEVEL_DEFINITION, level_law, loudest_lafmax
from sonify.experiments.manifest import manifest_row, seal
from sonify.experiments.methods import tones
from sonify.experiments.onsets import delayed_raised_cosine, stimulus_ear_delays
from sonify.experiments.pictures import write_trial_png
from sonify.experiments.placement import place
from sonify.experiments.prepare import Options, Prepared
from sonify.experiments.scenes import timeline_for

PREROLL_MARGIN_S = 0.02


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
    sonify.render.offline.render_offline). Returns (rendered, belt schedule, kept snapshots)."""
    from sonify.cues import Cues
    from sonify.render.offline import offline_block, render_with
    from sonify.audio.engine import AudioEngine
    from sonify.experiments.placement import first_cues

    r = prep.resolved
    sr = r.audio.sample_rate
    engine = AudioEngine(r.audio, block=offline_block(sr, timeline.fps))
    first = first_cues(r, timeline)
    if first is not None:
        engine.set_cues(Cues(first.t, first.bank, None, ()))  # voices only: events sound in the stimulus
        left = int(math.ceil((r.audio.ramp_ms * 1e-3 + PREROLL_MARGIN_S) * sr))
        scratch = np.zeros((engine.block, 2), np.float32)
        while left > 0:
            n = min(engine.block, left)
            engine.render(n, out=scratch[:n])
            left -= n
    engine.limited_blocks = 0
    return render_with(engine, timeline, r, snapshots)


@dataclasses.dataclass
class Stimulus:
    """One stimulus rendered in memory (nothing written): the trial it was rendered for (with the
    placed preset), its timeline, the engine's output with the final ``audio`` (float32, after the
    calibration trims and the ramps), the belt schedule, the kept snapshots, the placement, the
    far ear's onset delays (samples, or None) and the calibrated levels (or None)."""

    prep: Prepared
    timeline: Any
    rendered: Any
    schedule: Any
    kept: list
    placed: dict[str, Any]
    delays: Any
    spl: dict[str, Any] | None


def render_stimulus(prep: Prepared, opts: Options, snapshots: int | None = None) -> Stimulus:
    """Steps 1-3 above, in memory: what ``stimuli`` would write for ``prep``, and what
    :func:`refusal` judges (``trials check`` calls this too, so it predicts the same refusals)."""
    from sonify.experiments.levels import level_report

    t, cal = prep.trial, opts.calibration
    timeline = timeline_for(prep)
    resolved, placed = place(prep, timeline)  # object trials: at the requested azimuth exactly
    prep = dataclasses.replace(prep, resolved=resolved)
    rendered, schedule, kept = _render_audio(prep, timeline, (2 if opts.png else 0) if snapshots is None else snapshots)
    sr = rendered.sample_rate
    audio = rendered.audio.astype(np.float64)
    if cal is not None:
        audio *= 10 ** (np.array(cal.channel_trim_db) / 20)
    n_ramp, delays = int(round(t.ramp_ms * 1e-3 * sr)), stimulus_ear_delays(resolved, timeline)
    env = raised_cosine(len(audio), n_ramp)
    if env is not None and delays is not None:  # itd_ild: the far ear's onset is late (onsets.py)
        audio *= delayed_raised_cosine(len(audio), n_ramp, delays)
    elif env is not None:
        audio *= env[:, None]
    audio = audio.astype(np.float32)
    spl = None if cal is None else level_report(audio, sr, cal)
    return Stimulus(prep, timeline, dataclasses.replace(rendered, audio=audio), schedule, kept, placed, delays, spl)


def refusal(prep: Prepared, stim: Stimulus, opts: Options) -> str | None:
    """Why ``stimuli`` refuses row ``prep`` whose sound is ``stim`` (one line naming the row), or
    None: its LAFmax over the ceiling in either ear (dB(A), to 0.01 dB as measured), or digital
    silence with no motor moving (beyond the preset's range, under the engine's floor, hidden by a
    modifier) unless the row says ``expect_silence``. The one judge of both ``stimuli`` and
    ``trials check``."""
    t = prep.trial
    if stim.spl is not None:
        loud, ear = loudest_lafmax(stim.spl)
        if loud > opts.ceiling_spl + 1e-9:
            return (f"{t.where()}: the rendered stimulus reaches LAFmax {loud:.2f} dB(A) in the {ear} ear, "
                    f"over the ceiling {opts.ceiling_spl:.2f} dB(A); refused, nothing written")
    schedule = stim.schedule
    felt = schedule.motors > 0 and any(d > 0 for _, _, d in schedule.rows())   # a belt pattern is felt
    if not t.expect_silence and not felt and not np.any(stim.rendered.audio):
        return (f"{t.where()}: the stimulus renders as digital silence (nothing of it lies within the "
                "preset's range, e.g. beyond its max_distance_m); set expect_silence = true in the "
                "table if silence is intended")
    return None


def render_trial(prep: Prepared, opts: Options) -> dict[str, Any]:
    """Render, check and write one trial; returns its manifest row. Raises SonifyError (one line)."""
    return write_trial(prep, render_stimulus(prep, opts), opts)


def render_group(preps: list[Prepared], opts_of: list[Options]) -> list[tuple[dict[str, Any] | None, str | None]]:
    """Rows that share one ``stimulus_sha256`` (sonify.experiments.prepare.stimulus_digest):
    rendered once, for the first, then judged and written for each row into its own folder
    (``opts_of[k].out_dir``). Returns (manifest row, None) or (None, the refusal) per row."""
    from sonify.errors import SonifyError

    stim = render_stimulus(preps[0], opts_of[0], snapshots=2 if any(o.png for o in opts_of) else 0)
    out = []
    for prep, opts in zip(preps, opts_of):
        try:
            out.append((write_trial(prep, stim, opts), None))
        except SonifyError as e:
            out.append((None, str(e)))
    return out


def write_trial(prep: Prepared, stim: Stimulus, opts: Options) -> dict[str, Any]:
    """Step 4 for row ``prep`` with the sound ``stim`` (rendered for it or for a row with the
    same stimulus digest): refused (ParameterError) or written; returns its manifest row."""
    from sonify.render.sidecar import make_sidecar
    from sonify.audio.wav import rms_dbfs

    why = refusal(prep, stim, opts)
    if why is not None:
        raise ParameterError(why)
    prep = dataclasses.replace(prep, resolved=stim.prep.resolved)
    t, r, cal, timeline, delays, spl = prep.trial, prep.resolved, opts.calibration, stim.timeline, stim.delays, stim.spl
    final, audio, sr = stim.rendered, stim.rendered.audio, stim.rendered.sample_rate
    side = make_sidecar(r, timeline, final, seed=t.seed, subtype=opts.subtype,
                        calibration=None if cal is None else cal.as_json())
    side.update({
        "trial": {"trial_id": t.trial_id, "kind": t.kind, "meta": dict(t.meta)}, **stim.placed,
        "spec_sha256": prep.spec_sha256, "stimulus_sha256": prep.stimulus_sha256,
        "reference_dbfs": prep.reference_dbfs,
        "reference_spl": None if cal is None else round(prep.reference_dbfs + cal.effective, 3),
        "ramp_ms": t.ramp_ms, "ramp": "raised-cosine onset and offset",
        "onset_delay_us": None if delays is None else {"left": round(delays[0] / sr * 1e6, 2),
                                                       "right": round(delays[1] / sr * 1e6, 2)},
        "ceiling_spl": opts.ceiling_spl if cal is not None else None,
        "levels": spl, "level_definition": LEVEL_DEFINITION if spl else None,
        "level_law": level_law(r, t.distance_m, prep.reference_dbfs, cal),
        "left_rms_dbfs": _round(rms_dbfs(audio[:, 0])), "right_rms_dbfs": _round(rms_dbfs(audio[:, 1])),
        "tones": tones(r, timeline, prep.reference_dbfs),
    })
    return publish_trial(prep, opts, audio, sr, side, stim.schedule, stim.kept)


def publish_trial(prep: Prepared, opts: Options, audio: np.ndarray, sr: int, side: dict[str, Any], schedule,
                kept: list) -> dict[str, Any]:
    """Publish one trial's files as one set (sonify.files.OutputSet): ``ID.wav`` and its sidecar,
    the belt's ``ID.belt.csv/.wav/.json`` when its preset drives motors, ``ID.png`` with --png.
    All are written under temporaries, the sidecar last with the length and sha256 of each
    (sonify.experiments.manifest.seal), then renamed into place together: a full disk or a signal
    leaves the trial whole (as before) or absent, never a part of it. Returns the manifest row."""
    from sonify.audio.wav import jsonable
    from sonify.files import OutputSet, sidecar_path

    out = opts.out_dir
    outs = OutputSet()
    wav = outs.output(out / f"{prep.stem}.wav", f"the stimulus of {prep.trial.where()}")
    side_path = outs.output(sidecar_path(wav), f"the sidecar of {wav.name}")
    extra: dict[str, str] = {}
    belt = None
    if schedule.motors > 0:
        belt = (outs.output(out / f"{prep.stem}.belt.csv", f"the belt schedule of {wav.name}"),
                outs.output(out / f"{prep.stem}.belt.wav", f"the belt WAV of {wav.name}"),
                outs.output(out / f"{prep.stem}.belt.json", f"the belt JSON of {wav.name}"))
        extra.update(belt_csv=belt[0].name, belt_wav=belt[1].name, belt_json=belt[2].name)
    png = outs.output(out / f"{prep.stem}.png", f"the picture of {wav.name}") if opts.png else None
    if png is not None:
        extra["png"] = png.name
    side["outputs"] = extra
    with outs:
        write_wav_file(outs.temp(wav), audio, sr, opts.subtype)
        if belt is not None:
            write_belt(prep, schedule, side, belt, outs)
        if png is not None:
            write_trial_png(prep, kept, outs.temp(png))
        seal(wav, side, {p.name: outs.temp(p) for p in outs.outputs if p != side_path})
        outs.write_json(side_path, side, default=jsonable)
    return manifest_row(prep, wav, side)


def write_wav_file(path: Path, audio: np.ndarray, sr: int, subtype: str) -> None:
    """The stimulus WAV itself, into ``path`` as given (the trial's temporary): made in memory and
    written in one go, the same bytes as libsndfile writes to a file but without its fsync on
    close (3-4 ms a stimulus here; the output set renames the files into place whole anyway)."""
    import io

    from sonify.audio.wav import write_samples

    buf = io.BytesIO()
    buf.name = str(path)  # what a refusal names
    write_samples(buf, audio, sr, subtype)
    path.write_bytes(buf.getbuffer())


def _round(x: float) -> float | None:
    return round(x, 3) if math.isfinite(x) else None


def write_belt(prep: Prepared, schedule, side: dict[str, Any], paths, outs) -> None:
    """A preset whose encoder drives belt motors also gets ``ID.belt.csv`` (the schedule,
    ``t_s,motor,duty``) and ``ID.belt.wav`` (one channel per motor, PWM or carrier from ``[belt]``)
    with ``ID.belt.json`` (the schedule as JSON, the WAV's format and the trial); ``paths`` are
    those three finals of the trial's output set ``outs``, written into its temporaries."""
    t = prep.trial
    csv_path, wav_path, json_path = paths
    meta = {"audio_wav": f"{prep.stem}.wav", "trial_id": t.trial_id, "spec_sha256": prep.spec_sha256,
            "preset": side["preset"], "input": side["input"], "events": side["events"]}
    outs.write_text(csv_path, schedule.csv_text())
    schedule.write_wav_files(outs.temp(wav_path), outs.temp(json_path), sidecar=meta, name=wav_path.name)


def predict_refusals(preps: list[Prepared], opts: Options) -> list[str]:
    """The refusals ``stimuli`` would make of these rows (ceiling, silence), one line each, in row
    order: each distinct stimulus rendered once in memory and judged by :func:`refusal` for every
    row that plays it. Nothing is written (``sonify trials check``)."""
    groups: dict[str, list[Prepared]] = {}
    for p in preps:
        groups.setdefault(p.stimulus_sha256, []).append(p)
    lines = []
    for group in groups.values():
        stim = render_stimulus(group[0], opts, snapshots=0)
        lines += [(p.trial.row, why) for p in group if (why := refusal(p, stim, opts)) is not None]
    return [why for _, why in sorted(lines, key=lambda x: x[0])]
