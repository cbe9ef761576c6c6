"""`sonify grid`: its flags, the summary line (counts read off a grid with known cells), and the
output checks."""

import numpy as np
import pytest

from sonify.cli.grid import summary
from sonify.cli.main import build_parser
from sonify.grid import DepthGrid


def test_parser():
    a = build_parser().parse_args(["grid", "s.toml", "-o", "g.npz"])
    assert (a.input, a.out, a.png, a.preset, a.overrides, a.fps, a.duration) == \
        ("s.toml", "g.npz", None, "visual-system", [], 15.0, None)
    a = build_parser().parse_args(["grid", "-o", "g.npz", "--left", "l", "--right", "r", "--calib", "c.json",
                                   "--set", "frontend.matcher=sad", "--png", "g.png", "--fps", "5", "--duration", "1"])
    assert (a.left, a.right, a.calib, a.overrides, a.png, a.fps, a.duration) == \
        ("l", "r", "c.json", ["frontend.matcher=sad"], "g.png", 5.0, 1.0)


def test_summary_counts_each_kind_of_cell():
    d = np.full((3, 4), np.inf, dtype=np.float32)
    d[0, :2] = np.nan          # 2 unknown
    d[2, 1:4] = [1.0, 2.0, 0.5]  # 3 obstacle
    hole = np.zeros((3, 4), bool)
    hole[2, 3] = True
    g = DepthGrid(d, np.ones((3, 4), np.float32), 60.0, 45.0, masks={"hole": hole})
    assert summary([g]) == "1 grid of 3x4, fov 60.0x45.0 deg; last: 3 obstacle, 7 free, 2 unknown, 1 hole cells"
    assert summary([g, g]).startswith("2 grids of 3x4")


@pytest.mark.parametrize("argv, needle", [
    (["s.toml", "-o", "{d}/g.npy"], "{d}/g.npy: the output grid file must end in .npz"),
    (["s.toml", "-o", "{d}/g.npz", "--png", "{d}/g.gif"], "{d}/g.gif: --png must end in .png"),
    (["-o", "{d}/g.npz"], "an INPUT (grid .npz, scene .toml, pairs directory, video) or --left/--right is needed"),
])
def test_user_errors(run_cli, tmp_path, argv, needle):
    code, out, err = run_cli("grid", *[a.format(d=tmp_path) for a in argv])
    assert code == 2 and out == "" and err == f"sonify: error: {needle.format(d=tmp_path)}\n"
