"""`sonify calibrate`: flags, the chessboard pattern, and the argument errors refused before any
image is read (in this order: pattern, pairing, output, square size)."""

import pytest

from sonify.cli.calibrate import parse_pattern
from sonify.cli.main import build_parser
from sonify.errors import SonifyError


def test_parser():
    a = build_parser().parse_args(["calibrate", "--left", "l1", "l2", "--right", "r1", "r2", "-o", "c.json"])
    assert (a.left, a.right, a.pattern, a.square_mm, a.out) == (["l1", "l2"], ["r1", "r2"], "9x6", 25.0, "c.json")


def test_required(capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["calibrate", "--left", "l1", "-o", "c.json"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and len(err.splitlines()) == 1 and "--right" in err


@pytest.mark.parametrize("text, cols_rows", [("9x6", (9, 6)), (" 7x5 ", (7, 5)), ("10x12", (10, 12))])
def test_pattern(text, cols_rows):
    assert parse_pattern(text) == cols_rows


@pytest.mark.parametrize("text", ["9", "9x", "9*6", "x6", "9x6x2", "a x b", "-9x6"])
def test_bad_pattern(text):
    with pytest.raises(SonifyError) as e:
        parse_pattern(text)
    assert str(e.value) == f"--pattern {text!r} is not allowed: must be COLSxROWS of inner corners, e.g. 9x6"


@pytest.mark.parametrize("change, needle", [
    ({"--pattern": ["nine"]}, "--pattern 'nine' is not allowed"),
    ({"--right": ["r1", "r2"]}, "--left has 1 images but --right has 2: they pair in order"),
    ({"-o": ["{d}/c.txt"]}, "{d}/c.txt: the calibration file must end in .json"),
    ({"--square-mm": ["0"]}, "--square-mm 0.0 is not allowed: must be > 0"),
])
def test_user_errors(run_cli, tmp_path, change, needle):
    flags = {"--left": ["l1"], "--right": ["r1"], "-o": ["{d}/c.json"], **change}
    argv = [x.format(d=tmp_path) for flag, values in flags.items() for x in (flag, *values)]
    code, out, err = run_cli("calibrate", *argv)
    assert code == 2 and out == "" and err.startswith("sonify: error: ") and needle.format(d=tmp_path) in err
    assert list(tmp_path.iterdir()) == []
