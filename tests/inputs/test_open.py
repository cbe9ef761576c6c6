"""Opening an INPUT: by what it names, with one-line errors a user can act on."""

import hashlib
from pathlib import Path

import numpy as np
import pytest

from sonify.errors import InputError, ParameterError
from sonify.grid import DepthGrid
from sonify.inputs.open import open_input
from sonify.pipeline import resolve
from sonify.preset import load_preset

ROOT = Path(__file__).resolve().parents[2]
STEREO = ROOT / "samples" / "stereo"
SCENE = ROOT / "samples" / "scenes" / "street.toml"


@pytest.fixture(scope="module")
def resolved():
    return resolve(load_preset("visual-system"))


def test_a_scene_file_opens_as_a_scene_timeline_with_its_sha256(resolved):
    tl = open_input(str(SCENE), resolved, fps=10.0, duration_s=0.5)
    assert tl.scene is not None and tl.duration_s == 0.5 and len(list(tl.grids())) == 5
    assert tl.identity == {"kind": "scene", "path": str(SCENE), "sha256": hashlib.sha256(SCENE.read_bytes()).hexdigest()}


def test_a_grid_file_opens_as_its_grids(tmp_path, resolved):
    g = DepthGrid(np.full((15, 16), 3.0, np.float32), np.ones((15, 16)), 60.0, 45.0)
    g.save(tmp_path / "one.npz")
    tl = open_input(str(tmp_path / "one.npz"), resolved)
    assert tl.identity["kind"] == "grid" and tl.identity["frames"] == 1 and tl.duration_s == 2.0 and tl.fps == 15.0


@pytest.mark.parametrize("kw, option", [({"fps": 0.0}, "--fps"), ({"fps": float("nan")}, "--fps"),
                                        ({"fps": 1001.0}, "--fps"), ({"duration_s": -1.0}, "--duration"),
                                        ({"duration_s": 25 * 3600.0}, "--duration")])
def test_out_of_range_fps_and_duration_are_one_line_parameter_errors(kw, option, resolved):
    with pytest.raises(ParameterError) as e:
        open_input(str(SCENE), resolved, **kw)
    assert str(e.value).startswith(option) and "\n" not in str(e.value)


def test_a_missing_file_and_an_unknown_kind_are_input_errors(tmp_path, resolved):
    with pytest.raises(InputError, match="no such input file"):
        open_input(str(tmp_path / "nope.npz"), resolved)
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(InputError, match=r"unknown input kind \.txt; allowed: a grid file"):
        open_input(str(tmp_path / "x.txt"), resolved)


def test_a_stereo_pair_without_a_calibration_says_it_needs_calib(resolved):
    with pytest.raises(InputError, match="needs --calib"):
        open_input(str(STEREO / "street_left.png"), resolved, right=str(STEREO / "street_right.png"))


def test_a_stereo_pair_runs_the_front_end_and_records_both_files(resolved):
    left, right, calib = STEREO / "street_left.png", STEREO / "street_right.png", STEREO / "street_calib.json"
    tl = open_input(str(left), resolved, fps=10.0, right=str(right), calib=str(calib))
    both = hashlib.sha256()
    for p in (left, right):
        both.update(hashlib.sha256(p.read_bytes()).hexdigest().encode())
    assert tl.identity["kind"] == "stereo" and tl.identity["frames"] == 1
    assert tl.identity["sha256"] == both.hexdigest() and tl.identity["calibration"] == str(calib)
    assert tl.frontend is not None and tl.duration_s == 2.0
    grids = list(tl.grids())
    assert len(grids) == 20 and grids[0].shape == (resolved.grid.rows, resolved.grid.cols)
    assert np.isfinite(grids[0].distance).any()  # the street has obstacles at a finite range
