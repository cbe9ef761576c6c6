"""``sonify stimuli``: render a trial table (or a shipped battery) to calibrated stimulus WAVs, with
a manifest, optional pictures and a contact sheet; unchanged trials are not rendered again."""

from __future__ import annotations

from pathlib import Path

from sonify.cli._common import add_budget_option, check_out, check_trial_inputs, plan_stimuli, stimuli_options
from sonify.cli.progress import add_quiet_option
from sonify.errors import SonifyError

NAME = "stimuli"


def register(sub) -> None:
    p = sub.add_parser(NAME, help="render a trial table (or a shipped battery) to calibrated stimulus WAVs")
    p.add_argument("table", nargs="*", help="trial table (.csv); see sonify.experiments.trials for the columns. "
                   "Several tables (e.g. the participants' trials_P01.csv ...) go to DIR/STEM/ each, every "
                   "distinct stimulus rendered once for all of them")
    p.add_argument("-o", "--out", help="output folder (created if missing; required)")
    p.add_argument("--battery", help="a shipped battery instead of a table; 'list' lists them (default: none)")
    p.add_argument("--jobs", type=int, default=1, help="parallel rendering processes (default %(default)s)")
    p.add_argument("--calibration", help="headphone calibration JSON (dB SPL at 0 dBFS per channel; default: "
                                         "none, levels in dBFS only)")
    p.add_argument("--ceiling-spl", type=float, default=80.0,
                   help="refuse stimuli whose LAFmax in either ear exceeds this, dB(A) (default %(default)g: "
                        "ITU-T H.870, 40 h/week)")
    p.add_argument("--subtype", default="FLOAT", choices=("FLOAT", "PCM_24"), help="WAV sample format (default %(default)s)")
    p.add_argument("--png", action="store_true", help="also draw each trial's grid and cue map to ID.png")
    p.add_argument("--sheet", help="contact sheet PNG of the batch (over 25 trials: pages NAME-p01.png, NAME-p02.png, "
                                   "...; default: none)")
    p.add_argument("--progress", default="auto", choices=("auto", "bar", "plain", "none"),
                   help="stderr progress: a text bar, plain (one line per trial, for screen readers) or none "
                        "(default %(default)s: the bar on a terminal, else plain)")
    p.add_argument("--limit", type=int, default=None, help="only the first N trials of the table (default: all)")
    p.add_argument("--force", action="store_true", help="render every trial, even unchanged ones")
    p.add_argument("--prune", action="store_true",
                   help="remove the files of trials no longer in the table (else they are listed at the end); "
                        "their count is confirmed first: with --yes, or typed at the prompt")
    p.add_argument("--yes", action="store_true",
                   help="with --prune: remove those files without asking (without a terminal --prune needs it)")
    add_budget_option(p)
    add_quiet_option(p)


def check_args(args) -> None:
    """The argument combinations refused before anything is read: table(s) xor battery, -o, --sheet."""
    if isinstance(args.table, str):  # one table given programmatically
        args.table = [args.table]
    args.table = list(args.table or [])
    if bool(args.table) == bool(args.battery):
        raise SonifyError("sonify stimuli needs a trial table or --battery NAME (not both)")
    if getattr(args, "yes", False) and not getattr(args, "prune", False):
        raise SonifyError("--yes confirms --prune: give both, or neither")
    if not args.out:
        raise SonifyError("sonify stimuli needs -o DIR (the output folder)")
    if args.sheet and len(args.table) > 1:
        raise SonifyError("--sheet draws one table; with several tables run it on each table's folder alone")
    if args.sheet and Path(args.sheet).parent.resolve() != Path(args.out).resolve():
        check_out(args.sheet, ".png", "--sheet")
    elif args.sheet and not args.sheet.lower().endswith(".png"):
        raise SonifyError(f"{args.sheet}: --sheet must end in .png")


def folders(tables: list[str], out: str) -> list[tuple[str | None, Path]]:
    """(table, its output folder): ``-o DIR`` itself for one table (or a battery), ``DIR/STEM`` for
    each of several tables, whose file names (stems) must then differ."""
    if len(tables) <= 1:
        return [(tables[0] if tables else None, Path(out))]
    seen: dict[str, str] = {}
    for t in tables:
        stem = Path(t).stem
        if stem in seen:
            raise SonifyError(f"{t}: has the same name as {seen[stem]}; with several tables each goes to "
                              f"{out}/NAME/, so their names must differ")
        seen[stem] = t
    return [(t, Path(out) / Path(t).stem) for t in tables]


def run(args) -> int:
    from sonify.experiments.batch import load_trials, run_batches
    from sonify.experiments.batteries import describe_batteries

    if args.battery == "list":
        for line in describe_batteries():
            print(line)
        return 0
    check_args(args)
    parts, names = [], []
    for table, out in folders(args.table, args.out):
        opts = stimuli_options(args, out)
        trials, name = load_trials(table, args.battery, args.limit)
        plan_stimuli(trials, out, png=args.png, sheet=args.sheet, args=args)
        check_trial_inputs(trials)
        parts.append((trials, opts))
        names.append(name)
    name = names[0] if len(names) == 1 else f"{len(names)} tables"
    res = run_batches(parts, jobs=args.jobs, progress="none" if args.quiet else args.progress,
                      sheet=Path(args.sheet) if args.sheet else None, title=f"sonify stimuli: {name}")
    cal = "uncalibrated (dBFS only)" if opts.calibration is None else \
        f"calibrated, ceiling LAFmax {opts.ceiling_spl:g} dB(A) per ear"
    limited = sum(1 for r in res.rows if r["limited_blocks"])
    where = res.manifest if not res.parts else f"{len(res.parts)} manifests {res.parts[0].manifest} .."
    print(f"{res.total} trials from {name}: {res.rendered} rendered, {res.unchanged} unchanged, "
          f"{len(res.failures)} failed ({res.renders} distinct stimuli rendered, each once); {cal}; "
          f"{limited} touched the limiter; manifest {where} ({res.seconds:.1f} s)")
    if res.failures:
        raise SonifyError(f"{len(res.failures)} of {res.total} trials failed, nothing of them written (the other "
                          f"trials and the manifest are in {args.out}); first: {res.failures[0]}")
    return 0
