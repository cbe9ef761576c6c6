"""``sonify stimuli`` and ``sonify trials`` end to end: exit codes, one-line errors, resuming after
a real SIGKILL, parallel jobs, the trial-list maker, pictures."""

import csv
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HEAD = "trial_id,preset,azimuth_deg,elevation_deg,distance_m"


def env():
    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT) + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    return e


def sonify(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "sonify", *map(str, args)], env=env(), text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


def manifest(out):
    with open(out / "manifest.csv") as f:
        return list(csv.DictReader(f))


def write(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, fragment", [
    ("trial_id,azimuth_deg,elevation_deg,distance_m\na,1,2,1\n", "missing column 'preset'"),
    (HEAD + "\na,visual-system,1,0,1\nb,visual-system,1,0,x1\n", "row 2 (trial b): distance_m = 'x1' is not a number"),
    (HEAD + "\na,visual-system,1,0,1\nb,no-such-preset,1,0,1\n", "row 2 (trial b): unknown preset 'no-such-preset'"),
    (HEAD + "\na,visual-system,50,0,1\n", "row 1 (trial a): azimuth_deg = 50, elevation_deg = 0 is outside the view"),
    (HEAD + ",set.encoder.max_distance_m\na,visual-system,1,0,1,-4\n", "row 1 (trial a): visual-system [encoder]: max_distance_m = -4"),
    (HEAD + ",colour\na,visual-system,1,0,1,red\n", "unknown column 'colour'"),
])
def test_bad_tables_exit_2_with_the_row_and_write_nothing(tmp_path, run_cli, text, fragment):
    table = write(tmp_path, text)
    code, out, err = run_cli("stimuli", table, "-o", tmp_path / "out")
    assert code == 2 and fragment in err, err
    assert err.count("\n") == 1 and err.startswith("sonify: error: ") and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_level_over_the_ceiling_exits_2_with_the_row(tmp_path, run_cli):
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"db_spl_at_0dbfs": {"left": 100, "right": 100}}))
    # the ceiling is the rendered LAFmax per ear: b (0.3 m, reference 92 dB SPL, E4) reaches ~83 dB(A)
    table = write(tmp_path, HEAD + ",level_spl\na,visual-system,1,0,1,65\nb,visual-system,1,0,0.3,92\n")
    code, out, err = run_cli("stimuli", table, "-o", tmp_path / "out", "--calibration", cal, "--progress", "none")
    assert code == 2 and "row 2 (trial b): the rendered stimulus reaches LAFmax 82.87 dB(A) in the right ear, " \
                         "over the ceiling 80.00 dB(A)" in err
    assert (tmp_path / "out" / "a.wav").exists() and not (tmp_path / "out" / "b.wav").exists()
    code, out, err = run_cli("stimuli", table, "-o", tmp_path / "out", "--calibration", cal, "--ceiling-spl", "85",
                             "--progress", "none")
    assert code == 0 and "2 rendered" in out and "calibrated, ceiling LAFmax 85 dB(A) per ear" in out  # (the ceiling is in the spec)


def test_bad_options_exit_2(tmp_path, run_cli):
    assert run_cli("stimuli", "--battery", "nope", "-o", tmp_path / "o")[0] == 2
    assert run_cli("stimuli", "-o", tmp_path / "o")[0] == 2
    code, _, err = run_cli("stimuli", "--battery", "visual-system-distance", "-o", tmp_path / "o", "--jobs", "0")
    assert code == 2 and "--jobs 0" in err
    code, _, err = run_cli("stimuli", "--battery", "visual-system-distance", "-o", tmp_path / "o",
                           "--calibration", tmp_path / "missing.json")
    assert code == 2 and "no such calibration file" in err


def test_battery_list_and_a_battery_run(tmp_path, run_cli):
    code, out, _ = run_cli("stimuli", "--battery", "list")
    names = [ln.split(":")[0] for ln in out.splitlines() if not ln.startswith("  source: ")]
    assert code == 0 and names == ["varde-belt-training", "visual-system-combined", "visual-system-distance",
                                   "visual-system-horizontal", "visual-system-vertical"]
    code, out, err = run_cli("stimuli", "--battery", "visual-system-distance", "-o", tmp_path / "o", "--progress", "plain")
    assert code == 0
    assert err.splitlines()[0].startswith("[1/8] dist-001: rendered")
    assert len(err.splitlines()) == 8 and out.count("\n") == 1
    assert out.startswith("8 trials from battery visual-system-distance: 8 rendered, 0 unchanged, 0 failed")
    code, out, err = run_cli("stimuli", "--battery", "visual-system-distance", "-o", tmp_path / "o", "--progress", "plain")
    assert "0 rendered, 8 unchanged" in out and all(": unchanged" in ln for ln in err.splitlines())


def test_progress_bar_is_text_on_one_line(tmp_path, run_cli):
    code, out, err = run_cli("stimuli", "--battery", "visual-system-distance", "-o", tmp_path / "o",
                             "--progress", "bar", "--limit", "3")
    assert code == 0 and err.endswith("3/3 trials, 3 rendered, 0 unchanged, 0 failed\n") and "\x1b" not in err


def test_trials_make_then_render(tmp_path, run_cli):
    table = tmp_path / "trials.csv"
    code, out, _ = run_cli("trials", "make", "--factor", "distance_m=0.3,1,2,3", "--factor", "azimuth_deg=-20,0,20",
                           "--const", "elevation_deg=0", "--const", "duration_s=0.2", "--reps", "2", "--seed", "7",
                           "--shuffle", "-o", table)
    assert code == 0 and "24 trials" in out
    again = tmp_path / "again.csv"
    run_cli("trials", "make", "--factor", "distance_m=0.3,1,2,3", "--factor", "azimuth_deg=-20,0,20",
            "--const", "elevation_deg=0", "--const", "duration_s=0.2", "--reps", "2", "--seed", "7", "--shuffle", "-o", again)
    assert table.read_bytes() == again.read_bytes()
    code, out, _ = run_cli("trials", "check", table)
    assert code == 0 and out.startswith("ok:")
    code, out, err = run_cli("stimuli", table, "-o", tmp_path / "o", "--progress", "none", "--jobs", "2")
    assert code == 0, err
    rows = manifest(tmp_path / "o")
    assert len(rows) == 24 and sorted({(r["distance_m"], r["azimuth_deg"]) for r in rows}) == \
        sorted({(d, a) for d in ("0.3", "1.0", "2.0", "3.0") for a in ("-20.0", "0.0", "20.0")})


def test_a_made_list_with_the_views_edges_renders(tmp_path, run_cli):
    """A made trial list (4 distances x 3 azimuths x 5 reps), rendered as it comes: elevation
    defaults to the optical axis and +-30 deg, the edges of the 60 deg view, are the outermost columns."""
    table = tmp_path / "trials.csv"
    code, out, err = run_cli("trials", "make", "--factor", "distance_m=0.3,1,2,3", "--factor", "azimuth_deg=-30,0,30",
                             "--reps", "5", "--seed", "7", "--shuffle", "-o", table)
    assert code == 0, err
    code, out, err = run_cli("stimuli", table, "-o", tmp_path / "o", "--progress", "none", "--limit", "12")
    assert code == 0, err
    cols = {(r["azimuth_deg"], r["cell_col"]) for r in manifest(tmp_path / "o")}
    assert cols <= {("-30.0", "0"), ("0.0", "8"), ("30.0", "15")} and len(cols) == 3


def test_trials_make_bad_factor(tmp_path, run_cli):
    code, _, err = run_cli("trials", "make", "--factor", "colour=red", "-o", tmp_path / "t.csv")
    assert code == 2 and "unknown column 'colour'" in err and not (tmp_path / "t.csv").exists()


def test_png_and_sheet_from_the_command_line(tmp_path, run_cli):
    code, out, err = run_cli("stimuli", "--battery", "visual-system-vertical", "-o", tmp_path / "o", "--limit", "5",
                             "--png", "--sheet", tmp_path / "o" / "sheet.png", "--progress", "none")
    assert code == 0, err
    assert all((tmp_path / "o" / f"vert-00{i}.png").is_file() for i in range(1, 6))
    assert (tmp_path / "o" / "sheet.png").stat().st_size > 1000


def hashes(out: Path):
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.suffix in (".wav", ".json")}


def test_killed_batch_resumes_to_the_same_files(tmp_path):
    """SIGKILL a real batch mid-way; the re-run renders only the rest, leaves no temporary files,
    and every file is byte-identical to an uninterrupted run's."""
    # approaching objects: every frame is ray-cast, so a trial takes long enough to be killed mid-batch
    rows = [f"k{i:02d},visual-system,{-25 + 4 * i},{12 - 2 * i},{0.6 + 0.2 * i},3,0.1" for i in range(12)]
    table = write(tmp_path, HEAD + ",duration_s,approach_mps\n" + "\n".join(rows) + "\n")
    whole = tmp_path / "whole"
    p = sonify("stimuli", table, "-o", whole, "--progress", "none")
    assert p.wait(timeout=120) == 0, p.stderr.read()

    cut = tmp_path / "cut"
    p = sonify("stimuli", table, "-o", cut, "--progress", "plain")
    seen = 0
    for line in p.stderr:
        if ": rendered" in line:
            seen += 1
            if seen == 3:
                p.send_signal(signal.SIGKILL)
                break
    p.wait(timeout=60)
    assert p.returncode == -signal.SIGKILL
    done_before = {f.name for f in cut.glob("*.json")}
    assert 3 <= len(done_before) < 12 and not (cut / "manifest.csv").exists()

    p = sonify("stimuli", table, "-o", cut, "--progress", "plain")
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    unchanged = sum(": unchanged" in ln for ln in err.splitlines())
    assert unchanged == len(done_before) and f"{12 - unchanged} rendered, {unchanged} unchanged" in out
    assert not list(cut.glob(".*.tmp"))
    assert hashes(cut) == hashes(whole) and len(hashes(whole)) == 25  # 12 WAVs, 12 sidecars, methods.json
    a, b = manifest(cut), manifest(whole)
    assert [r["sha256"] for r in a] == [r["sha256"] for r in b]

    p = sonify("stimuli", table, "-o", cut, "--progress", "none")
    out, _ = p.communicate(timeout=120)
    assert "0 rendered, 12 unchanged" in out
