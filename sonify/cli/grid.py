"""``sonify grid``: the front end only; writes the DepthGrid(s) of an input as .npz (a sequence
when there are frames) and, on request, a picture of the input, disparity, ground and grid."""

from __future__ import annotations

from sonify.cli._common import (add_fusion_options, add_stereo_options, check_budgets, check_input, declare_inputs,
                                fusion_arg, input_args, resolve_preset)
from sonify.cli.progress import Progress, add_quiet_option
from sonify.cli.render import FPS

NAME = "grid"


def register(sub) -> None:
    p = sub.add_parser(NAME, help="front end only: write the DepthGrid(s) of an input as .npz")
    p.add_argument("input", nargs="?", help="as for render")
    p.add_argument("-o", "--out", required=True, help="output grid file (.npz); a sequence when there are frames")
    p.add_argument("--png", default=None, help="also draw the input, disparity, ground and grid to this PNG "
                                               "(default: none)")
    p.add_argument("--preset", default="visual-system",
                   help="preset whose [grid], [camera], [frontend] apply (default %(default)s)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override one preset value, e.g. --set grid.rows=12 (repeatable; default none)")
    p.add_argument("--fps", type=float, default=FPS,
                   help="frames per second of scene inputs and pair directories (default %(default)g)")
    p.add_argument("--duration", type=float, default=None, help="seconds of input to process (default: all of it)")
    add_stereo_options(p)
    add_fusion_options(p)
    add_quiet_option(p)


def summary(grids) -> str:
    """What was written: how many grids, their shape and field of view, the last one's cell counts."""
    g = grids[-1]
    return (f"{len(grids)} grid{'s' if len(grids) != 1 else ''} of {g.rows}x{g.cols}, "
            f"fov {g.hfov_deg:.1f}x{g.vfov_deg:.1f} deg; last: {int(g.obstacle.sum())} obstacle, "
            f"{int(g.free.sum())} free, {int(g.unknown.sum())} unknown, {int(g.mask('hole').sum())} hole cells")


def run(args) -> int:
    from sonify.cues import Cues
    from sonify.files import OutputSet
    from sonify.grid import save_grids
    from sonify.limits import check_picture
    from sonify.inputs.open import open_input
    from sonify.render.picture import draw_snapshots, write_png

    outs = OutputSet()
    declare_inputs(outs, args)
    out = outs.output(args.out, "the output grid file", suffix=".npz")
    png = outs.output(args.png, "--png", suffix=".png") if args.png else None
    resolved = resolve_preset(args.preset, args.overrides)
    spec, kw = input_args(args)
    check_input(spec)
    timeline = open_input(spec, resolved, fps=args.fps, duration_s=args.duration,
                          fusion=fusion_arg(args, args.fps), **kw)
    check_budgets(timeline, resolved, png=False)
    if timeline.frames is None:  # every grid is held until the .npz is written: bounded before the first
        import math

        from sonify.limits import check_grid_sequence

        check_grid_sequence(math.ceil(timeline.duration_s * timeline.fps - 1e-9),
                            (resolved.grid.rows, resolved.grid.cols), f"{spec} at {timeline.fps:g} fps")
    if png is not None:
        check_picture(timeline.frames[0].shape if timeline.frames else (resolved.grid.rows, resolved.grid.cols), 1)
    if timeline.frames is not None:
        grids = timeline.frames
    else:  # gridding a scene or matching stereo frames can take minutes: frames made, on stderr
        import math

        total = math.ceil(timeline.duration_s * timeline.fps - 1e-9)
        with Progress("grid", total, "frames", quiet=args.quiet) as progress:
            grids = list(progress.iterate(timeline.grids()))
    with outs:
        save_grids(outs.temp(out), grids)
        if png is not None:
            g = grids[-1]
            if timeline.frontend is not None and timeline.frontend.last is not None:
                import dataclasses

                from sonify import stereo

                # the grid panel shows the grid written to the .npz: with --depth/--range that is
                # the fused one (the front end's own result holds stereo's grid alone)
                stereo.save_png(dataclasses.replace(timeline.frontend.last, grid=g), outs.temp(png))
            else:
                write_png(outs.temp(png), draw_snapshots([(g, Cues(g.t))], title=f"{spec}: grid at t = {g.t:.2f} s"))
    print(f"wrote {out} ({summary(grids)})")
    if png is not None:
        print(f"wrote {png}")
    return 0
