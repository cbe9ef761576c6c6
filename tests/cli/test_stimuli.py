"""`sonify stimuli`: its flags and the argument combinations refused before anything is read."""

from argparse import Namespace

import pytest

from sonify.cli.main import build_parser
from sonify.cli.stimuli import check_args
from sonify.errors import SonifyError
from sonify.experiments.batteries import describe_batteries


def test_parser_defaults_and_flags():
    a = build_parser().parse_args(["stimuli", "t.csv", "-o", "out"])
    assert (a.table, a.out, a.battery, a.jobs, a.calibration, a.ceiling_spl, a.subtype, a.png, a.sheet,
            a.progress, a.limit, a.force) == (["t.csv"], "out", None, 1, None, 80.0, "FLOAT", False, None, "auto",
                                             None, False)
    a = build_parser().parse_args(["stimuli", "--battery", "b", "-o", "o", "--jobs", "2", "--calibration", "c.json",
                                   "--ceiling-spl", "70", "--subtype", "PCM_24", "--png", "--sheet", "s.png",
                                   "--progress", "plain", "--limit", "3", "--force"])
    assert (a.battery, a.jobs, a.ceiling_spl, a.subtype, a.png, a.sheet, a.progress, a.limit, a.force) == \
        ("b", 2, 70.0, "PCM_24", True, "s.png", "plain", 3, True)


@pytest.mark.parametrize("argv, needle", [
    (["--subtype", "PCM_16"], "argument --subtype: invalid choice: 'PCM_16'"),
    (["--progress", "loud"], "argument --progress: invalid choice: 'loud'"),
    (["--jobs", "two"], "argument --jobs: invalid int value: 'two'"),
])
def test_argparse_errors(capsys, argv, needle):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["stimuli", "t.csv", *argv])
    err = capsys.readouterr().err
    assert e.value.code == 2 and len(err.splitlines()) == 1 and needle in err


def args(table=None, battery=None, out="o", sheet=None):
    return Namespace(table=table, battery=battery, out=out, sheet=sheet)


@pytest.mark.parametrize("a, message", [
    (args(), "sonify stimuli needs a trial table or --battery NAME (not both)"),
    (args("t.csv", "b"), "sonify stimuli needs a trial table or --battery NAME (not both)"),
    (args("t.csv", out=None), "sonify stimuli needs -o DIR (the output folder)"),
    (args("t.csv", out="o", sheet="o/sheet.jpg"), "o/sheet.jpg: --sheet must end in .png"),
])
def test_check_args(a, message):
    with pytest.raises(SonifyError) as e:
        check_args(a)
    assert str(e.value) == message


def test_sheet_elsewhere_needs_an_existing_folder(tmp_path):
    with pytest.raises(SonifyError, match="output folder .*nope does not exist"):
        check_args(args("t.csv", out=str(tmp_path / "o"), sheet=str(tmp_path / "nope" / "s.png")))
    check_args(args("t.csv", out=str(tmp_path / "o"), sheet=str(tmp_path / "s.png")))  # accepted
    check_args(args("t.csv", out=str(tmp_path / "o"), sheet=str(tmp_path / "o" / "s.png")))  # made with the folder


def test_battery_list(run_cli):
    code, out, err = run_cli("stimuli", "--battery", "list")
    assert code == 0 and err == "" and out.splitlines() == describe_batteries() and len(out.splitlines()) >= 1
