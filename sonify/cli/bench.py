"""``sonify bench``: rendering speed against baselines measured in the same run (see sonify.bench.run).

When this process has the BLAS-slowing variables (sonify.bench.env), the command re-runs itself in
a child without them, on one thread, and the report says what was unset.
"""

from __future__ import annotations

import sys

NAME = "bench"


def register(sub) -> None:
    p = sub.add_parser(NAME, help="measure rendering speed against naive baselines in the same run")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--seconds", type=float, default=60.0,
                   help=f"length of the benchmark timeline, more than 0 and at most {MAX_SECONDS:.0f} s (default 60)")
    p.add_argument("--live", action="store_true",
                   help="also run live output for --seconds on a paced JACK dummy server and the ALSA null device")


#: Longest benchmark timeline (s): a budget, not a measurement; one hour already takes hours to run.
MAX_SECONDS = 3600.0


def check_seconds(value: float) -> float:
    """--seconds if finite, > 0 and at most MAX_SECONDS; else a one-line ParameterError."""
    import math

    from sonify.errors import ParameterError

    if not (math.isfinite(value) and 0 < value <= MAX_SECONDS):
        raise ParameterError(f"--seconds {value} is not allowed: must be a number of seconds more than 0 "
                             f"and at most {MAX_SECONDS:.0f}")
    return value


def child_command(args) -> list[str]:
    """The same ``sonify bench`` command line, for the clean child process."""
    return ([sys.executable, "-m", "sonify", "bench", "--seconds", str(args.seconds)]
            + (["--json"] if args.json else []) + (["--live"] if args.live else []))


def run(args) -> int:
    from sonify.bench.env import CHILD_FLAG, UNSET_NOTE, clean_env, needs_clean_rerun

    check_seconds(args.seconds)
    if needs_clean_rerun():
        # These variables are read when numpy loads its BLAS: re-run this command without them,
        # on one thread, and say so in the output.
        import subprocess

        env, unset = clean_env()
        env.update({CHILD_FLAG: "1", UNSET_NOTE: " and ".join(unset), "OPENBLAS_NUM_THREADS": "1",
                    "OMP_NUM_THREADS": "1"})
        return subprocess.call(child_command(args), env=env)
    import json

    from sonify.bench.run import format_results, plan, run_all

    print(plan(args.seconds, args.live), file=sys.stderr, flush=True)
    results = run_all(seconds=args.seconds, live=args.live)
    print(json.dumps(results, indent=2) if args.json else format_results(results))
    return 0
