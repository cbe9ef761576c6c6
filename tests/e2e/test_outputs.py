"""The output promises of the real command line (docs/reliability.md): concurrent writers, a real
SIGTERM, a full disk (a 1 MB tmpfs, or a mocked ENOSPC), clashes with inputs and between outputs,
and a property test over random output flags and input paths."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sonify.cli.main import main

SCENE = """[scene]
name = "pole"
duration_s = {d}
[[object]]
kind = "pole"
x_m = 0.3
y_m = 2.0
"""


def scene(path: Path, seconds: float) -> Path:
    path.write_text(SCENE.format(d=seconds))
    return path


def cli(*argv, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sonify", *map(str, argv)], capture_output=True, text=True, **kw)


def sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def temporaries(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir() if p.name.endswith(".tmp"))


def test_two_processes_rendering_the_same_out_never_mix_or_corrupt(tmp_path):
    """Two renders of different lengths race for one -o, several times: the WAV is always whole and
    its sidecar is always the one of the same run (duration and frame count agree)."""
    a, b = scene(tmp_path / "a.toml", 1.0), scene(tmp_path / "b.toml", 2.0)
    out = tmp_path / "o.wav"
    for _ in range(4):
        procs = [subprocess.Popen([sys.executable, "-m", "sonify", "render", str(s), "-o", str(out), "--belt",
                                   str(tmp_path / "o.belt.csv"), "--preset", "varde-belt"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for s in (a, b)]
        for p in procs:
            _, err = p.communicate(timeout=120)
            assert p.returncode == 0, err
        audio, sr = sf.read(str(out))
        side = json.loads(out.with_suffix(".json").read_text())
        belt = json.loads((tmp_path / "o.belt.json").read_text())
        assert len(audio) == round(side["duration_s"] * sr)
        assert side["input"]["path"] == belt["input"]["path"]  # the belt files belong to the same run
        assert temporaries(tmp_path) == []


def test_two_processes_writing_the_same_grid_file(tmp_path):
    from sonify.grid import load_grids

    s = scene(tmp_path / "s.toml", 1.0)
    out = tmp_path / "g.npz"
    for _ in range(3):
        procs = [subprocess.Popen([sys.executable, "-m", "sonify", "grid", str(s), "-o", str(out)],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
        for p in procs:
            _, err = p.communicate(timeout=120)
            assert p.returncode == 0, err
        assert len(load_grids(out)) == 15  # a whole file (no "Bad CRC-32")
        assert temporaries(tmp_path) == []


def test_sigterm_during_a_render_leaves_no_temporary_and_no_output(tmp_path):
    s = scene(tmp_path / "long.toml", 600.0)
    p = subprocess.Popen([sys.executable, "-m", "sonify", "render", str(s), "-o", str(tmp_path / "o.wav")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not temporaries(tmp_path) and time.monotonic() < deadline:  # the streamed WAV is being written
        time.sleep(0.05)
    assert temporaries(tmp_path), "the render never started writing"
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 128 + signal.SIGTERM and err.strip().splitlines()[-1] == "sonify: interrupted"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["long.toml"]


def test_a_killed_render_is_cleaned_up_by_the_next_run(tmp_path):
    s = scene(tmp_path / "long.toml", 600.0)
    p = subprocess.Popen([sys.executable, "-m", "sonify", "render", str(s), "-o", str(tmp_path / "o.wav")],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while not temporaries(tmp_path) and time.monotonic() < deadline:
        time.sleep(0.05)
    p.kill()  # SIGKILL: no handler runs, the temporary stays
    p.wait()
    assert temporaries(tmp_path)
    r = cli("render", scene(tmp_path / "short.toml", 0.5), "-o", tmp_path / "o.wav")
    assert r.returncode == 0, r.stderr
    assert temporaries(tmp_path) == []


def _tmpfs(path: Path, size: str) -> bool:
    path.mkdir()
    if os.geteuid() != 0:
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True).returncode == 0


def test_disk_full_is_one_line_and_leaves_nothing(tmp_path):
    """A 10 s float stereo WAV (3.8 MB) onto a 1 MB tmpfs; mocked ENOSPC where mount is not allowed."""
    s = scene(tmp_path / "s.toml", 10.0)
    full = tmp_path / "full"
    if _tmpfs(full, "1m"):
        try:
            r = cli("render", s, "-o", full / "o.wav", "--png", full / "o.png")
            left = os.listdir(full)
        finally:
            subprocess.run(["umount", str(full)])
        assert r.returncode == 2 and r.stdout == ""
        assert r.stderr == f"sonify: error: {full / 'o.wav'}: cannot write (No space left on device); nothing was written\n"
        assert left == []
    else:  # pragma: no cover - mount refused
        code = subprocess.run([sys.executable, "-c", (
            "import errno, sys, soundfile\n"
            "def full(*a, **k): raise OSError(errno.ENOSPC, 'No space left on device')\n"
            "soundfile.SoundFile.write = full\n"
            "from sonify.cli.main import main; sys.exit(main(sys.argv[1:]))"), "render", str(s), "-o",
            str(full / "o.wav")], capture_output=True, text=True)
        assert code.returncode == 2 and "No space left on device" in code.stderr and os.listdir(full) == []


def _clash(argv, victim: Path, needle: str, cwd: Path):
    before = sha(victim)
    listing = sorted(os.listdir(cwd))
    r = cli(*argv, cwd=cwd)
    assert r.returncode == 2 and r.stdout == "" and len(r.stderr.splitlines()) == 1, r.stderr
    assert r.stderr.startswith("sonify: error: ") and needle in r.stderr
    assert sha(victim) == before and sorted(os.listdir(cwd)) == listing


def test_the_issue_clashes_are_one_line_errors_and_touch_nothing(tmp_path):
    s = scene(tmp_path / "s.toml", 0.5)
    calib = tmp_path / "street_calib.json"
    calib.write_text(json.dumps({"focal_px": 500.0, "baseline_m": 0.12, "cx": 159.5, "cy": 119.5, "doffs": 0.0,
                                 "image_size": [320, 240]}))
    left = tmp_path / "L.png"
    left.write_bytes(b"\x89PNG not really")
    # a render's sidecar replacing the calibration file
    _clash(["render", s, "--calib", calib, "-o", tmp_path / "street_calib.wav"], calib,
           "the sidecar of", tmp_path)
    # --png onto the left input image
    _clash(["render", "--left", left, "--right", tmp_path / "R.png", "--calib", calib, "-o", tmp_path / "o.wav",
            "--png", left], left, "--png would overwrite the input --left", tmp_path)
    # the belt JSON onto the audio sidecar
    (tmp_path / "o.json").write_text("{}")
    _clash(["render", s, "-o", tmp_path / "o.wav", "--belt", tmp_path / "o.csv", "--preset", "varde-belt"],
           tmp_path / "o.json", "would be the same file as the sidecar", tmp_path)


def test_stimuli_clashes_trial_x_belt_and_a_table_named_manifest(tmp_path):
    out = tmp_path / "stim"
    out.mkdir()
    table = out / "manifest.csv"
    table.write_text("trial_id,preset,azimuth_deg,elevation_deg,distance_m,duration_s\n"
                     "x,varde-belt,0,0,2,0.5\n")
    _clash(["stimuli", table, "-o", out], table, "would overwrite the input the trial table", out)
    t2 = tmp_path / "t.csv"
    t2.write_text("trial_id,preset,azimuth_deg,elevation_deg,distance_m,duration_s\n"
                  "x,varde-belt,0,0,2,0.5\nx.belt,varde-belt,0,0,3,0.5\n")
    _clash(["stimuli", t2, "-o", out], t2, "x.belt.wav of", out)


# --- the property: random output flags over random input paths --------------------------------

POOL = ["s.toml", "c.json", "L.png", "o.wav", "o.json", "o.png", "o.csv", "b.wav", "b.json", "x.wav", "x.csv",
        "s.wav", "c.wav", "L.wav", "sub/o.wav", "L.csv", "nope/o.wav"]


def _snapshot(d: Path) -> dict[str, str]:
    return {str(p.relative_to(d)): sha(p) for p in d.rglob("*") if p.is_file()}


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(out=st.sampled_from(POOL), png=st.none() | st.sampled_from(POOL), belt=st.none() | st.sampled_from(POOL),
       belt_wav=st.none() | st.sampled_from(POOL), calib=st.booleans())
def test_random_output_flags_never_overwrite_an_input_nor_leave_unreported_files(
        tmp_path_factory, out, png, belt, belt_wav, calib):
    d = tmp_path_factory.mktemp("prop")
    (d / "sub").mkdir()
    scene(d / "s.toml", 0.3)
    (d / "c.json").write_text(json.dumps({"focal_px": 500.0, "baseline_m": 0.12, "cx": 159.5, "cy": 119.5,
                                          "doffs": 0.0, "image_size": [320, 240]}))
    (d / "L.png").write_bytes(b"left image")
    (d / "o.json").write_text("{}")  # an earlier render's sidecar: an output, may be replaced
    inputs = {"s.toml"} | ({"c.json"} if calib else set())  # what this command reads (L.png: a bystander)
    before = _snapshot(d)
    argv = ["render", str(d / "s.toml"), "-o", str(d / out), "--preset", "varde-belt"]
    for flag, v in (("--png", png), ("--belt", belt), ("--belt-wav", belt_wav)):
        if v:
            argv += [flag, str(d / v)]
    if calib:
        argv += ["--calib", str(d / "c.json")]
    import contextlib
    import io

    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(argv)
    after = _snapshot(d)
    for name in inputs:
        assert after[name] == before[name], f"{name} was overwritten by {argv}"
    reported = {str(Path(line.split()[1]).relative_to(d)) for line in stdout.getvalue().splitlines()
                if line.startswith("wrote ")}
    changed = {k for k in after if before.get(k) != after[k]}
    assert changed <= reported, (changed - reported, argv)
    assert not any(k.endswith(".tmp") for k in after)
    if code == 0:
        assert reported and all((d / r).is_file() for r in reported)
    else:
        assert code == 2 and changed == set() and len(stderr.getvalue().splitlines()) == 1, stderr.getvalue()
