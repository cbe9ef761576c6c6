"""The ``sonify`` command line. Plain-text output, one line per fact, for screen readers.

Errors a user can cause (a bad file, a bad value, a missing device) print one line
``sonify: error: ...`` and exit with status 2, never a traceback, and leave no partial output.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import sonify
from sonify.errors import SonifyError

EXIT_USER_ERROR = 2


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (argparse's own prints the usage block too)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see {self.prog} --help)\n")
        raise SystemExit(EXIT_USER_ERROR)


def _add_stereo_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--left", default=None, metavar="IMAGE", help="left image of one stereo pair (with --right)")
    p.add_argument("--right", default=None, metavar="IMAGE", help="right image of one stereo pair (with --left)")
    p.add_argument("--calib", default=None, metavar="CALIB.json", help="stereo calibration for stereo inputs")


def _input_args(args) -> tuple[str, dict]:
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


def _add_render_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", default="visual-system", help="shipped preset name or a preset .toml file")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override one preset value, e.g. --set encoder.max_distance_m=4 (repeatable)")
    p.add_argument("--fps", type=float, default=15.0, help="frame rate of scene and single-grid inputs (default 15)")
    p.add_argument("--duration", type=float, default=None, help="seconds to render (default: the input's own)")
    p.add_argument("--subtype", default="FLOAT", choices=("FLOAT", "PCM_24", "PCM_16"), help="WAV sample format")
    p.add_argument("--png", default=None, help="also draw the grids and cue maps to this PNG")
    p.add_argument("--belt", default=None, metavar="OUT.csv",
                   help="also write the belt schedule (t_s,motor,duty) and its JSON beside it")
    p.add_argument("--belt-wav", default=None, metavar="OUT.wav",
                   help="also write the belt as a WAV, one channel per motor (PWM or carrier, from [belt])")
    p.add_argument("--seed", type=int, default=None, help="recorded in the sidecar (inputs with noise use it)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="sonify", description="Stereo depth to sound and touch, live and offline.")
    parser.add_argument("--version", action="version", version=f"sonify {sonify.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("demo", help="render the built-in street scene (no input needed)")
    p.add_argument("-o", "--out", default=".", help="output folder (created if missing; default .)")
    p.add_argument("--preset", default="visual-system", help="preset name or file (default visual-system)")

    p = sub.add_parser("render", help="render an input (grids, a scene, stereo pairs or video) to a WAV file")
    p.add_argument("input", nargs="?", help="a grid file (.npz), a scene (.toml), a directory of stereo pairs, "
                                            "a recording, a side-by-side video; or use --left/--right")
    p.add_argument("-o", "--out", required=True, help="output WAV path; the JSON sidecar goes beside it")
    _add_stereo_options(p)
    _add_render_options(p)
    p.add_argument("--remote-script", default=None, metavar="FILE.mid",
                   help="switch presets at the times of this MIDI file's messages (as the remote would)")
    p.add_argument("--remote-map", default=None, metavar="MAP.toml",
                   help="remote mapping file: presets and messages (default: the built-in map)")

    p = sub.add_parser("grid", help="front end only: write the DepthGrid(s) of an input as .npz")
    p.add_argument("input", nargs="?", help="as for render")
    p.add_argument("-o", "--out", required=True, help="output grid file (.npz); a sequence when there are frames")
    p.add_argument("--png", default=None, help="also draw the input, disparity, ground and grid to this PNG")
    p.add_argument("--preset", default="visual-system", help="preset whose [grid], [camera], [frontend] apply")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE")
    p.add_argument("--fps", type=float, default=15.0, help="frame rate of scene inputs and pair directories")
    p.add_argument("--duration", type=float, default=None, help="seconds of input to process")
    _add_stereo_options(p)

    p = sub.add_parser("calibrate", help="stereo calibration from chessboard views -> CALIB.json")
    p.add_argument("--left", nargs="+", required=True, metavar="IMAGE", help="left views, in order")
    p.add_argument("--right", nargs="+", required=True, metavar="IMAGE", help="right views, same order")
    p.add_argument("--pattern", default="9x6", help="inner corners per row x per column (default 9x6)")
    p.add_argument("--square-mm", type=float, default=25.0, help="chessboard square size in mm (default 25)")
    p.add_argument("-o", "--out", required=True, help="output calibration JSON")

    p = sub.add_parser("live", help="live earphone guidance from a camera or a file source")
    p.add_argument("--source", default=None, metavar="SRC",
                   help="camera:N, video:FILE, pairs:DIR, scene:FILE.toml or recording:FILE.npz")
    p.add_argument("--preset", default="visual-system", help="preset to start with (name or .toml)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override one preset value in every preset (repeatable)")
    p.add_argument("--midi", default=None, metavar="PORT", help="MIDI remote input port (name or part of it)")
    p.add_argument("--remote-map", default=None, metavar="MAP.toml",
                   help="remote mapping file: presets and messages (default: the built-in map)")
    p.add_argument("--remote-script", default=None, metavar="FILE.mid",
                   help="play remote messages from a MIDI file at its times (from the start)")
    p.add_argument("--calib", default=None, metavar="CALIB.json", help="stereo calibration for camera/video/pairs sources")
    p.add_argument("--device", default=None, help="output device (index or part of its name; see --list-devices)")
    p.add_argument("--block", type=int, default=256, help="audio block size in samples (default 256)")
    p.add_argument("--duration", type=float, default=None, help="seconds to run (default: until the source ends or Ctrl-C)")
    p.add_argument("--record", default=None, metavar="OUT.wav", help="also write exactly what was played (+ sidecar)")
    p.add_argument("--stats", default=None, metavar="STATS.json", help="write underruns, callback load and latency")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate of scene and single-grid sources (default 30)")
    p.add_argument("--timeout", type=float, default=0.5, help="seconds without a frame before the sensor-lost cue (default 0.5)")
    p.add_argument("--list-devices", action="store_true", help="list the audio output devices and exit")
    p.add_argument("--list-midi", action="store_true", help="list the MIDI input ports and exit")

    p = sub.add_parser("presets", help="list, show or check presets")
    p.add_argument("action", nargs="?", default="list", choices=("list", "show", "check"))
    p.add_argument("name", nargs="?", help="preset name (show) or file (check)")

    sub.add_parser("encoders", help="list the registered encoders")

    _add_stimuli_parsers(sub)

    p = sub.add_parser("bench", help="measure rendering speed against naive baselines in the same run")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--seconds", type=float, default=60.0, help="length of the benchmark timeline (default 60)")
    p.add_argument("--live", action="store_true",
                   help="also run live output for --seconds on a paced JACK dummy server and the ALSA null device")
    return parser


def _add_stimuli_parsers(sub) -> None:
    p = sub.add_parser("stimuli", help="render a trial table (or a shipped battery) to calibrated stimulus WAVs")
    p.add_argument("table", nargs="?", help="trial table (.csv); see sonify.experiments.trials for the columns")
    p.add_argument("-o", "--out", help="output folder (created if missing)")
    p.add_argument("--battery", help="a shipped battery instead of a table; 'list' lists them")
    p.add_argument("--jobs", type=int, default=1, help="parallel rendering processes (default 1)")
    p.add_argument("--calibration", help="headphone calibration JSON (dB SPL at 0 dBFS per channel)")
    p.add_argument("--ceiling-spl", type=float, default=80.0,
                   help="refuse stimuli louder than this, dB SPL (default 80: ITU-T H.870, 40 h/week)")
    p.add_argument("--subtype", default="FLOAT", choices=("FLOAT", "PCM_24"), help="WAV sample format")
    p.add_argument("--png", action="store_true", help="also draw each trial's grid and cue map to ID.png")
    p.add_argument("--sheet", help="one contact sheet PNG of the whole batch")
    p.add_argument("--progress", default="auto", choices=("auto", "bar", "plain", "none"),
                   help="stderr progress: a text bar, plain (one line per trial, for screen readers) or none")
    p.add_argument("--limit", type=int, default=None, help="only the first N trials of the table")
    p.add_argument("--force", action="store_true", help="render every trial, even unchanged ones")

    p = sub.add_parser("trials", help="make or check trial tables")
    tsub = p.add_subparsers(dest="trials_command", metavar="ACTION", parser_class=_Parser)
    m = tsub.add_parser("make", help="a full-factorial trial table, blocked or shuffled, seeded")
    m.add_argument("--factor", action="append", default=[], metavar="NAME=V1,V2,...",
                   help="a factor and its levels, e.g. distance_m=0.3,1,2,3 (repeatable)")
    m.add_argument("--const", action="append", default=[], metavar="NAME=VALUE",
                   help="a column with the same value in every trial, e.g. elevation_deg=0 (repeatable)")
    m.add_argument("--preset", default="visual-system", help="preset column unless a factor/const sets it")
    m.add_argument("--reps", type=int, default=1, help="repetitions of the factorial (default 1)")
    m.add_argument("--seed", type=int, default=0, help="seed for the shuffle and the per-trial seeds")
    order = m.add_mutually_exclusive_group()
    order.add_argument("--shuffle", action="store_true", help="shuffle all trials")
    order.add_argument("--shuffle-blocks", action="store_true", help="keep repetitions as blocks, shuffle within each")
    m.add_argument("--prefix", default="t", help="trial_id prefix (default t)")
    m.add_argument("-o", "--out", required=True, help="output table (.csv)")
    c = tsub.add_parser("check", help="check a trial table against its presets without rendering")
    c.add_argument("table")
    c.add_argument("--calibration", help="headphone calibration JSON")
    c.add_argument("--ceiling-spl", type=float, default=80.0)


# --- commands ---------------------------------------------------------------------------------------

def _resolve(preset_name: str, overrides: list[str]):
    from sonify.pipeline import resolve
    from sonify.preset import load_preset

    return resolve(load_preset(preset_name).with_overrides(overrides))


def _check_out(path: str, suffix: str, what: str) -> Path:
    out = Path(path)
    if out.suffix.lower() != suffix:
        raise SonifyError(f"{path}: {what} must end in {suffix}")
    if not out.parent.is_dir():
        raise SonifyError(f"{path}: output folder {out.parent} does not exist")
    return out


def _write_outputs(result, resolved, out_wav: Path, subtype: str, png: str | None, title: str,
                   belt_csv: str | None = None, belt_wav: str | None = None) -> None:
    """Check that every requested output can be made, then write them (each atomically)."""
    from sonify.render.picture import draw_snapshots, write_png
    from sonify.audio.wav import write_wav

    if (belt_csv or belt_wav) and result.schedule.motors == 0:
        raise SonifyError(f"preset {resolved.preset.name} (encoder {resolved.preset.encoder}) drives no belt "
                          "motors; use a belt preset (varde-belt, ring-belt, lechal) for --belt/--belt-wav")
    result.sidecar["subtype"] = subtype
    write_wav(out_wav, result.rendered.audio, result.rendered.sample_rate, subtype=subtype, sidecar=result.sidecar)
    belt_meta = {"audio_wav": out_wav.name, "preset": result.sidecar["preset"], "input": result.sidecar["input"],
                 "software": result.sidecar["software"], "events": result.sidecar["events"]}
    if belt_csv:
        result.schedule.write_csv(belt_csv)
        result.schedule.write_json(Path(belt_csv).with_suffix(".json"), belt_meta)
    if belt_wav:
        result.schedule.write_wav(belt_wav, sidecar=belt_meta)
    if png:
        freqs = None
        if result.snapshots:
            freqs = resolved.encoder.row_frequencies_hz(result.snapshots[0][0].rows)
        write_png(png, draw_snapshots(result.snapshots, freqs, title=title))


def cmd_render(args) -> int:
    from sonify.pipeline import open_input, render_offline

    out = _check_out(args.out, ".wav", "the output")
    if args.png:
        _check_out(args.png, ".png", "--png")
    if args.belt:
        _check_out(args.belt, ".csv", "--belt")
    if args.belt_wav:
        _check_out(args.belt_wav, ".wav", "--belt-wav")
        if Path(args.belt_wav).resolve() == out.resolve():
            raise SonifyError(f"{args.belt_wav}: --belt-wav must differ from the audio output")
    resolved = _resolve(args.preset, args.overrides)
    spec, kw = _input_args(args)
    timeline = open_input(spec, resolved, fps=args.fps, duration_s=args.duration, **kw)
    if args.remote_script or args.remote_map:
        from sonify.pipeline import render_offline_remote
        from sonify.remote.control import MidiScript, RemoteMap

        if not args.remote_script:
            raise SonifyError("--remote-map needs --remote-script FILE.mid (the presses to render)")
        script = MidiScript(args.remote_script)
        rmap = RemoteMap.load(args.remote_map) if args.remote_map else RemoteMap.default()
        result = render_offline_remote(timeline, resolved, script, rmap, overrides=args.overrides,
                                       snapshots=4 if args.png else 0, seed=args.seed)
    else:
        result = render_offline(timeline, resolved, snapshots=4 if args.png else 0, seed=args.seed)
    _write_outputs(result, resolved, out, args.subtype, args.png, f"{spec} - preset {resolved.preset.name}",
                   args.belt, args.belt_wav)
    _report(result, out, args.png)
    if args.belt:
        print(f"wrote {args.belt} ({len(result.schedule)} rows, {result.schedule.motors} motors) and its JSON")
    if args.belt_wav:
        print(f"wrote {args.belt_wav} ({result.schedule.motors} channels)")
    return 0


def _report(result, out: Path, png: str | None) -> None:
    sc = result.sidecar
    peak = "silent" if sc["peak_dbfs"] is None else f"peak {sc['peak_dbfs']:.1f} dBFS"
    print(f"wrote {out} ({sc['duration_s']:.2f} s, {sc['sample_rate']} Hz, {peak}, "
          f"{sc['frames']} frames, {len(sc['events'])} events)")
    print(f"wrote {out.with_suffix('.json')} (sidecar)")
    if png:
        print(f"wrote {png}")


def _describe(obj) -> str:
    """One plain-text phrase for a scene object: what, where (x to the right, y ahead), moving."""
    if obj.kind == "wall":
        (x1, y1), (x2, y2) = obj.start_m, obj.end_m
        where = f"from x {x1:+.1f} m, y {y1:.1f} m to x {x2:+.1f} m, y {y2:.1f} m"
    else:
        where = f"at x {obj.x_m:+.1f} m, y {obj.y_m:.1f} m"
    moving = ", approaching" if obj.velocity_mps[1] < 0 else (", moving" if any(obj.velocity_mps) else "")
    return f"{obj.name or obj.kind} ({obj.kind}) {where}{moving}"


def cmd_demo(args) -> int:
    import hashlib
    from importlib import resources

    from sonify.params import tomllib
    from sonify.pipeline import render_offline, scene_timeline
    from sonify.scene import Scene

    out_dir = Path(args.out)
    if out_dir.exists() and not out_dir.is_dir():
        raise SonifyError(f"{out_dir}: exists and is not a folder")
    out_dir.mkdir(parents=True, exist_ok=True)
    resolved = _resolve(args.preset, [])
    source = resources.files("sonify") / "data" / "demo-street.toml"
    text = source.read_text(encoding="utf-8")
    scene = Scene.from_table(tomllib.loads(text), where="built-in demo scene")
    identity = {"kind": "scene", "path": "builtin:demo-street", "sha256": hashlib.sha256(text.encode()).hexdigest()}
    timeline = scene_timeline(scene, resolved, 15.0, None, identity)
    result = render_offline(timeline, resolved, snapshots=4)
    print(f"scene '{scene.name}', {scene.duration_s:.1f} s: " + "; ".join(_describe(o) for o in scene.objects))
    print(f"preset {resolved.preset.name} (encoder {resolved.preset.encoder}), grid "
          f"{resolved.grid.rows}x{resolved.grid.cols}, {resolved.audio.sample_rate} Hz")
    wav, png = out_dir / "demo.wav", out_dir / "demo.png"
    # The belt files come from the belt preset on the same scene: what a walker wearing both feels.
    belt_preset = _resolve("varde-belt", [])
    belt_result = render_offline(scene_timeline(scene, belt_preset, 15.0, None, identity), belt_preset)
    result.schedule = belt_result.schedule
    result.sidecar["belt"] = {"preset": belt_preset.preset.name, "events": belt_result.sidecar["events"]}
    belt_csv, belt_wav = out_dir / "demo.belt.csv", out_dir / "demo.belt.wav"
    _write_outputs(result, resolved, wav, "FLOAT", str(png), f"sonify demo - {scene.name} - preset {resolved.preset.name}",
                   str(belt_csv), str(belt_wav))
    _report(result, wav, str(png))
    print(f"wrote {belt_csv} and {belt_wav} (belt preset {belt_preset.preset.name}, "
          f"{result.schedule.motors} motors, {len(result.schedule)} changes)")
    return 0


def cmd_grid(args) -> int:
    from sonify.cues import Cues
    from sonify.grid import save_grids
    from sonify.pipeline import open_input
    from sonify.render.picture import draw_snapshots, write_png

    out = _check_out(args.out, ".npz", "the output grid file")
    if args.png:
        _check_out(args.png, ".png", "--png")
    resolved = _resolve(args.preset, args.overrides)
    spec, kw = _input_args(args)
    timeline = open_input(spec, resolved, fps=args.fps, duration_s=args.duration, **kw)
    grids = timeline.frames if timeline.frames is not None else list(timeline.grids())
    save_grids(out, grids)
    g = grids[-1]
    print(f"wrote {out} ({len(grids)} grid{'s' if len(grids) != 1 else ''} of {g.rows}x{g.cols}, "
          f"fov {g.hfov_deg:.1f}x{g.vfov_deg:.1f} deg; last: {int(g.obstacle.sum())} obstacle, "
          f"{int(g.free.sum())} free, {int(g.unknown.sum())} unknown, {int(g.mask('hole').sum())} hole cells)")
    if args.png:
        if timeline.frontend is not None and timeline.frontend.last is not None:
            from sonify import stereo

            stereo.save_png(timeline.frontend.last, args.png)
        else:
            write_png(args.png, draw_snapshots([(g, Cues(g.t))], title=f"{spec}: grid at t = {g.t:.2f} s"))
        print(f"wrote {args.png}")
    return 0


def cmd_calibrate(args) -> int:
    import re

    from sonify import stereo

    m = re.fullmatch(r"(\d+)x(\d+)", args.pattern.strip())
    if not m:
        raise SonifyError(f"--pattern {args.pattern!r} is not allowed: must be COLSxROWS of inner corners, e.g. 9x6")
    if len(args.left) != len(args.right):
        raise SonifyError(f"--left has {len(args.left)} images but --right has {len(args.right)}: they pair in order")
    out = _check_out(args.out, ".json", "the calibration file")
    if not args.square_mm > 0:
        raise SonifyError(f"--square-mm {args.square_mm} is not allowed: must be > 0")
    cal = stereo.calibrate(args.left, args.right, pattern=(int(m.group(1)), int(m.group(2))),
                           square_mm=args.square_mm)
    cal.save(out)
    print(f"wrote {out}: {cal.summary()}")
    return 0


def cmd_presets(args) -> int:
    import sonify.presets as shipped
    from sonify.params import describe, format_value, to_table
    from sonify.pipeline import resolve
    from sonify.preset import load_preset

    if args.action == "list":
        for name in shipped.names():
            pre = load_preset(name)
            print(f"{name}: {pre.description} (encoder {pre.encoder})")
        return 0
    if not args.name:
        raise SonifyError(f"sonify presets {args.action} needs a preset {'name' if args.action == 'show' else 'file'}")
    resolved = resolve(load_preset(args.name))
    if args.action == "check":
        print(f"ok: {args.name} (preset {resolved.preset.name}, encoder {resolved.preset.encoder})")
        return 0
    print(f"preset {resolved.preset.name}: {resolved.preset.description}")
    print(f"encoder: {resolved.preset.encoder}")
    for section, obj in (("grid", resolved.grid), ("camera", resolved.camera),
                         ("encoder", resolved.encoder.params), ("audio", resolved.audio)):
        print(f"[{section}]")
        values = to_table(obj)
        for name, kind, _default, limits in describe(type(obj)):
            extra = f"  ({kind}; {limits})" if limits else f"  ({kind})"
            print(f"  {name} = {format_value(values[name])}{extra}")
    return 0


def cmd_encoders(args) -> int:
    from sonify.encoders.registry import available

    for name, cls in available().items():
        print(f"{name}: {cls.description}")
    return 0


def cmd_bench(args) -> int:
    import json
    import os
    import subprocess

    from sonify.bench.env import BLAS_SLOWDOWN_VARS
    from sonify.bench.run import format_results, run_all

    present = [v for v in BLAS_SLOWDOWN_VARS if v in os.environ]
    if present and not os.environ.get("SONIFY_BENCH_CHILD"):
        # These variables are read when numpy loads its BLAS: re-run this command without them,
        # on one thread, and say so in the output.
        env = {k: v for k, v in os.environ.items() if k not in BLAS_SLOWDOWN_VARS}
        env.update(SONIFY_BENCH_CHILD="1", SONIFY_BENCH_UNSET=" and ".join(present), OPENBLAS_NUM_THREADS="1",
                   OMP_NUM_THREADS="1")
        argv = [sys.executable, "-m", "sonify", "bench", "--seconds", str(args.seconds)] + (["--json"] if args.json else []) \
            + (["--live"] if args.live else [])
        return subprocess.call(argv, env=env)
    results = run_all(seconds=args.seconds, live=args.live)
    print(json.dumps(results, indent=2) if args.json else format_results(results))
    return 0


def _stimuli_options(args, out: str):
    from sonify.experiments.levels import check_ceiling, load_calibration
    from sonify.experiments.stimuli import Options

    cal = load_calibration(args.calibration) if args.calibration else None
    return Options(out_dir=Path(out), calibration=cal, ceiling_spl=check_ceiling(args.ceiling_spl),
                   subtype=getattr(args, "subtype", "FLOAT"), png=getattr(args, "png", False),
                   force=getattr(args, "force", False))


def cmd_stimuli(args) -> int:
    from sonify.experiments.stimuli import describe_batteries, load_trials, run_batch

    if args.battery == "list":
        for line in describe_batteries():
            print(line)
        return 0
    if bool(args.table) == bool(args.battery):
        raise SonifyError("sonify stimuli needs a trial table or --battery NAME (not both)")
    if not args.out:
        raise SonifyError("sonify stimuli needs -o DIR (the output folder)")
    if args.sheet and Path(args.sheet).parent.resolve() != Path(args.out).resolve():
        _check_out(args.sheet, ".png", "--sheet")
    elif args.sheet and not args.sheet.lower().endswith(".png"):
        raise SonifyError(f"{args.sheet}: --sheet must end in .png")
    opts = _stimuli_options(args, args.out)
    trials, name = load_trials(args.table, args.battery, args.limit)
    res = run_batch(trials, opts, jobs=args.jobs, progress=args.progress,
                    sheet=Path(args.sheet) if args.sheet else None, title=f"sonify stimuli: {name}")
    cal = "uncalibrated (dBFS only)" if opts.calibration is None else f"calibrated, ceiling {opts.ceiling_spl:g} dB SPL"
    limited = sum(1 for r in res.rows if r["limited_blocks"])
    print(f"{res.total} trials from {name}: {res.rendered} rendered, {res.unchanged} unchanged, "
          f"{len(res.failures)} failed; {cal}; {limited} touched the limiter; manifest {res.manifest} "
          f"({res.seconds:.1f} s)")
    if res.failures:
        raise SonifyError(f"{len(res.failures)} of {res.total} trials failed; first: {res.failures[0]}")
    return 0


def cmd_trials(args) -> int:
    from sonify.files import atomic_paths
    from sonify.experiments.trials import make_trials, parse_factor, parse_table, rows_to_csv

    if args.trials_command == "make":
        out = _check_out(args.out, ".csv", "the trial table")
        factors = [parse_factor(f) for f in args.factor]
        consts = []
        for text in args.const:
            k, sep, v = text.partition("=")
            if not sep or not k.strip() or not v.strip():
                raise SonifyError(f"--const {text!r}: expected NAME=VALUE")
            consts.append((k.strip(), v.strip()))
        order = "shuffled" if args.shuffle else "shuffled-blocks" if args.shuffle_blocks else "blocked"
        header, rows = make_trials(factors, reps=args.reps, seed=args.seed, order=order, constants=consts,
                                   preset=args.preset, prefix=args.prefix)
        with atomic_paths(out) as (tmp,):
            tmp.write_text(rows_to_csv(header, rows), encoding="utf-8")
        print(f"wrote {out} ({len(rows)} trials: {' x '.join(str(len(v)) for _, v in factors)} x {args.reps} reps, "
              f"{order}, seed {args.seed})")
        return 0
    if args.trials_command == "check":
        from sonify.experiments.stimuli import prepare

        opts = _stimuli_options(args, ".")
        trials = parse_table(args.table)
        for t in trials:
            prepare(t, opts)
        print(f"ok: {args.table} ({len(trials)} trials)")
        return 0
    raise SonifyError("sonify trials needs an action: make or check")


def cmd_live(args) -> int:
    from sonify.live.session import LiveOptions, list_devices, run_live

    if args.list_devices:
        for line in list_devices() or ["no audio output devices"]:
            print(line)
        return 0
    if args.list_midi:
        from sonify.remote.control import list_midi_inputs

        for line in list_midi_inputs() or ["no MIDI input ports"]:
            print(line)
        return 0
    if not args.source:
        raise SonifyError("sonify live needs --source SRC (camera:0, video:FILE, pairs:DIR, scene:FILE, recording:FILE)")
    device = int(args.device) if args.device is not None and args.device.isdigit() else args.device
    opts = LiveOptions(source=args.source, preset=args.preset, overrides=args.overrides, midi=args.midi,
                       remote_map=args.remote_map, remote_script=args.remote_script, device=device,
                       block=args.block, duration_s=args.duration, record=args.record, stats=args.stats,
                       fps=args.fps, timeout_s=args.timeout, calib=args.calib)

    def started(session) -> None:
        presets = ", ".join(f"{s.number} {s.name}" for s in session.slots)
        print(f"live: source {args.source}, device {session.device_name}, {session.sr} Hz, block {args.block}; "
              f"presets {presets}; starting with {session.slots[session.start].number}; Ctrl-C stops", flush=True)

    st = run_live(opts, on_start=started)
    load, lat = st["callback_load"], st["latency_s"]
    fmt = lambda v, scale=1.0, unit="": "n/a" if v is None else f"{v * scale:.1f}{unit}"
    print(f"stopped after {st['wall_s']:.1f} s: {st['frames']['applied']} frames, {st['underruns']} underruns, "
          f"callback load p99 {fmt(load['p99'], 100, ' %')}, latency p99 {fmt(lat['p99'], 1000, ' ms')}, "
          f"sensor lost {st['sensor_lost']} times, preset {st['preset']['end']}")
    if args.record:
        print(f"wrote {args.record}")
        print(f"wrote {Path(args.record).with_suffix('.json')} (sidecar)")
    if args.stats:
        print(f"wrote {args.stats}")
    return 0


COMMANDS = {"demo": cmd_demo, "render": cmd_render, "grid": cmd_grid, "calibrate": cmd_calibrate, "live": cmd_live, "presets": cmd_presets, "encoders": cmd_encoders,
            "bench": cmd_bench, "stimuli": cmd_stimuli, "trials": cmd_trials}


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.command:
        parser.print_help()
        return EXIT_USER_ERROR
    try:
        return COMMANDS[args.command](args)
    except SonifyError as e:
        sys.stderr.write(f"sonify: error: {e}\n")
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        sys.stderr.write("sonify: interrupted\n")
        return 130
    except BrokenPipeError:  # output piped into head & co.: not an error
        sys.stderr.close()
        return 0
