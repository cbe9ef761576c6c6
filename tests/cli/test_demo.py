"""`sonify demo`: its options and the plain-text phrase for each scene object."""

import pytest

from sonify.cli.demo import describe
from sonify.cli.main import build_parser
from sonify.scene import SceneObject


def test_parser_defaults():
    a = build_parser().parse_args(["demo"])
    assert (a.out, a.preset) == (".", "visual-system")
    a = build_parser().parse_args(["demo", "-o", "d", "--preset", "default"])
    assert (a.out, a.preset) == ("d", "default")


@pytest.mark.parametrize("obj, text", [
    (SceneObject(kind="wall", name="shopfront", start_m=(-1.8, 0.0), end_m=(-1.8, 30.0), height_m=3.0),
     "shopfront (wall) from x -1.8 m, y 0.0 m to x -1.8 m, y 30.0 m"),
    (SceneObject(kind="person", x_m=0.3, y_m=9.0, velocity_mps=(0.0, -1.2)), "person (person) at x +0.3 m, y 9.0 m, approaching"),
    (SceneObject(kind="person", name="crossing", x_m=-3.0, y_m=4.0, velocity_mps=(0.8, 0.0)),
     "crossing (person) at x -3.0 m, y 4.0 m, moving"),
    (SceneObject(kind="pole", name="lamp", x_m=-0.9, y_m=3.04, radius_m=0.08), "lamp (pole) at x -0.9 m, y 3.0 m"),
])
def test_describe(obj, text):
    assert describe(obj) == text


def test_out_must_be_a_folder(run_cli, tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    code, out, err = run_cli("demo", "-o", f)
    assert code == 2 and out == "" and err == f"sonify: error: {f}: exists and is not a folder\n"


def test_an_output_named_like_a_file_is_refused_in_one_line(tmp_path, run_cli):
    code, _, err = run_cli("demo", "-o", tmp_path / "x.wav")
    assert code == 2 and err.count("\n") == 1 and "names a folder" in err
    assert not (tmp_path / "x.wav").exists()
