"""The process environment the benchmarks run in: which variables slow numpy's BLAS, and a child
environment without them.

On some machines ``OPENBLAS_CORETYPE`` and ``OPENBLAS_L2_SIZE`` are set to values that make numpy's
BLAS 3-4x slower. They are read once, when numpy loads its BLAS, so they cannot be undone inside a
running process: ``sonify bench`` re-runs itself in a child without them, on one BLAS thread (it
does so also where they are unset but BLAS would use more than one thread), and the live
benchmark starts its ``sonify live`` children the same way. Either way the report says what was unset.

This module imports nothing of ours: every benchmark module (and the CLI) may use it.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping

#: Environment variables that slow numpy's BLAS 3-4x when set (read when numpy loads).
BLAS_SLOWDOWN_VARS = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")

#: Set in the re-run child of ``sonify bench`` so it does not re-run itself again.
CHILD_FLAG = "SONIFY_BENCH_CHILD"
#: Set in that child to the names that were unset (" and "-joined), for the report.
UNSET_NOTE = "SONIFY_BENCH_UNSET"

#: The folder that holds the ``sonify`` package (a source checkout's root, or site-packages).
PACKAGE_ROOT = Path(__file__).resolve().parents[2]


def slowdown_vars(environ: Mapping[str, str] | None = None) -> list[str]:
    """The BLAS-slowing variables set in ``environ`` (default: this process), in a fixed order."""
    environ = os.environ if environ is None else environ
    return [v for v in BLAS_SLOWDOWN_VARS if v in environ]


def needs_clean_rerun(environ: Mapping[str, str] | None = None) -> bool:
    """True when this process is not already the clean child and has a BLAS-slowing variable or
    BLAS threads other than one: every benchmark measures at one thread, its ``sonify render``
    children as much as its in-process baselines (a multi-threaded BLAS on the small products of
    the audio engine, on a busy 2-core machine, ran the engine-alone baseline 2.6x slower than
    the same engine in a one-thread child and made the end-to-end ratio meaningless)."""
    environ = os.environ if environ is None else environ
    if environ.get(CHILD_FLAG):
        return False
    return bool(slowdown_vars(environ)) or environ.get("OPENBLAS_NUM_THREADS") != "1"


def clean_env(environ: Mapping[str, str] | None = None, *, pythonpath: bool = False,
              **extra: str) -> tuple[dict[str, str], list[str]]:
    """(a copy of ``environ`` without the BLAS-slowing variables plus ``extra``, the names removed).

    ``pythonpath=True`` puts :data:`PACKAGE_ROOT` first on ``PYTHONPATH`` so that a child
    ``python -m sonify`` imports this very copy of the package, installed or not.
    """
    environ = os.environ if environ is None else environ
    unset = slowdown_vars(environ)
    env = {k: v for k, v in environ.items() if k not in BLAS_SLOWDOWN_VARS}
    if pythonpath:
        root = str(PACKAGE_ROOT)
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.update(extra)
    return env, unset
