"""What several commands share: the one-line-error parser, the stereo and render options, turning
INPUT or --left/--right into an input, output path checks, and writing and reporting a render.

Output text is plain, one fact per line, for screen readers. Heavy imports stay inside the
functions so that ``sonify --help`` and argument errors answer at once.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sonify.errors import SonifyError

#: Exit status of every error a user can cause (a bad file, a bad value, a missing device).
EXIT_USER_ERROR = 2


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (argparse's own prints the usage block too)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see {self.prog} --help)\n")
        raise SystemExit(EXIT_USER_ERROR)


def add_stereo_options(p: argparse.ArgumentParser) -> None:
    """--left/--right (one stereo pair instead of INPUT) and --calib."""
    p.add_argument("--left", default=None, metavar="IMAGE", help="left image of one stereo pair (with --right)")
    p.add_argument("--right", default=None, metavar="IMAGE", help="right image of one stereo pair (with --left)")
    p.add_argument("--calib", default=None, metavar="CALIB.json", help="stereo calibration for stereo inputs")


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


def resolve_preset(preset_name: str, overrides: list[str]):
    """The named (or file) preset with ``--set`` overrides, every section checked."""
    from sonify.pipeline import resolve
    from sonify.preset import load_preset

    return resolve(load_preset(preset_name).with_overrides(overrides))


def check_out(path: str, suffix: str, what: str) -> Path:
    """``path`` as a Path, if it ends in ``suffix`` (any case) and its folder exists."""
    out = Path(path)
    if out.suffix.lower() != suffix:
        raise SonifyError(f"{path}: {what} must end in {suffix}")
    if not out.parent.is_dir():
        raise SonifyError(f"{path}: output folder {out.parent} does not exist")
    return out


def write_outputs(result, resolved, out_wav: Path, subtype: str, png: str | None, title: str,
                  belt_csv: str | None = None, belt_wav: str | None = None) -> None:
    """Check that every requested output can be made, then write them (each atomically)."""
    from sonify.audio.wav import write_wav
    from sonify.render.picture import draw_snapshots, write_png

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


def report(result, out: Path, png: str | None) -> None:
    """The lines saying what a render wrote: the WAV (duration, rate, peak, frames, events), its sidecar, the PNG."""
    sc = result.sidecar
    peak = "silent" if sc["peak_dbfs"] is None else f"peak {sc['peak_dbfs']:.1f} dBFS"
    print(f"wrote {out} ({sc['duration_s']:.2f} s, {sc['sample_rate']} Hz, {peak}, "
          f"{sc['frames']} frames, {len(sc['events'])} events)")
    print(f"wrote {out.with_suffix('.json')} (sidecar)")
    if png:
        print(f"wrote {png}")


def stimuli_options(args, out: str):
    """experiments Options from --calibration, --ceiling-spl (and --subtype, --png, --force when given)."""
    from sonify.experiments.levels import check_ceiling, load_calibration
    from sonify.experiments.prepare import Options

    cal = load_calibration(args.calibration) if args.calibration else None
    return Options(out_dir=Path(out), calibration=cal, ceiling_spl=check_ceiling(args.ceiling_spl),
                   subtype=getattr(args, "subtype", "FLOAT"), png=getattr(args, "png", False),
                   force=getattr(args, "force", False))
