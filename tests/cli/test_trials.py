"""`sonify trials`: the make/check sub-actions, their flags, --const parsing, the trial order the
flags choose, and the one-line errors."""

import pytest

from sonify.cli.main import build_parser
from sonify.cli.trials import order_of, parse_const
from sonify.errors import SonifyError


def test_make_flags():
    a = build_parser().parse_args(["trials", "make", "--factor", "distance_m=1,2", "--factor", "azimuth_deg=0,30",
                                   "--const", "elevation_deg=0", "--reps", "3", "--seed", "9", "--shuffle-blocks",
                                   "--prefix", "x", "--preset", "default", "-o", "t.csv"])
    assert a.trials_command == "make" and a.factor == ["distance_m=1,2", "azimuth_deg=0,30"]
    assert (a.const, a.reps, a.seed, a.prefix, a.preset, a.out) == (["elevation_deg=0"], 3, 9, "x", "default", "t.csv")
    assert order_of(a) == "shuffled-blocks"


def test_check_flags():
    a = build_parser().parse_args(["trials", "check", "t.csv", "--ceiling-spl", "70"])
    assert (a.trials_command, a.table, a.calibration, a.ceiling_spl) == ("check", "t.csv", None, 70.0)


@pytest.mark.parametrize("flags, order", [([], "blocked"), (["--shuffle"], "shuffled"),
                                          (["--shuffle-blocks"], "shuffled-blocks")])
def test_order(flags, order):
    assert order_of(build_parser().parse_args(["trials", "make", "-o", "t.csv", *flags])) == order


def test_shuffle_flags_exclude_each_other(capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["trials", "make", "-o", "t.csv", "--shuffle", "--shuffle-blocks"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and len(err.splitlines()) == 1 and "not allowed with argument" in err
    assert err.startswith("sonify trials make: error: ")


@pytest.mark.parametrize("text, pair", [("elevation_deg=0", ("elevation_deg", "0")), (" a = b ", ("a", "b")),
                                        ("k=v=w", ("k", "v=w"))])
def test_parse_const(text, pair):
    assert parse_const(text) == pair


@pytest.mark.parametrize("text", ["novalue", "=1", "k=", " = "])
def test_parse_const_errors(text):
    with pytest.raises(SonifyError) as e:
        parse_const(text)
    assert str(e.value) == f"--const {text!r}: expected NAME=VALUE"


def test_no_action(run_cli):
    assert run_cli("trials") == (2, "", "sonify: error: sonify trials needs an action: make, check or export\n")


@pytest.mark.parametrize("argv, needle", [
    (["make", "-o", "{d}/t.tsv"], "{d}/t.tsv: the trial table must end in .csv"),
    (["make", "-o", "{d}/t.csv", "--const", "x"], "--const 'x': expected NAME=VALUE"),
    (["make", "-o", "{d}/t.csv", "--factor", "distance_m"], "--factor 'distance_m': expected NAME=V1,V2,..."),
    (["check", "{d}/missing.csv"], "missing.csv"),
])
def test_user_errors_nothing_written(run_cli, tmp_path, argv, needle):
    code, out, err = run_cli("trials", *[a.format(d=tmp_path) for a in argv])
    assert code == 2 and out == "" and len(err.splitlines()) == 1 and needle.format(d=tmp_path) in err
    assert list(tmp_path.iterdir()) == []


def test_make_writes_the_table(run_cli, tmp_path):
    code, out, err = run_cli("trials", "make", "--factor", "distance_m=1,2,3", "--reps", "2", "--shuffle",
                             "--seed", "4", "-o", tmp_path / "t.csv")
    assert code == 0 and err == ""
    assert out == f"wrote {tmp_path / 't.csv'} (6 trials: 3 x 2 reps, shuffled, seed 4)\n"
    assert len((tmp_path / "t.csv").read_text().splitlines()) == 7


@pytest.mark.parametrize("flag", ["--shuffle", "--shuffle-blocks"])
def test_a_shuffle_without_a_seed_is_an_error(run_cli, tmp_path, flag):
    code, out, err = run_cli("trials", "make", "--factor", "distance_m=1,2,3", flag, "-o", tmp_path / "t.csv")
    assert code == 2 and out == "" and len(err.splitlines()) == 1 and f"{flag} needs --seed" in err
    assert list(tmp_path.iterdir()) == []


def test_participants_get_one_table_each(run_cli, tmp_path):
    argv = ["trials", "make", "--factor", "distance_m=1,2,3,4", "--factor", "azimuth_deg=-30,0,30", "--shuffle",
            "--seed", "4"]
    code, out, err = run_cli(*argv, "--participants", "3", "-o", tmp_path / "order.csv")
    assert code == 0 and err == ""
    assert out == "wrote 3 tables order_P01.csv .. order_P03.csv (12 trials: 4 x 3 x 1 reps, shuffled, seed 4, 3 participants)\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["order_P01.csv", "order_P02.csv", "order_P03.csv"]
    tables = [(tmp_path / f"order_P0{i}.csv").read_text() for i in (1, 2, 3)]
    assert len(set(tables)) == 3
    code, _, _ = run_cli(*argv, "--participant", "P02", "-o", tmp_path / "again.csv")
    assert code == 0 and (tmp_path / "again.csv").read_text() == tables[1]


def test_check_lists_every_bad_row(run_cli, tmp_path):
    table = tmp_path / "bad.csv"
    table.write_text("trial_id,preset,azimuth_deg,elevation_deg,distance_m\na,visual-system,2,0,1\n"
                     "b,visual-system,200,0,1\nc,nope,2,0,1\na,visual-system,2,0,1\nd,visual-system,2,0,-1\n"
                     "e,visual-system,2,0,2\n")
    code, out, err = run_cli("trials", "check", table)
    lines = err.splitlines()
    assert code == 2 and out == "" and len(lines) == 5
    assert [ln.split(":")[0] for ln in lines[:4]] == [f"{table} row {n}" + s for n, s in
                                                       ((2, " (trial b)"), (3, " (trial c)"), (4, ""), (5, " (trial d)"))]
    assert "azimuth_deg = '200'" in lines[0] and "unknown preset 'nope'" in lines[1]
    assert "trial_id 'a' already used in row 1" in lines[2] and "distance_m = '-1'" in lines[3]
    assert lines[4] == f"sonify: error: {table}: 4 bad rows of 6"
    table.write_text("trial_id,preset,azimuth_deg,elevation_deg,distance_m\na,visual-system,2,0,1\n")
    assert run_cli("trials", "check", table) == (0, f"ok: {table} (1 trials)\n", "")
