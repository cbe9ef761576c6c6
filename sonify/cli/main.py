"""The ``sonify`` command line: the parser, assembled from one module per command, and ``main``.

Each command module (``sonify.cli.demo``, ``render``, ``grid``, ``calibrate``, ``live``,
``presets``, ``encoders``, ``stimuli``, ``trials``, ``bench``) has a ``NAME``, a
``register(subparsers)`` that adds its parser and a ``run(args)`` that returns the exit status.

Output is plain text, one line per fact, for screen readers. Errors a user can cause (a bad file,
a bad value, a missing device) print one line ``sonify: error: ...`` and exit with status 2, never
a traceback, and leave no partial output.
"""

from __future__ import annotations

import argparse
import sys

import sonify
from sonify.cli import bench, calibrate, demo, encoders, grid, live, presets, render, stimuli, trials
from sonify.cli._common import EXIT_USER_ERROR, Parser
from sonify.errors import SonifyError

#: The commands, in the order ``sonify --help`` lists them.
COMMANDS = {m.NAME: m for m in (demo, render, grid, calibrate, live, presets, encoders, stimuli, trials, bench)}


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="sonify", description="Stereo depth to sound and touch, live and offline.")
    parser.add_argument("--version", action="version", version=f"sonify {sonify.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for module in COMMANDS.values():
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.command:
        parser.print_help()
        return EXIT_USER_ERROR
    try:
        return COMMANDS[args.command].run(args)
    except SonifyError as e:
        sys.stderr.write(f"sonify: error: {e}\n")
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        sys.stderr.write("sonify: interrupted\n")
        return 130
    except BrokenPipeError:  # output piped into head & co.: not an error
        sys.stderr.close()
        return 0


if __name__ == "__main__":  # python -m sonify.cli.main
    raise SystemExit(main())
