"""Every error of the environment or of an oversized input is one line and exit 2, before any
allocation or output (docs/reliability.md); a bug still shows its traceback."""

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from sonify.cli.main import main

SCENE = '[scene]\nduration_s = 0.5\n[[object]]\nkind = "pole"\nx_m = 0.3\ny_m = 2.0\n'


def cli(*argv, timeout=120, cwd=None):
    return subprocess.run([sys.executable, "-m", "sonify", *map(os.fsdecode, argv)], capture_output=True,
                          text=True, timeout=timeout, cwd=cwd)


def one_line(r, needle, code=2):
    assert r.returncode == code and len(r.stderr.splitlines()) == 1, r.stderr
    assert r.stderr.startswith("sonify: error: ") and needle in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def grid_file(path, shape, t=None):
    n = 1 if t is None else len(t)
    np.savez_compressed(path, distance=np.full((n, *shape), 3.0, np.float32), confidence=np.ones((n, *shape), np.float32),
                        t=np.arange(n, dtype=float) if t is None else np.asarray(t, float), hfov_deg=60.0,
                        vfov_deg=45.0, max_range_m=8.0)
    return path


def test_environment_errors_are_one_line(tmp_path, monkeypatch, capsys):
    (tmp_path / "s.toml").write_text(SCENE)
    (tmp_path / "calib").mkdir()
    one_line(cli("render", tmp_path / "s.toml", "--calib", tmp_path / "calib", "-o", tmp_path / "o.wav"),
             "--calib is a folder, not a file")

    def denied(*a, **k):
        raise PermissionError(13, "Permission denied", str(tmp_path / "o.wav"))

    import sonify.files

    monkeypatch.setattr(sonify.files.tempfile, "mkstemp", denied)  # root ignores chmod: mock an unwritable folder
    assert main(["render", str(tmp_path / "s.toml"), "-o", str(tmp_path / "o.wav")]) == 2
    err = capsys.readouterr().err
    assert err == f"sonify: error: {tmp_path / 'o.wav'}: cannot write in {tmp_path} (Permission denied)\n"
    monkeypatch.undo()

    def eio(args):
        raise OSError(5, "Input/output error", "/dev/sdz")

    import sonify.cli.main as cm

    monkeypatch.setattr(cm.COMMANDS["encoders"], "run", eio)
    assert main(["encoders"]) == 1 and capsys.readouterr().err == "sonify: error: /dev/sdz: Input/output error\n"


def test_a_fifo_input_is_refused_instead_of_blocking(tmp_path):
    for name in ("in.npz", "in.toml"):
        os.mkfifo(tmp_path / name)
        one_line(cli("render", tmp_path / name, "-o", tmp_path / "o.wav", timeout=30), "not a regular file")
    os.mkfifo(tmp_path / "c.json")
    (tmp_path / "s.toml").write_text(SCENE)
    one_line(cli("render", tmp_path / "s.toml", "--calib", tmp_path / "c.json", "-o", tmp_path / "o.wav",
                 timeout=30), "not a regular file")


def test_budgets_are_checked_before_any_allocation(tmp_path):
    one_line(cli("render", grid_file(tmp_path / "long.npz", (15, 16), t=[0, 1e7]), "-o", tmp_path / "o.wav"),
             "more than the 24 h limit")
    one_line(cli("render", grid_file(tmp_path / "big.npz", (2000, 2000)), "-o", tmp_path / "o.wav", "--png",
                 tmp_path / "o.png"), "more than the 65536 (256x256) limit")
    one_line(cli("render", grid_file(tmp_path / "wide.npz", (200, 200)), "-o", tmp_path / "o.wav", "--png",
                 tmp_path / "o.png"), "M limit; leave out --png")
    crowd = tmp_path / "crowd.toml"
    crowd.write_text("[scene]\nduration_s = 0.5\n" + '[[object]]\nkind = "pole"\nx_m = 0.3\ny_m = 2.0\n' * 32768)
    one_line(cli("render", crowd, "-o", tmp_path / "o.wav", timeout=300), "32768 objects: more than the 4096 limit")
    (tmp_path / "s.toml").write_text(SCENE)
    one_line(cli("render", tmp_path / "s.toml", "-o", tmp_path / "o.wav", "--set", "grid.rows=256", "--set",
                 "grid.cols=256", "--set", "grid.supersample=32"), "rays a frame: more than the 2097152 limit")
    for pattern in ("99999x99999", "2x2"):
        one_line(cli("calibrate", "--left", tmp_path / "s.toml", "--right", tmp_path / "s.toml", "--pattern", pattern,
                     "-o", tmp_path / "c.json"), f"--pattern {pattern} is not allowed")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.npz", "crowd.toml", "long.npz", "s.toml", "wide.npz"]


def test_the_issue_tracebacks_are_one_line(tmp_path):
    (tmp_path / "s.toml").write_text(SCENE)
    cal = {"focal_px": 1e308, "baseline_m": 0.12, "cx": 159.5, "cy": 119.5, "doffs": 0.0, "image_size": [320, 240]}
    for key in ("focal_px", "baseline_m"):
        (tmp_path / f"{key}.json").write_text(json.dumps({**cal, "focal_px": 500.0, key: 1e308}))
        one_line(cli("render", "--left", tmp_path / "s.toml", "--right", tmp_path / "s.toml", "--calib",
                     tmp_path / f"{key}.json", "-o", tmp_path / "o.wav"), f"calibration {key} must be a positive number")
    (tmp_path / "deep.json").write_text("[" * 100000 + "]" * 100000)
    one_line(cli("render", "--left", tmp_path / "s.toml", "--right", tmp_path / "s.toml", "--calib",
                 tmp_path / "deep.json", "-o", tmp_path / "o.wav"), "nested too deeply")
    (tmp_path / "cam.toml").write_text("camera = 5\n")
    one_line(cli("render", tmp_path / "cam.toml", "-o", tmp_path / "o.wav"), "'camera' must be a table")
    good = grid_file(tmp_path / "g.npz", (15, 16))
    raw = bytearray(good.read_bytes())
    with zipfile.ZipFile(good) as z:
        info = z.getinfo("distance.npy")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    raw[start + 40:start + 80] = b"\x00\xff" * 20  # damage the deflate stream, keep the zip directory
    (tmp_path / "bad.npz").write_bytes(bytes(raw))
    one_line(cli("render", tmp_path / "bad.npz", "-o", tmp_path / "o.wav"), "bad.npz")
    weird = Path(os.fsdecode(bytes(tmp_path) + b"/caf\xe9.toml"))
    weird.write_text(SCENE)
    r = cli("render", weird, "-o", tmp_path / "cafe.wav")  # a non-UTF-8 input is read as given
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    one_line(cli("render", weird, "-o", Path(os.fsdecode(bytes(tmp_path) + b"/caf\xe9.wav"))),
             "caf\\udce9.wav: the output's name is not valid UTF-8 (byte 0xE9)")  # a sidecar could not record it
    assert not list(tmp_path.glob("*.tmp")) and not list(tmp_path.glob(".*.tmp"))


def test_trials_check_and_stimuli_validate_every_row_first(tmp_path):
    (tmp_path / "good.toml").write_text(SCENE)
    (tmp_path / "bad.toml").write_text("camera = 5\n")
    table = tmp_path / "t.csv"
    table.write_text("trial_id,preset,scene,duration_s\nok,visual-system,good.toml,0.5\n"
                     "later,visual-system,bad.toml,0.5\n")
    one_line(cli("trials", "check", table), "'camera' must be a table")
    one_line(cli("stimuli", table, "-o", tmp_path / "out"), "'camera' must be a table")
    assert not (tmp_path / "out").exists() or list((tmp_path / "out").iterdir()) == []
