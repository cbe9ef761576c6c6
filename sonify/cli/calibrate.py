"""``sonify calibrate``: stereo calibration from chessboard views, written as CALIB.json."""

from __future__ import annotations

import math
import re

from sonify.cli._common import declare_inputs
from sonify.cli.progress import Progress, add_quiet_option
from sonify.errors import SonifyError

NAME = "calibrate"


def register(sub) -> None:
    p = sub.add_parser(NAME, help="stereo calibration from chessboard views -> CALIB.json")
    p.add_argument("--left", nargs="+", required=True, metavar="IMAGE", help="left views, in order")
    p.add_argument("--right", nargs="+", required=True, metavar="IMAGE", help="right views, same order")
    p.add_argument("--pattern", default="9x6", help="inner corners per row x per column (default %(default)s)")
    p.add_argument("--square-mm", type=float, default=25.0, help="chessboard square size in mm (default %(default)g)")
    p.add_argument("-o", "--out", required=True, help="output calibration JSON")
    add_quiet_option(p)


def parse_pattern(text: str) -> tuple[int, int]:
    """'9x6' -> (9, 6): inner corners per row and per column of the chessboard."""
    m = re.fullmatch(r"(\d+)x(\d+)", text.strip())
    if not m:
        raise SonifyError(f"--pattern {text!r} is not allowed: must be COLSxROWS of inner corners, e.g. 9x6")
    from sonify.limits import check_pattern

    cols, rows = int(m.group(1)), int(m.group(2))
    check_pattern(cols, rows)
    return cols, rows


def run(args) -> int:
    from sonify import stereo
    from sonify.files import OutputSet

    pattern = parse_pattern(args.pattern)
    if len(args.left) != len(args.right):
        raise SonifyError(f"--left has {len(args.left)} images but --right has {len(args.right)}: they pair in order")
    outs = OutputSet()
    declare_inputs(outs, args)
    out = outs.output(args.out, "the calibration file", suffix=".json")
    if not (math.isfinite(args.square_mm) and 0 < args.square_mm <= 1000):
        raise SonifyError(f"--square-mm {args.square_mm} is not allowed: must be > 0 and <= 1000")
    with Progress("calibrate", len(args.left), "pairs searched", quiet=args.quiet) as progress:
        cal = stereo.calibrate(args.left, args.right, pattern=pattern, square_mm=args.square_mm,
                               on_pair=progress.update)
    with outs:
        cal.save(outs.temp(out))
    print(f"wrote {out}: {cal.summary()}")
    return 0
