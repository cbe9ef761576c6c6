"""The stereo inputs through the command line: calibrate, grid, render, and a stereo trial."""

import json
import shutil

import numpy as np
import pytest
import soundfile as sf

import test_calibration as chess  # tests/stereo: rendered chessboard views of a known rig
from sonify.grid import load_grids

S = "samples/stereo"
PAIR = ["--left", f"{S}/street_left.png", "--right", f"{S}/street_right.png", "--calib", f"{S}/street_calib.json"]


def pairs_dir(folder, n):
    folder.mkdir()
    for i in range(n):
        for side in ("left", "right"):
            shutil.copy(f"{S}/street_{side}.png", folder / f"{i:03d}_{side}.png")
    return folder


def test_calibrate_from_chessboard_views(tmp_path, run_cli):
    lefts, rights = chess.write_views(tmp_path, *chess.render_views(10))
    code, out, err = run_cli("calibrate", "--left", *lefts, "--right", *rights, "--pattern",
                             f"{chess.PATTERN[0]}x{chess.PATTERN[1]}", "--square-mm", chess.SQUARE * 1000,
                             "-o", tmp_path / "calib.json")
    assert code == 0, err
    cal = json.loads((tmp_path / "calib.json").read_text())
    assert {"K1", "D1", "K2", "D2", "R", "T", "P1", "P2", "Q", "image_size", "rms_px"} <= set(cal)
    assert abs(np.linalg.norm(cal["T"]) - np.linalg.norm(chess.T_LR)) / np.linalg.norm(chess.T_LR) < 0.02
    assert "wrote" in out


@pytest.mark.parametrize("args, message", [
    (["--pattern", "nine"], "--pattern"),
    (["--square-mm", "0"], "--square-mm"),
])
def test_calibrate_bad_arguments(tmp_path, run_cli, args, message):
    lefts, rights = chess.write_views(tmp_path, *chess.render_views(3))
    code, _, err = run_cli("calibrate", "--left", *lefts, "--right", *rights, *args, "-o", tmp_path / "c.json")
    assert code == 2 and message in err and not (tmp_path / "c.json").exists()


def test_calibrate_with_too_few_views_is_refused(tmp_path, run_cli):
    lefts, rights = chess.write_views(tmp_path, *chess.render_views(2))
    code, _, err = run_cli("calibrate", "--left", *lefts, "--right", *rights, "-o", tmp_path / "c.json")
    assert code == 2 and len(err.strip().splitlines()) == 1 and not (tmp_path / "c.json").exists()


def test_render_a_stereo_pair(tmp_path, run_cli):
    code, _, err = run_cli("render", *PAIR, "-o", tmp_path / "o.wav", "--duration", "1")
    assert code == 0, err
    side = json.loads((tmp_path / "o.json").read_text())
    assert side["input"]["kind"] == "stereo" and len(side["input"]["sha256"]) == 64
    assert side["calibration"]["baseline_m"] == pytest.approx(0.063, rel=0.01)
    x, _ = sf.read(str(tmp_path / "o.wav"))
    assert np.abs(x).max() > 0.01  # the box, pole and person sound


def test_grid_of_a_pair_directory_is_a_sequence(tmp_path, run_cli):
    frames = pairs_dir(tmp_path / "frames", 3)
    code, out, err = run_cli("grid", frames, "--calib", f"{S}/street_calib.json", "--fps", "5",
                             "-o", tmp_path / "g.npz", "--png", tmp_path / "g.png")
    assert code == 0, err
    grids = load_grids(tmp_path / "g.npz")
    assert len(grids) == 3 and [g.t for g in grids] == pytest.approx([0.0, 0.2, 0.4])
    assert all(g.obstacle.any() and g.unknown.any() for g in grids)  # the blind strip is unknown
    assert (tmp_path / "g.png").stat().st_size > 10000


@pytest.mark.parametrize("make_args, message", [
    (lambda t: ["render", pairs_dir(t / "f", 1), "-o", t / "o.wav"], "--calib"),
    (lambda t: ["render", "--left", f"{S}/street_left.png", "-o", t / "o.wav"], "--left and --right"),
    (lambda t: ["render", "--left", f"{S}/street_left.png", "--right", "samples/scenes/street.toml",
                "--calib", f"{S}/street_calib.json", "-o", t / "o.wav"], "street.toml"),
    (lambda t: ["grid", *PAIR[:4], "--calib", "missing.json", "-o", t / "g.npz"], "missing.json"),
])
def test_bad_stereo_inputs_exit_2_in_one_line(tmp_path, run_cli, make_args, message):
    code, _, err = run_cli(*make_args(tmp_path))
    assert code == 2 and len(err.strip().splitlines()) == 1 and message in err, err
    assert not list(tmp_path.glob("*.wav")) and not list(tmp_path.glob("*.npz"))


def test_mismatched_pair_sizes_are_refused(tmp_path, run_cli):
    import cv2

    small = cv2.resize(cv2.imread(f"{S}/street_right.png"), (320, 240))
    cv2.imwrite(str(tmp_path / "r.png"), small)
    code, _, err = run_cli("render", "--left", f"{S}/street_left.png", "--right", tmp_path / "r.png",
                           "--calib", f"{S}/street_calib.json", "-o", tmp_path / "o.wav")
    assert code == 2 and len(err.strip().splitlines()) == 1 and not (tmp_path / "o.wav").exists()


def test_a_stereo_trial_renders(tmp_path, run_cli):
    from pathlib import Path

    s = Path(S).resolve()  # paths in a trial table are relative to the table
    (tmp_path / "t.csv").write_text("trial_id,preset,left,right,calib,duration_s\n"
                                    f"s1,visual-system,{s}/street_left.png,{s}/street_right.png,"
                                    f"{s}/street_calib.json,1\n")
    code, _, err = run_cli("stimuli", tmp_path / "t.csv", "-o", tmp_path / "out", "--progress", "none")
    assert code == 0, err
    x, _ = sf.read(str(tmp_path / "out" / "s1.wav"))
    assert np.abs(x).max() > 0.01


def test_grid_min_height_raises_the_stereo_ground_tolerance():
    from sonify.inputs.frontend import stereo_frontend
    from sonify.pipeline import resolve
    from sonify.preset import load_preset
    from sonify.stereo import load_calibration

    cal = load_calibration(f"{S}/street_calib.json")
    low = stereo_frontend(resolve(load_preset("visual-system")), cal)
    high = stereo_frontend(resolve(load_preset("visual-system").with_overrides(["grid.min_height_m=0.4"])), cal)
    assert low.params.ground_tolerance_m == pytest.approx(0.15)
    assert high.params.ground_tolerance_m == pytest.approx(0.4)
