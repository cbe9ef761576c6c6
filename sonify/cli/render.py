"""``sonify render``: an input (grids, a scene, stereo pairs or video) to a WAV file and its JSON
sidecar, optionally the belt schedule (CSV + JSON, or a WAV) and a picture, optionally switching
presets as a scripted remote would."""

from __future__ import annotations

import argparse
from sonify.cli._common import (add_budget_option, add_fusion_options, add_stereo_options, fusion_arg,
                                input_args, plan_render, report, write_outputs)
from sonify.cli.progress import Progress, ProgressWriter, add_quiet_option
from sonify.errors import SonifyError

NAME = "render"

#: The one default frame rate of render, grid and live (frames per second): that of the inputs
#: (sonify.inputs.timeline.DEFAULT_FPS) and of the live sources (sonify.live.sources.DEFAULT_FPS).
FPS = 15.0


def add_render_options(p: argparse.ArgumentParser) -> None:
    """Preset, overrides, timing, WAV format and the optional extra outputs."""
    p.add_argument("--preset", default=None,
                   help="shipped preset name or a preset .toml file (default visual-system)")
    p.add_argument("--encoder", default=None, metavar="NAME",
                   help="run this encoder (see sonify encoders) with its defaults and no preset file, instead of "
                        "--preset (default: none)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override one preset value, e.g. --set encoder.max_distance_m=4 (repeatable; default none)")
    p.add_argument("--fps", type=float, default=FPS,
                   help="frames per second of scene inputs, pair directories and single grids (default %(default)g, "
                        "as sonify live)")
    p.add_argument("--duration", type=float, default=None, help="seconds to render (default: the input's own)")
    p.add_argument("--subtype", default="FLOAT", choices=("FLOAT", "PCM_24", "PCM_16"),
                   help="WAV sample format (default %(default)s)")
    p.add_argument("--png", default=None,
                   help="also draw snapshots of the grid and the cues (voices, belt duties, bleeps, events) to this "
                        "PNG, and the whole render's timeline to OUT.timeline.png beside it (default: none)")
    p.add_argument("--png-times", type=seconds_list, default=None, metavar="T1,T2,...",
                   help="with --png: the times (seconds from the start) of the snapshots "
                        "(default: 4 evenly spaced)")
    p.add_argument("--belt", default=None, metavar="OUT.csv",
                   help="also write the belt schedule (t_s,motor,duty) and its JSON beside it")
    p.add_argument("--belt-wav", default=None, metavar="OUT.wav",
                   help="also write the belt as a WAV, one channel per motor (PWM or carrier, from [belt])")
    p.add_argument("--seed", type=int, default=None, help="recorded in the sidecar (inputs with noise use it; default: none)")
    add_budget_option(p)
    add_quiet_option(p)


def seconds_list(text: str) -> list[float]:
    """--png-times: comma-separated seconds (argparse type; checked against the duration later)."""
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--png-times {text!r}: give seconds separated by commas, e.g. 0.5,2") from None


def register(sub) -> None:
    p = sub.add_parser(NAME, help="render an input (grids, a scene, stereo pairs or video) to a WAV file")
    p.add_argument("input", nargs="?", help="a grid file (.npz), a scene (.toml), a directory of stereo pairs, "
                                            "a recording, a side-by-side video; or use --left/--right")
    p.add_argument("-o", "--out", required=True, help="output WAV path; the JSON sidecar goes beside it")
    add_stereo_options(p)
    add_fusion_options(p)
    add_render_options(p)
    p.add_argument("--remote-script", default=None, metavar="FILE.mid",
                   help="switch presets at the times of this MIDI file's messages (as the remote would)")
    p.add_argument("--remote-map", default=None, metavar="MAP.toml",
                   help="remote mapping file: presets and messages (default: the built-in map)")


def check_outputs(args):
    """Every output declared and checked before any work (a RenderPlan): the WAV and its sidecar,
    --png, --belt and its JSON, --belt-wav and its JSON; none may replace an input or another."""
    return plan_render(args.out, args.png, args.belt, args.belt_wav, args=args)


def snapshot_choice(args, timeline, resolved) -> int | list[float]:
    """The snapshots to keep: none without --png, the --png-times (checked: sorted, within the
    render, at most sonify.render.trace.MAX_SNAPSHOTS, the picture within its pixel budget), else 4."""
    if args.png_times is not None and not args.png:
        raise SonifyError("--png-times needs --png OUT.png (the picture the snapshots go in)")
    if not args.png:
        return 0
    if args.png_times is None:
        return 4
    from sonify.limits import check_picture
    from sonify.render.trace import snapshot_times

    times = snapshot_times(args.png_times, timeline.duration_s)
    check_picture((resolved.grid.rows, resolved.grid.cols), len(times))
    return times


def run(args) -> int:
    """The preset and the timeline through :mod:`sonify.api` (what ``sonify.api.render`` does in
    memory), the samples streamed to the WAV's temporary."""
    from sonify.api import open_timeline, resolve_preset
    from sonify.render.offline import render_offline

    plan = check_outputs(args)
    if args.remote_map and not args.remote_script:
        raise SonifyError("--remote-map needs --remote-script FILE.mid (the presses to render)")
    if args.encoder is not None and args.preset is not None:
        raise SonifyError(f"give --preset {args.preset} or --encoder {args.encoder}, not both")
    resolved = resolve_preset(args.preset, args.overrides, encoder=args.encoder)
    spec, kw = input_args(args)
    source = spec if kw.get("right") is None else (spec, kw["right"])
    timeline = open_timeline(source, resolved, fps=args.fps, duration=args.duration, calib=kw["calib"],
                             fusion=fusion_arg(args, args.fps), png=bool(args.png))
    snapshots = snapshot_choice(args, timeline, resolved)
    if args.remote_script:
        from sonify.render.scripted import render_offline_remote
        from sonify.remote.map import RemoteMap
        from sonify.remote.script import MidiScript

        script = MidiScript(args.remote_script)
        rmap = RemoteMap.load(args.remote_map) if args.remote_map else RemoteMap.default()

        def render(wav):
            return render_offline_remote(timeline, resolved, script, rmap, overrides=args.overrides,
                                         snapshots=snapshots, seed=args.seed,
                                         wav=ProgressWriter(wav, progress))
    else:
        def render(wav):
            return render_offline(timeline, resolved, snapshots=snapshots, seed=args.seed,
                                  wav=ProgressWriter(wav, progress))
    # seconds of audio written, on stderr (sonify.cli.progress): a long render shows it is moving
    with Progress("render", timeline.duration_s, "s", quiet=args.quiet) as progress:
        result = write_outputs(render, resolved, plan, args.subtype, f"{spec} - preset {resolved.preset.name}")
    report(result, plan)
    return 0
