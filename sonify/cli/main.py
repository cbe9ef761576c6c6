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
import contextlib
import errno
import os
import sys
import traceback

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
    """Run one command; returns the exit status: 0 done, 2 an error the user can fix (one line
    ``sonify: error: ...``), 1 an environment error they cannot (one line) or a bug (traceback and
    a request to report it), 128 + N for signal N (130 for Ctrl-C)."""
    for stream in (sys.stdout, sys.stderr):  # file names that are not UTF-8 must not crash a print
        with contextlib.suppress(AttributeError, ValueError):
            stream.reconfigure(errors="backslashreplace")
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.command:
        parser.print_help()
        return EXIT_USER_ERROR
    from sonify import guard, interrupts

    guard.set_offline_budget(getattr(args, "encoder_budget_ms", guard.DEFAULT_BUDGET_MS))
    try:
        with interrupts.raising():  # TERM, INT, HUP, QUIT: unwind (temporaries removed), exit 128 + N
            return COMMANDS[args.command].run(args)
    except SonifyError as e:
        return _one_line(e, EXIT_USER_ERROR)
    except KeyboardInterrupt as e:
        sys.stderr.write("sonify: interrupted\n")
        return 128 + getattr(e, "signum", 2)
    except BrokenPipeError:  # output piped into head & co.: not an error
        with contextlib.suppress(OSError):
            sys.stderr.close()
        return 0
    except OSError as e:
        return _one_line(os_error_line(e), EXIT_USER_ERROR if e.errno in USER_ERRNOS else 1)
    except MemoryError as e:
        return _one_line(os_error_line(e), EXIT_USER_ERROR)
    except RecursionError:
        traceback.print_exc(limit=-8)
        return _bug()
    except Exception as e:
        if type(e).__name__ == "LibsndfileError":  # soundfile's, not imported here (it loads libsndfile)
            return _one_line(str(e), EXIT_USER_ERROR)
        traceback.print_exc()
        return _bug()


def _one_line(message, status: int) -> int:
    text = " ".join(str(message).split()) or "unknown error"
    sys.stderr.write(f"sonify: error: {text}\n")
    return status


def _bug() -> int:
    sys.stderr.write(f"sonify: internal error (a bug in sonify {sonify.__version__}): please report it with "
                     "the command line and the lines above\n")
    return 1


def os_error_line(e: BaseException) -> str:
    """One line for an environment error: ``PATH: reason`` (both paths for a rename)."""
    if isinstance(e, OSError):
        reason = e.strerror or str(e) or type(e).__name__
        names = [n if isinstance(n, str) else os.fsdecode(n) if isinstance(n, bytes) else str(n)
                 for n in (e.filename, e.filename2) if n is not None]
        if names:
            return f"{' -> '.join(names)}: {reason}"
        return reason
    if isinstance(e, MemoryError):
        return "out of memory (try a shorter --duration or a smaller grid)"
    return str(e).strip() or type(e).__name__


#: errno values a user can fix (permissions, space, a wrong path): exit 2, like any user error.
USER_ERRNOS = frozenset(getattr(errno, n) for n in (
    "EACCES", "EPERM", "ENOSPC", "EDQUOT", "EROFS", "ENOENT", "ENOTDIR", "EISDIR", "EEXIST", "ENAMETOOLONG",
    "ELOOP", "EFBIG", "EXDEV", "ENOTEMPTY", "EBUSY", "ETXTBSY", "EMFILE", "ENFILE", "ENXIO", "ENODEV",
    "EINVAL", "ESPIPE") if hasattr(errno, n))


if __name__ == "__main__":  # python -m sonify.cli.main
    raise SystemExit(main())
