"""What several commands share: the one-line-error parser, the stereo and render options, turning
INPUT or --left/--right into an input, output path checks, and writing and reporting a render.

Output text is plain, one fact per line, for screen readers. Heavy imports stay inside the
functions so that ``sonify --help`` and argument errors answer at once.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sonify.errors import SonifyError

#: Exit status of every error a user can cause (a bad file, a bad value, a missing device).
EXIT_USER_ERROR = 2


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (argparse's own prints the usage block too)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see {self.prog} --help)\n")
        raise SystemExit(EXIT_USER_ERROR)

    def _check_value(self, action, value) -> None:  # argparse's hook for choices (commands too)
        """A value outside ``choices`` (a misspelt command, action or format) names the nearest one."""
        if action.choices is not None and value not in action.choices:
            from sonify.errors import did_you_mean

            raise argparse.ArgumentError(action, f"invalid choice: {value!r}{did_you_mean(value, action.choices)}; "
                                                 f"choose from {', '.join(map(str, action.choices))}")
        super()._check_value(action, value)


def add_stereo_options(p: argparse.ArgumentParser) -> None:
    """--left/--right (one stereo pair instead of INPUT) and --calib."""
    p.add_argument("--left", default=None, metavar="IMAGE", help="left image of one stereo pair (with --right)")
    p.add_argument("--right", default=None, metavar="IMAGE", help="right image of one stereo pair (with --left)")
    p.add_argument("--calib", default=None, metavar="CALIB.json", help="stereo calibration for stereo inputs")


def budget_ms(text: str) -> float:
    """--encoder-budget-ms: a positive, finite number of milliseconds (argparse type)."""
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (v > 0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"--encoder-budget-ms {text!r}: must be a number of milliseconds > 0")
    return v


def add_budget_option(p: argparse.ArgumentParser) -> None:
    """--encoder-budget-ms: the most one encode() may take offline (sonify.guard)."""
    from sonify.guard import DEFAULT_BUDGET_MS

    p.add_argument("--encoder-budget-ms", type=budget_ms, default=DEFAULT_BUDGET_MS, metavar="MS",
                   help=f"stop when the encoder takes longer than this for one frame, ms (default {DEFAULT_BUDGET_MS:g})")


FUSION_HELP = {
    "depth": "a depth camera's frames beside the stereo input, fused into each grid: a directory of <stem>.png "
             "(16-bit, millimetres, 0 = no reading) or <stem>.npy (float32, metres) registered to the left camera "
             "(same view; another size is scaled, same aspect ratio), times from its timestamps.csv (stem,t_s) "
             "or index/fps; it fills the cells stereo could not measure, the nearer reading wins where both did, "
             "its ground readings count as free",
    "range": "single-beam range readings beside the stereo input (a sonar), fused into each grid: a CSV with the "
             "header t_s,range_m,azimuth_deg,elevation_deg,beam_deg (range empty = no echo); the nearer of the echo "
             "and stereo wins in the beam's cells",
    "tolerance": "a stereo frame at t uses the latest depth frame/range reading timed in [t - S, t], else none "
                 "(stereo alone; never a stale reading); default 0.2 s",
}


def add_fusion_options(p: argparse.ArgumentParser) -> None:
    """--depth DIR, --range FILE.csv and --fusion-tolerance S: a second depth source fused into the
    grids of a stereo input (any preset; see sonify.inputs.fusion_input for the formats)."""
    p.add_argument("--depth", default=None, metavar="DIR", help=FUSION_HELP["depth"])
    p.add_argument("--range", dest="range_csv", default=None, metavar="FILE.csv", help=FUSION_HELP["range"])
    p.add_argument("--fusion-tolerance", type=float, default=None, metavar="S", help=FUSION_HELP["tolerance"])


def fusion_arg(args, fps: float):
    """The Fusion of --depth/--range (None when neither is given), its files checked now."""
    if getattr(args, "depth", None) is None and getattr(args, "range_csv", None) is None:
        if getattr(args, "fusion_tolerance", None) is not None:
            raise SonifyError("--fusion-tolerance needs --depth DIR or --range FILE.csv")
        return None
    from sonify.inputs.fusion_input import open_fusion

    return open_fusion(args.depth, args.range_csv, fps, args.fusion_tolerance)


def input_args(args) -> tuple[str, dict]:
    """(INPUT, keyword arguments for open_input) from INPUT or --left/--right, and --calib."""
    if (args.left is None) != (args.right is None):
        raise SonifyError("--left and --right go together (one stereo pair)")
    if args.left is not None:
        if args.input:
            raise SonifyError(f"give either INPUT ({args.input}) or --left/--right, not both")
        return args.left, {"right": args.right, "calib": args.calib}
    if not args.input:
        raise SonifyError("an INPUT (grid .npz, scene .toml, pairs directory, video) or --left/--right is needed")
    return args.input, {"calib": args.calib}


def resolve_preset(preset_name: str | None, overrides: list[str], encoder: str | None = None):
    """The named (or file) preset with ``--set`` overrides, every section checked; ``encoder``
    (``--encoder``): that encoder with its defaults instead (:func:`sonify.api.resolve_preset`)."""
    from sonify.api import resolve_preset as resolve

    return resolve(preset_name, overrides, encoder=encoder)


def check_out(path: str, suffix: str, what: str) -> Path:
    """``path`` as a Path, if it ends in ``suffix`` (any case) and its folder exists."""
    from sonify.files import OutputSet

    return OutputSet().output(path, what, suffix=suffix)


#: The flags naming something a command reads: no output may replace one of them.
INPUT_FLAGS = (("input", "INPUT"), ("table", "the trial table"), ("left", "--left"), ("right", "--right"),
               ("calib", "--calib"), ("calibration", "--calibration"), ("remote_script", "--remote-script"),
               ("remote_map", "--remote-map"), ("preset", "--preset"), ("depth", "--depth"),
               ("range_csv", "--range"))


def declare_inputs(outs, args) -> None:
    """Every input flag of ``args`` (and ``pairs:DIR``-style specs) declared on the OutputSet;
    an existing one must be a regular file (INPUT may be a folder of pairs, --depth is a folder of
    depth frames): a FIFO or a device
    would block the read forever."""
    from sonify.files import regular_file

    for attr, role in INPUT_FLAGS:
        values = getattr(args, attr, None)
        for v in values if isinstance(values, list) else [values]:
            if not v or not isinstance(v, str):
                continue
            p = Path(v)
            if not p.exists() and ":" in v:  # pairs:DIR, video:FILE, recording:FILE
                p = Path(v.partition(":")[2])
            if attr == "preset" and not p.exists():
                continue  # a shipped preset's name
            if attr == "depth" and p.exists() and not p.is_dir():
                raise SonifyError(f"{p}: --depth must be a directory of depth frames")
            if p.exists() and not (attr in ("input", "depth") and p.is_dir()):
                regular_file(p, role)
            outs.input(p, role)
            if attr == "remote_map" and p.is_file():
                declare_remote_map(outs, p)


def declare_remote_map(outs, path: Path) -> None:
    """The files a remote map makes a command read, declared as inputs: each WAV prompt it names
    and each preset it lists that is a file (a ``.toml``), so ``-o PROMPT.wav`` or ``--record
    PROMPT.wav`` is refused before anything is written."""
    from sonify.remote.map import RemoteMap

    rmap = RemoteMap.load(path)
    for name, prompt in rmap.prompts.items():
        outs.input(prompt, f"the prompt {name!r} of --remote-map {path}")
    for preset in rmap.presets:
        if preset.endswith(".toml") or Path(preset).is_file():
            outs.input(preset, f"the preset {preset} of --remote-map {path}")


def check_input(spec: str) -> None:
    """INPUT's own budget from its header (:func:`sonify.limits.check_input_file`)."""
    from sonify.limits import check_input_file

    check_input_file(spec)


@dataclass
class RenderPlan:
    """The outputs of one render, declared on ``outs`` before any work: the WAV and its sidecar,
    and each of --png (+ its timeline picture OUT.timeline.png), --belt (CSV + its JSON), --belt-wav
    (+ its JSON) that was asked for. When
    --belt and --belt-wav share a stem they share one JSON (the belt WAV's, a superset)."""

    outs: Any
    wav: Path
    sidecar: Path
    png: Path | None = None
    timeline_png: Path | None = None
    belt_csv: Path | None = None
    belt_json: Path | None = None
    belt_wav: Path | None = None
    belt_wav_json: Path | None = None


def plan_render(out: str, png: str | None = None, belt: str | None = None, belt_wav: str | None = None,
                args=None) -> RenderPlan:
    """Declare a render's outputs (and, with ``args``, its inputs): any clash is a one-line error now."""
    from sonify.files import OutputSet, sidecar_path

    outs = OutputSet()
    if args is not None:
        declare_inputs(outs, args)
    wav = outs.output(out, "the output", suffix=".wav")
    plan = RenderPlan(outs, wav, outs.output(sidecar_path(wav), f"the sidecar of {wav}"))
    if png:
        from sonify.render.pictures_out import timeline_path

        plan.png = outs.output(png, "--png", suffix=".png")
        plan.timeline_png = outs.output(timeline_path(plan.png), f"the timeline picture of --png {png}")
    if belt:
        plan.belt_csv = outs.output(belt, "--belt", suffix=".csv")
        plan.belt_json = outs.output(sidecar_path(plan.belt_csv), f"the JSON of --belt {belt}")
    if belt_wav:
        plan.belt_wav = outs.output(belt_wav, "--belt-wav", suffix=".wav")
        j = sidecar_path(plan.belt_wav)
        if plan.belt_json is not None and j.resolve() == plan.belt_json.resolve():
            plan.belt_wav_json = plan.belt_json
        else:
            plan.belt_wav_json = outs.output(j, f"the JSON of --belt-wav {belt_wav}")
    return plan


def check_budgets(timeline, resolved, png: bool = False) -> None:
    """Refuse (one line) a render too big for memory, before any allocation
    (:func:`sonify.limits.check_timeline`)."""
    from sonify.limits import check_timeline

    check_timeline(timeline, resolved, png)


def _jsonable(value: Any) -> Any:
    if hasattr(value, "item") and hasattr(value, "dtype"):
        return value.tolist()
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise TypeError(f"not JSON-able: {type(value).__name__}")


def write_outputs(render, resolved, plan: RenderPlan, subtype: str, title: str):
    """Write every planned output into its temporary and publish them together (or none);
    returns the render's result.

    ``render``: an OfflineResult already rendered in memory, or a function taking the open
    :class:`sonify.audio.wav.WavBlocks` on the WAV's temporary (samples streamed straight to
    disk) and returning the OfflineResult."""
    from sonify.audio.wav import WavBlocks, write_wav
    from sonify.render.picture import write_png

    outs = plan.outs
    with outs:
        if callable(render):
            blocks = WavBlocks(outs.temp(plan.wav), resolved.audio.sample_rate, 2, subtype)
            try:
                result = render(blocks)
            finally:
                blocks.close()
        else:
            result = render
        if (plan.belt_csv or plan.belt_wav) and result.schedule.motors == 0:
            raise SonifyError(f"preset {resolved.preset.name} (encoder {resolved.preset.encoder}) drives no belt "
                              "motors; use a belt preset (varde-belt, ring-belt, lechal) for --belt/--belt-wav")
        result.sidecar["subtype"] = subtype
        if not callable(render):
            write_wav(outs.temp(plan.wav), result.rendered.audio, result.rendered.sample_rate, subtype=subtype)
        if plan.png:  # drawn first: the sidecar says what the pictures show
            from sonify.render.pictures_out import render_pictures

            snap, timeline, result.sidecar["pictures"] = render_pictures(result, resolved, title, plan.png.name,
                                                                         plan.timeline_png.name)
            write_png(outs.temp(plan.png), snap)
            write_png(outs.temp(plan.timeline_png), timeline)
        outs.write_json(plan.sidecar, result.sidecar, default=_jsonable)
        belt_meta = {"audio_wav": plan.wav.name, "preset": result.sidecar["preset"], "input": result.sidecar["input"],
                     "software": result.sidecar["software"], "events": result.sidecar["events"]}
        if plan.belt_csv:
            outs.write_text(plan.belt_csv, result.schedule.csv_text())
            if plan.belt_json is not plan.belt_wav_json:
                outs.write_text(plan.belt_json, json.dumps(result.schedule.as_json(belt_meta), indent=1) + "\n")
        if plan.belt_wav:
            result.schedule.write_wav_files(outs.temp(plan.belt_wav), outs.temp(plan.belt_wav_json),
                                            sidecar=belt_meta, name=plan.belt_wav.name)
    return result


def report(result, plan: RenderPlan) -> None:
    """One line per file a render wrote: the WAV (duration, rate, peak, frames, events), its
    sidecar, the picture, the belt files."""
    sc = result.sidecar
    peak = "silent" if sc["peak_dbfs"] is None else f"peak {sc['peak_dbfs']:.1f} dBFS"
    what = {plan.wav: f"({sc['duration_s']:.2f} s, {sc['sample_rate']} Hz, {peak}, {sc['frames']} frames, "
                      f"{len(sc['events'])} events)",
            plan.sidecar: "(sidecar)", plan.png: "(picture)", plan.timeline_png: "(timeline picture)",
            plan.belt_wav_json: "(belt JSON)",
            plan.belt_json: "(belt JSON)"}
    if plan.belt_csv:
        what[plan.belt_csv] = f"(belt schedule, {len(result.schedule)} rows, {result.schedule.motors} motors)"
    if plan.belt_wav:
        what[plan.belt_wav] = f"(belt WAV, {result.schedule.motors} channels)"
    for p in plan.outs.published or [p for p in what if p is not None]:
        print(f"wrote {p} {what.get(p, '')}".rstrip())


def stimuli_options(args, out: str):
    """experiments Options from --calibration, --ceiling-spl (and --subtype, --png, --force when given)."""
    from sonify.experiments.levels import check_ceiling, load_calibration
    from sonify.experiments.prepare import Options

    cal = load_calibration(args.calibration) if args.calibration else None
    return Options(out_dir=Path(out), calibration=cal, ceiling_spl=check_ceiling(args.ceiling_spl),
                   subtype=getattr(args, "subtype", "FLOAT"), png=getattr(args, "png", False),
                   force=getattr(args, "force", False), prune=getattr(args, "prune", False),
                   yes=getattr(args, "yes", False))


def check_trial_inputs(trials) -> None:
    """Open every file a batch will read, as rendering would (scenes parsed, grid files loaded
    after their header's budget, stereo pairs and calibrations read), so one bad row fails the
    whole batch before anything is written; errors name the row. Each file is checked once.
    A table of objects and belt patterns names no file: then OpenCV is not even imported."""
    if not any(getattr(t, col, None) for t in trials for col in ("scene", "grid", "left", "right", "calib")):
        return
    import cv2

    from sonify import stereo
    from sonify.files import regular_file
    from sonify.grid import load_grids
    from sonify.limits import check_grid_file, check_scene_objects
    from sonify.stereo.imageio import decode_image
    from sonify.scene import Scene

    seen: set[tuple[str, str]] = set()
    for t in trials:
        for col in ("scene", "grid", "left", "right", "calib"):
            path = getattr(t, col, None)
            if not path or (col, path) in seen:
                continue
            try:
                regular_file(path, f"{col} file")
                if col == "scene":
                    check_scene_objects(len(Scene.load(path).objects), path)
                elif col == "grid":
                    check_grid_file(path)
                    load_grids(path)
                elif col == "calib":
                    stereo.load_calibration(path)
                elif decode_image(path, cv2.IMREAD_UNCHANGED) is None:
                    raise SonifyError(f"{path}: not a readable image")
            except SonifyError as e:
                raise type(e)(f"{t.where()}: {e}") from None
            seen.add((col, path))


def plan_stimuli(trials, out: Path, *, png: bool, sheet: str | None, args=None):
    """Declare every file a batch may write in ``out`` (per trial ID.wav/.json/.png and the belt's
    ID.belt.csv/.wav/.json, the manifest, the sheet) against the batch's inputs (the table, the
    calibration, every trial's files): e.g. a trial ``x.belt`` beside a trial ``x``, or a table
    named manifest.csv inside ``out``, is a one-line error before anything is rendered."""
    from sonify.files import OutputSet

    outs = OutputSet()
    if args is not None:
        declare_inputs(outs, args)
    for t in trials:
        for col in ("scene", "grid", "left", "right", "calib"):
            if getattr(t, col, None):
                outs.input(getattr(t, col), f"the {col} of {t.where()}")
        if t.preset.endswith(".toml"):
            outs.input(t.preset, f"the preset of {t.where()}")
    names: dict[str, str] = {}
    for t in trials:
        s = t.trial_id
        for n in [f"{s}.wav", f"{s}.json", f"{s}.belt.csv", f"{s}.belt.wav", f"{s}.belt.json"] + (
                [f"{s}.png"] if png else []):
            if n in names:
                raise SonifyError(f"{out / n}: {n} of {t.where()} would be the same file as {names[n]}")
            names[n] = f"{n} of {t.where()}"
    batch_files = {"manifest.csv": "the manifest", "methods.json": "the methods record", "methods.md": "the methods text"}
    for n, role in batch_files.items():
        if n in names:
            raise SonifyError(f"{out / n}: {names[n]} would be {role}")
    if out.is_dir():
        for n, role in names.items():
            outs.output(out / n, role)
        for n, role in batch_files.items():
            outs.output(out / n, role)
    if sheet and Path(sheet).parent.is_dir():
        from sonify.experiments.pictures import all_sheet_pages

        for page in all_sheet_pages(Path(sheet), len(trials)):  # every page it may have, up front
            outs.output(page, "--sheet" if page == Path(sheet) else f"the contact-sheet page {page.name}",
                        suffix=".png")
    return outs
