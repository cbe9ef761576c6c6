"""``--depth DIR`` / ``--range FILE.csv`` beside a stereo input on ``sonify grid``, ``render`` and
``live``: measured on the written grid (a texture-less wall stereo leaves unknown), the sidecar
(the fused source's path and sha256), and one-line exit-2 errors."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sonify.grid import load_grids

from fusiontools import write_blank_wall, write_depth_dir, write_range_csv
from livetools import alsa_null_home

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def wall(tmp_path_factory):
    w = write_blank_wall(tmp_path_factory.mktemp("wall"))
    w["depth_dir"] = write_depth_dir(w["left"].parent / "depth", {"f0": w["depth"]}, {"f0": 0.0})
    return w


def stereo_args(w):
    return ["--left", w["left"], "--right", w["right"], "--calib", w["calib"]]


def test_grid_with_depth_reports_the_wall_stereo_left_unknown(wall, tmp_path, run_cli):
    code, _, err = run_cli("grid", *stereo_args(wall), "-o", tmp_path / "s.npz")
    assert code == 0, err
    code, out, err = run_cli("grid", *stereo_args(wall), "--depth", wall["depth_dir"], "-o", tmp_path / "g.npz")
    assert code == 0, err
    s, g = load_grids(tmp_path / "s.npz")[0], load_grids(tmp_path / "g.npz")[0]
    truth = wall["scene"].grid(*g.shape, min_height_m=0.15).distance
    # the wall's middle columns (fully on the wall, above its foot): true distance 2.1-2.4 m
    core = (slice(0, 12), slice(4, 12))
    assert np.isnan(s.distance[core]).mean() > 0.9
    err_rel = np.abs(g.distance[core] - truth[core]) / truth[core]
    assert np.all(err_rel <= 0.05), err_rel.max()


def test_range_reading_ahead_makes_the_centre_cells_1_2_m_and_a_stale_one_is_not_used(wall, tmp_path, run_cli):
    csv = write_range_csv(tmp_path / "r.csv", [(0.0, 1.2, 0, 0, 15)])
    assert run_cli("grid", *stereo_args(wall), "--range", csv, "--preset", "lechal", "-o", tmp_path / "g.npz")[0] == 0
    g = load_grids(tmp_path / "g.npz")[0]
    r, c = g.rows // 2, g.cols // 2
    centre = g.distance[r - 1:r + 1, c - 1:c + 1]
    assert np.all(np.abs(centre - 1.2) <= 0.02), centre
    old = write_range_csv(tmp_path / "old.csv", [(-0.3, 1.2, 0, 0, 15)])   # 0.3 s old > 0.2 s
    assert run_cli("grid", *stereo_args(wall), "--range", old, "--preset", "lechal", "-o", tmp_path / "o.npz")[0] == 0
    assert run_cli("grid", *stereo_args(wall), "--preset", "lechal", "-o", tmp_path / "s.npz")[0] == 0
    o, s = load_grids(tmp_path / "o.npz")[0], load_grids(tmp_path / "s.npz")[0]
    np.testing.assert_array_equal(o.distance, s.distance)
    assert not np.any(np.abs(o.distance - 1.2) < 0.02)
    code, _, err = run_cli("grid", *stereo_args(wall), "--range", old, "--fusion-tolerance", "0.5",
                           "--preset", "lechal", "-o", tmp_path / "t.npz")
    assert code == 0, err
    assert load_grids(tmp_path / "t.npz")[0].distance[r, c] == pytest.approx(1.2, abs=0.02)


def test_render_records_the_fused_sources_in_the_sidecar(wall, tmp_path, run_cli):
    from sonify.files import sha256_file

    csv = write_range_csv(tmp_path / "r.csv", [(0.0, 1.2, 0, 0, 15)])
    code, out, err = run_cli("render", *stereo_args(wall), "--preset", "sound-of-vision", "--depth",
                             wall["depth_dir"], "--range", csv, "--duration", "0.5", "-o", tmp_path / "a.wav")
    assert code == 0, err
    fusion = json.loads((tmp_path / "a.json").read_text())["input"]["fusion"]
    kinds = {f["kind"]: f for f in fusion}
    assert kinds["range"]["path"] == str(csv) and kinds["range"]["sha256"] == sha256_file(csv)
    assert kinds["depth"]["path"] == str(wall["depth_dir"]) and len(kinds["depth"]["sha256"]) == 64
    assert kinds["depth"]["frames_fused"] == 1 and kinds["range"]["tolerance_s"] == 0.2


@pytest.mark.parametrize("extra, message", [
    (["--depth", "/no/such/dir"], "no such --depth directory"),
    (["--range", "/no/such.csv"], "no such --range file"),
    (["--range", "BAD"], ":2: range_m = 'far' is not a number"),
    (["--depth", "SMALL"], "aspect ratio"),
    (["--depth", "FILE"], "--depth must be a directory"),
    (["--fusion-tolerance", "0.1"], "--fusion-tolerance needs --depth"),
])
def test_fusion_errors_are_one_line_exit_2(wall, tmp_path, run_cli, extra, message):
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,range_m,azimuth_deg,elevation_deg,beam_deg\n0,far,0,0,15\n")
    small = write_depth_dir(tmp_path / "small", {"a": np.full((50, 50), 2.0)})
    subs = {"BAD": bad, "SMALL": small, "FILE": bad}
    extra = [subs.get(a, a) for a in extra]
    code, out, err = run_cli("grid", *stereo_args(wall), *extra, "-o", tmp_path / "g.npz")
    assert code == 2 and message in err and err.count("\n") == 1, err
    assert not (tmp_path / "g.npz").exists()


def test_fusion_needs_a_stereo_input_and_no_output_replaces_it(wall, tmp_path, run_cli):
    code, _, err = run_cli("render", wall["left"].parent / "scene.toml", "--depth", wall["depth_dir"],
                           "-o", tmp_path / "a.wav")
    assert code == 2 and "stereo input only" in err
    csv = write_range_csv(tmp_path / "r.csv", [(0.0, 1.2, 0, 0, 15)])
    before = csv.read_bytes()
    code, _, err = run_cli("render", *stereo_args(wall), "--range", csv, "-o", tmp_path / "r.wav",
                           "--belt", csv)
    assert code == 2 and "--range" in err and csv.read_bytes() == before


def test_live_accepts_depth_and_range_and_records_them(wall, tmp_path):
    pairs = tmp_path / "pairs"
    pairs.mkdir()
    for i in range(3):
        shutil.copy(wall["left"], pairs / f"{i}_left.png")
        shutil.copy(wall["right"], pairs / f"{i}_right.png")
    (pairs / "timestamps.csv").write_text("stem,t_s\n0,0.0\n1,0.1\n2,0.2\n")
    csv = write_range_csv(tmp_path / "r.csv", [(0.05, 1.2, 0, 0, 15)])
    home = alsa_null_home(tmp_path)      # skips without PortAudio
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               HOME=str(home), JACK_NO_START_SERVER="1")
    r = subprocess.run([sys.executable, "-m", "sonify", "live", "--source", f"pairs:{pairs}", "--calib",
                        str(wall["calib"]), "--preset", "lechal", "--depth", str(wall["depth_dir"]), "--range",
                        str(csv), "--device", "default", "--allow-unpaced", "--duration", "0.5", "--record", str(tmp_path / "l.wav")],
                       env=env, capture_output=True, text=True, timeout=120)
    if r.returncode == 2 and "audio device" in r.stderr:
        pytest.skip(f"no ALSA null device here: {r.stderr.strip()}")
    assert r.returncode == 0, r.stderr
    side = json.loads((tmp_path / "l.json").read_text())
    fusion = {f["kind"]: f for f in side["input"]["fusion"]}
    # the depth frame (t 0) serves every frame (all within 0.2 s of it); the reading (t 0.05) every
    # frame but the first. Live, a frame the front end cannot take in time is dropped before it,
    # never queued (the first frame's start-up takes longer than the 0.1 s spacing), so the counts
    # are of the frames the front end ran on: those delivered and those found stale when ready.
    frames = side["live"]["stats"]["frames"]
    ran = frames["source"] + frames["dropped_stale"]
    assert ran >= 1
    assert fusion["depth"]["frames_fused"] == ran and fusion["range"]["frames_fused"] == ran - 1
    r = subprocess.run([sys.executable, "-m", "sonify", "live", "--source", f"scene:{wall['left'].parent / 'scene.toml'}",
                        "--range", str(csv), "--duration", "0.5"], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "stereo source only" in r.stderr
