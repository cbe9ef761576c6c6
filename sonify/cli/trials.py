"""``sonify trials``: make a full-factorial trial table (blocked or shuffled, seeded; one order per
participant), or check a table against its presets without rendering."""

from __future__ import annotations

from pathlib import Path

from sonify.cli._common import Parser, check_trial_inputs, declare_inputs, stimuli_options
from sonify.errors import SonifyError

NAME = "trials"


def register(sub) -> None:
    p = sub.add_parser(NAME, help="make or check trial tables")
    tsub = p.add_subparsers(dest="trials_command", metavar="ACTION", parser_class=Parser)
    m = tsub.add_parser("make", help="a full-factorial trial table, blocked or shuffled, seeded")
    m.add_argument("--factor", action="append", default=[], metavar="NAME=V1,V2,...",
                   help="a factor and its levels, e.g. distance_m=0.3,1,2,3 (repeatable)")
    m.add_argument("--const", action="append", default=[], metavar="NAME=VALUE",
                   help="a column with the same value in every trial, e.g. elevation_deg=0 (repeatable)")
    m.add_argument("--preset", default="visual-system", help="preset column unless a factor/const sets it (default %(default)s)")
    m.add_argument("--reps", type=int, default=1, help="repetitions of the factorial (default 1)")
    m.add_argument("--seed", type=int, default=None,
                   help="seed for the shuffle and the per-trial seeds (required with --shuffle/--shuffle-blocks; "
                        "blocked lists default to 0)")
    order = m.add_mutually_exclusive_group()
    order.add_argument("--shuffle", action="store_true", help="shuffle all trials")
    order.add_argument("--shuffle-blocks", action="store_true", help="keep repetitions as blocks, shuffle within each")
    who = m.add_mutually_exclusive_group()
    who.add_argument("--participants", type=int, metavar="N",
                     help="one table per participant P01..PN, OUT_P01.csv ...: each shuffled by the seed "
                          "rule (first 8 bytes of sha256('SEED:ID'), top bit cleared), the same stimuli for all")
    who.add_argument("--participant", metavar="ID", help="the table of one participant ID (same seed rule)")
    m.add_argument("--prefix", default="t", help="trial_id prefix (default t)")
    m.add_argument("-o", "--out", required=True, help="output table (.csv)")
    c = tsub.add_parser("check", help="check a trial table against its presets without rendering")
    c.add_argument("table", help="the trial table (.csv) to check")
    c.add_argument("--calibration", help="headphone calibration JSON (default: none, levels in dBFS only)")
    c.add_argument("--ceiling-spl", type=float, default=80.0,
                   help="refuse stimuli whose LAFmax in either ear exceeds this, dB(A), as sonify stimuli "
                        "(default %(default)g)")
    e = tsub.add_parser("export", help="a conditions file PsychoPy and jsPsych load as it is")
    e.add_argument("table", help="the trial table (.csv) the stimuli were rendered from")
    e.add_argument("--psychopy", action="store_true",
                   help="the format: plain headers (meta.rep -> meta_rep), one row per trial, sound_file (required)")
    e.add_argument("--stimuli", help="the folder the table was rendered into (default: the conditions file's folder)")
    e.add_argument("-o", "--out", required=True, help="the conditions file (.csv)")


def parse_const(text: str) -> tuple[str, str]:
    """--const NAME=VALUE -> (NAME, VALUE), both stripped and non-empty."""
    k, sep, v = text.partition("=")
    if not sep or not k.strip() or not v.strip():
        raise SonifyError(f"--const {text!r}: expected NAME=VALUE")
    return k.strip(), v.strip()


def order_of(args) -> str:
    """The trial order the flags ask for: shuffled, shuffled-blocks or blocked (the default)."""
    return "shuffled" if args.shuffle else "shuffled-blocks" if args.shuffle_blocks else "blocked"


def run_make(args) -> int:
    from sonify.experiments.trials import make_trials, parse_factor, participant_ids, rows_to_csv
    from sonify.files import OutputSet

    outs = OutputSet()
    declare_inputs(outs, args)
    if args.participants is None:
        out = outs.output(args.out, "the trial table", suffix=".csv")
    else:  # only the participants' tables are written, named after it
        out = Path(args.out)
    factors = [parse_factor(f) for f in args.factor]
    consts = [parse_const(text) for text in args.const]
    order = order_of(args)
    if args.seed is None and order != "blocked":
        raise SonifyError(f"--{'shuffle' if order == 'shuffled' else 'shuffle-blocks'} needs --seed N "
                          "(an unseeded shuffle would give every participant the same order)")
    seed = 0 if args.seed is None else args.seed
    if args.participants is not None:
        ids = participant_ids(args.participants)
        stem = out.name[: -len(out.suffix)] if out.suffix else out.name
        targets = [(pid, outs.output(out.with_name(f"{stem}_{pid}{out.suffix}"), f"the table of {pid}", suffix=".csv"))
                   for pid in ids]
    else:
        targets = [(args.participant, out)]
    tables = [(path, make_trials(factors, reps=args.reps, seed=seed, order=order, constants=consts,
                                 preset=args.preset, prefix=args.prefix, participant=pid)) for pid, path in targets]
    with outs:
        for path, (header, rows) in tables:
            outs.write_text(path, rows_to_csv(header, rows))
    n = len(tables[0][1][1])
    who = "" if targets[0][0] is None else f", {len(targets)} participant{'s' * (len(targets) > 1)}"
    where = out if args.participants is None else f"{len(tables)} tables {tables[0][0].name} .. {tables[-1][0].name}"
    print(f"wrote {where} ({n} trials: {' x '.join(str(len(v)) for _, v in factors)} x {args.reps} reps, "
          f"{order}, seed {seed}{who})")
    return 0


def run_check(args) -> int:
    """Every bad row on its own line (stderr), then one summary line and exit 2 (a single bad row:
    just its one-line error); else ``ok:``. Every refusal ``stimuli`` would make is predicted,
    those it makes after rendering too (the LAFmax ceiling, digital silence without
    ``expect_silence``): each distinct stimulus is rendered in memory once, nothing written."""
    import re
    import sys

    from sonify.experiments.prepare import prepare
    from sonify.experiments.rendering import predict_refusals
    from sonify.experiments.trials import check_table

    opts = stimuli_options(args, ".")
    parsed, errors = check_table(args.table)
    total, good = len(parsed) + len(errors), []
    for t in parsed:
        try:
            p = prepare(t, opts)
            check_trial_inputs([t])  # every scene, grid, pair and calibration stimuli will open
        except SonifyError as e:
            errors.append(str(e))
            continue
        good.append(p)
    # what stimuli refuses only once it has rendered (the ceiling, silence): rendered in memory here
    refused = predict_refusals(good, opts)
    errors += refused
    good = good[: len(good) - len(refused)]
    if len(errors) == 1:  # one bad row: the usual one-line error
        raise SonifyError(errors[0])
    if errors:
        row = lambda line: int(m.group(1)) if (m := re.search(r" row (\d+)", line)) else 0
        for line in sorted(errors, key=row):
            print(line, file=sys.stderr)
        raise SonifyError(f"{args.table}: {len(errors)} bad row{'s' * (len(errors) > 1)} of {total}")
    print(f"ok: {args.table} ({len(good)} trials)")
    return 0


def run_export(args) -> int:
    """``trials export --psychopy``: the table's rows under plain headers with each WAV's path
    (sonify.experiments.export), checked first (as ``stimuli`` would read it)."""
    from sonify.experiments.export import conditions_csv
    from sonify.experiments.trials import parse_table, read_rows
    from sonify.files import OutputSet

    if not args.psychopy:
        raise SonifyError("sonify trials export needs a format: --psychopy (a conditions file PsychoPy and jsPsych load)")
    outs = OutputSet()
    declare_inputs(outs, args)
    out = outs.output(args.out, "the conditions file", suffix=".csv")
    parse_table(args.table)  # a table stimuli would refuse is not exported
    header, rows = read_rows(args.table)
    stimuli = Path(args.stimuli) if args.stimuli else Path(out).parent
    text = conditions_csv(Path(args.table), rows, header, stimuli, Path(out))
    with outs:
        outs.write_text(out, text)
    print(f"wrote {out} ({len(rows)} trials, {len(header) + 1} columns, sounds in {stimuli})")
    return 0


def run(args) -> int:
    if args.trials_command == "export":
        return run_export(args)
    if args.trials_command == "make":
        return run_make(args)
    if args.trials_command == "check":
        return run_check(args)
    raise SonifyError("sonify trials needs an action: make, check or export")
