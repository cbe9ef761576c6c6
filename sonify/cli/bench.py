"""``sonify bench``: rendering speed against baselines measured in the same run (see sonify.bench.run).

When this process has the BLAS-slowing variables (sonify.bench.env), the command re-runs itself in
a child without them, on one thread, and the report says what was unset.
"""

from __future__ import annotations

import sys

from sonify.cli.progress import Progress, add_quiet_option

NAME = "bench"


def register(sub) -> None:
    p = sub.add_parser(NAME, help="measure rendering speed against naive baselines in the same run")
    p.add_argument("--json", action="store_true", help="print the results as JSON (default: plain text)")
    p.add_argument("--seconds", type=float, default=60.0,
                   help=f"length of the benchmark timeline, more than 0 and at most {MAX_SECONDS:.0f} s "
                        "(default %(default)g)")
    p.add_argument("--live", action="store_true",
                   help="also run live output for --seconds on a paced JACK dummy server and the ALSA null device "
                        "(default: not)")
    add_quiet_option(p)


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
            + (["--json"] if args.json else []) + (["--live"] if args.live else [])
            + (["--quiet"] if getattr(args, "quiet", False) else []))


#: Wall seconds of the benchmarks on the reference machine (2 shared cores, where the default run
#: took 117 s, measured again after the stimulus and render speed-ups; 8.6 minutes when these were
#: first set, so re-measure them when a section changes): the sections that do not depend on --seconds
#: (stimuli, render with its fixed 60 s / 600 s / 1 h sequences, front end, belts, encoders), and
#: per second of the audio section's timeline (the engine, the naive synthesiser, one render: 2.7 s for 60 s).
#: The [stimuli] section became issue 22's case (200 tones, 1 and 2 jobs and slab, each a fresh child, 3
#: rounds and a warm-up): about 40 s quiet against about 12 s before (124 s with the machine at load 6).
FIXED_S, PER_TIMELINE_S = 145.0, 0.05


def duration_text(seconds: float) -> str:
    """``about 9 minutes`` (whole minutes from 90 s, else seconds): read out as it is written."""
    return f"about {round(seconds / 60)} minutes" if seconds >= 90 else f"about {round(seconds)} seconds"


#: --live: real-time runs of --seconds each (JACK dummy: the scene, stereo pairs quiet and loaded;
#: ALSA null: the scene), and the set-up around them (the pairs rendered, about 4 s; servers);
#: then the floor (a do-nothing client quiet and loaded) of min(--seconds, LIVE_FLOOR_S) each
LIVE_RUNS = 4
LIVE_SETUP_S = 9.0
LIVE_FLOOR_S = 30.0


def estimate_s(seconds: float, live: bool) -> float:
    """About how long ``sonify bench`` runs (wall s): the fixed sections, the audio timeline and,
    with --live, :data:`LIVE_RUNS` live runs of ``seconds`` each in real time plus their set-up
    and the two floor runs."""
    floor = 2 * (min(seconds, LIVE_FLOOR_S) + 1.0)
    return FIXED_S + PER_TIMELINE_S * seconds + (LIVE_RUNS * seconds + LIVE_SETUP_S + floor if live else 0)


def run(args) -> int:
    from sonify.bench.env import CHILD_FLAG, UNSET_NOTE, clean_env, needs_clean_rerun

    check_seconds(args.seconds)
    if not args.quiet and not needs_clean_rerun():  # said once, in the process that measures
        sys.stderr.write(f"bench: runs {duration_text(estimate_s(args.seconds, args.live))} on 2 cores "
                         f"({7 if args.live else 6} benchmarks, a {args.seconds:g} s timeline); --quiet hides "
                         "the progress\n")
        sys.stderr.flush()
    if needs_clean_rerun():
        # These variables are read when numpy loads its BLAS: re-run this command without them,
        # on one thread, and say so in the output.
        import subprocess

        env, unset = clean_env()
        env.update({CHILD_FLAG: "1", UNSET_NOTE: " and ".join(unset), "OPENBLAS_NUM_THREADS": "1",
                    "OMP_NUM_THREADS": "1"})
        return subprocess.call(child_command(args), env=env)
    import json

    from sonify.bench.run import format_results, run_all

    progress = Progress("bench", 7 if args.live else 6, "benchmarks done", quiet=args.quiet)

    def stage(name: str, n: int, total: int) -> None:
        progress.what = f"bench, running {name}"
        progress.update(n - 1)

    with progress:
        results = run_all(seconds=args.seconds, live=args.live, on_stage=stage)
    print(json.dumps(results, indent=2) if args.json else format_results(results))
    return 0
