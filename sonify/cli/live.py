"""``sonify live``: live earphone guidance from a camera or a file source, optionally steered by a
MIDI remote (or a MIDI file played as one), recording what was played and its statistics."""

from __future__ import annotations

import sys
from pathlib import Path

from sonify.cli.render import FPS
from sonify.errors import SonifyError

NAME = "live"


def register(sub) -> None:
    p = sub.add_parser(NAME, help="live earphone guidance from a camera or a file source")
    p.add_argument("--source", default=None, metavar="SRC",
                   help="camera:N, video:FILE, pairs:DIR, scene:FILE.toml or recording:FILE.npz")
    p.add_argument("--preset", default="visual-system", help="preset to start with (name or .toml; default %(default)s)")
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
    p.add_argument("--belt-out", default=None, metavar="OUT",
                   help="drive a vibration belt: serial:PORT[,baud] (a microcontroller, docs/belt-protocol.md; "
                        "pip install 'sonify[belt-serial]') or gpio:PIN,PIN,... (Raspberry Pi PWM pins, motor 0 "
                        "on the first; pip install 'sonify[belt-gpio]')")
    p.add_argument("--belt-record", default=None, metavar="OUT.csv",
                   help="write the belt schedule as sent (the CSV of sonify render --belt)")
    p.add_argument("--record-grids", default=None, metavar="OUT.npz",
                   help="write the grids as perceived with their times (replay: sonify render OUT.npz)")
    p.add_argument("--allow-unpaced", action="store_true",
                   help="play on an audio device that is not paced (e.g. ALSA's null device) instead of "
                        "refusing it; the recording is cut to the wall-clock length")
    p.add_argument("--no-realtime-workers", dest="realtime_workers", action="store_false",
                   help="keep the threads that feed the audio (front end, pipeline) at ordinary priority "
                        "(realtime workers: default %(default)s, just below a real-time audio thread where the "
                        "system allows it)")
    p.add_argument("--stats", default=None, metavar="STATS.json", help="write underruns, callback load and latency")
    p.add_argument("--fps", type=float, default=FPS,
                   help="frames per second of scene and single-grid sources (default %(default)g, as sonify render)")
    p.add_argument("--timeout", type=float, default=0.5, help="seconds without a frame before the sensor-lost cue (default 0.5)")
    from sonify.cli._common import add_fusion_options

    add_fusion_options(p)
    p.add_argument("--list-devices", action="store_true", help="list the audio output devices and exit")
    p.add_argument("--list-midi", action="store_true", help="list the MIDI input ports and exit")


def device_arg(text: str | None) -> int | str | None:
    """--device: all digits is a device index, anything else part of a device name."""
    return int(text) if text is not None and text.isdigit() else text


def _fmt(v: float | None, scale: float = 1.0, unit: str = "") -> str:
    return "n/a" if v is None else f"{v * scale:.1f}{unit}"


def summary(st: dict) -> str:
    """The closing line from the session's statistics (loads as %, latencies in ms)."""
    load, lat = st["callback_load"], st["latency_s"]
    return (f"stopped after {st['wall_s']:.1f} s: {st['frames']['applied']} frames, {st['underruns']} underruns, "
            f"callback load p99 {_fmt(load['p99'], 100, ' %')}, latency p99 {_fmt(lat['p99'], 1000, ' ms')}, "
            f"sensor lost {st['sensor_lost']} times, preset {st['preset']['end']}"
            + (f", encoder failed on {n} frames" if (n := st.get("errors", {}).get("encoder", 0)) else ""))


def check_live_outputs(args) -> None:
    """--record (and its sidecar), --stats, --belt-record and --record-grids declared against each other and every input (the
    source's file, --calib, --remote-script, --remote-map, a preset file): a clash is one line
    before the device opens; stale temporaries of a killed recording in those folders are removed."""
    from sonify.cli._common import declare_inputs
    from sonify.files import OutputSet, clean_stale, sidecar_path

    outs = OutputSet()
    declare_inputs(outs, args)
    src = args.source.partition(":")[2] if ":" in args.source else args.source
    if src and Path(src).exists():
        outs.input(src, "--source")
    if args.record:
        rec = outs.output(args.record, "--record", suffix=".wav")
        outs.output(sidecar_path(rec), f"the sidecar of --record {rec}")
    if args.stats:
        outs.output(args.stats, "--stats", suffix=".json")
    if args.belt_record:
        outs.output(args.belt_record, "--belt-record", suffix=".csv")
    if args.record_grids:
        outs.output(args.record_grids, "--record-grids", suffix=".npz")
    for folder in {p.parent for p in outs.outputs}:
        clean_stale(folder)


def fused_source(args, opts) -> dict:
    """With --depth/--range: the stereo --source opened here with its fusion (``source=`` for the
    session), after the options' own checks; without: nothing (the session opens the source)."""
    from sonify.cli._common import fusion_arg

    fusion = fusion_arg(args, args.fps)
    if fusion is None:
        return {}
    from sonify.inputs.live_source import StereoLiveSource
    from sonify.live.sources import parse_source

    opts.check()
    kind, target = parse_source(args.source)
    if kind == "scene" or (kind == "recording" and not Path(target).is_dir()):
        raise SonifyError(f"--source {args.source}: --depth/--range fuse with a stereo source only "
                          "(camera:, video:, pairs:, recording:DIR)")
    return {"source": StereoLiveSource(args.source, args.preset, list(args.overrides), args.calib, args.fps,
                                       args.duration, fusion=fusion)}


def run(args) -> int:
    from sonify.live.devices import list_devices
    from sonify.live.options import LiveOptions
    from sonify.live.session import run_live

    if args.list_devices:
        for line in list_devices() or ["no audio output devices"]:
            print(line)
        return 0
    if args.list_midi:
        from sonify.remote.ports import list_midi_inputs

        for line in list_midi_inputs() or ["no MIDI input ports"]:
            print(line)
        return 0
    if not args.source:
        raise SonifyError("sonify live needs --source SRC (camera:0, video:FILE, pairs:DIR, scene:FILE, recording:FILE)")
    check_live_outputs(args)
    opts = LiveOptions(source=args.source, preset=args.preset, overrides=args.overrides, midi=args.midi,
                       remote_map=args.remote_map, remote_script=args.remote_script, device=device_arg(args.device),
                       block=args.block, duration_s=args.duration, record=args.record, stats=args.stats,
                       fps=args.fps, timeout_s=args.timeout, calib=args.calib, belt_out=args.belt_out,
                       belt_record=args.belt_record, record_grids=args.record_grids,
                       allow_unpaced=args.allow_unpaced, realtime_workers=args.realtime_workers)

    def started(session) -> None:
        presets = ", ".join(f"{s.number} {s.name}" for s in session.slots)
        print(f"live: source {args.source}, device {session.device_name}, {session.sr} Hz, block {args.block}; "
              f"presets {presets}; starting with {session.slots[session.start].number}; Ctrl-C stops", flush=True)

    st = run_live(opts, on_start=started, **fused_source(args, opts))
    print(summary(st))
    if args.record:
        print(f"wrote {args.record}")
        print(f"wrote {Path(args.record).with_suffix('.json')} (sidecar)")
    if args.belt_record:
        print(f"wrote {args.belt_record} ({st['belt']['rows']} belt rows)")
    if args.record_grids:
        n = st["record_grids"]["frames"]
        print(f"wrote {args.record_grids} ({n} grids)" if n else
              f"{args.record_grids}: no frame was perceived; nothing written")
    if args.stats:
        print(f"wrote {args.stats}")
    return stop_status(st.get("signals") or [])


def stop_status(signals: list[str]) -> int:
    """The exit status after the files are written: 0 for the end of the run or one Ctrl-C (the
    documented way to stop); 128 + N, with ``sonify: interrupted``, when the last signal was
    SIGTERM, SIGHUP or SIGQUIT or a second one arrived (as every command exits on a signal)."""
    import signal

    if not signals or signals == ["SIGINT"]:
        return 0
    sys.stderr.write("sonify: interrupted\n")
    return 128 + int(signal.Signals[signals[-1]])
