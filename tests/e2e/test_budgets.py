"""Budgets for every size derived from an input, checked before the work (issue 25, item 6;
docs/reliability.md, Limits): each case runs ``python -m sonify`` as a subprocess and must end in
one line, exit 2, nothing written, with the subprocess's peak resident memory (``wait4``'s
``ru_maxrss``, kB on Linux) under 200 MB: the refusal came before the allocation."""

import io
import os
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import mido
import numpy as np
import pytest
import soundfile as sf

from sonify.remote.script import write_midi_script

ROOT = Path(__file__).resolve().parents[2]
SCENE = '[scene]\nduration_s = 0.3\n[[object]]\nkind = "pole"\nx_m = 0.3\ny_m = 2.0\n'
PEAK_MB = 200


#: Runs sonify as its own child and writes that child's peak RSS (kB) to argv[1]: the measuring
#: process is small, so the number is sonify's (Linux carries a process's high-water RSS across
#: exec, so a child forked straight from a big pytest process would report pytest's).
WRAPPER = ("import resource, subprocess, sys\n"
           "code = subprocess.call([sys.executable, '-m', 'sonify', *sys.argv[2:]])\n"
           "open(sys.argv[1], 'w').write(str(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss))\n"
           "sys.exit(code)\n")


def measured(*argv, cwd: Path, timeout: float = 120):
    """(exit status, stdout, stderr, peak RSS MB) of ``python -m sonify ARGV``."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    rss = cwd.parent / f"{cwd.name}.rss"
    proc = subprocess.Popen([sys.executable, "-c", WRAPPER, str(rss), *map(str, argv)], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the wrapper and sonify under it (their own session)
        proc.communicate()
        pytest.fail(f"sonify {' '.join(map(str, argv))} was still running after {timeout} s (not refused up front)")
    return proc.returncode, out, err, int(rss.read_text()) / 1024


def refused_small(d: Path, argv, needle: str):
    before = sorted(os.listdir(d))
    code, out, err, peak = measured(*argv, cwd=d)
    assert code == 2 and out == "" and len(err.splitlines()) == 1, (code, out, err)
    assert err.startswith("sonify: error: ") and needle in err and "Traceback" not in err, err
    assert peak < PEAK_MB, f"peak RSS {peak:.0f} MB"
    assert sorted(os.listdir(d)) == before


def test_a_remote_map_prompt_declared_at_1_hz_is_refused_before_resampling(tmp_path):
    sf.write(str(tmp_path / "slow.wav"), 0.1 * np.sin(np.arange(40000) / 3.0), 1, subtype="PCM_16")  # 80 kB
    assert 70_000 < (tmp_path / "slow.wav").stat().st_size < 90_000
    (tmp_path / "map.toml").write_text('[remote]\npresets = ["visual-system", "default"]\nannounce = "wav"\n'
                                       '[prompts]\n"visual-system" = "slow.wav"\n"default" = "slow.wav"\n')
    write_midi_script(tmp_path / "s.mid", [(0.1, mido.Message("program_change", program=1))])
    (tmp_path / "s.toml").write_text(SCENE)
    refused_small(tmp_path, ["render", "s.toml", "-o", "o.wav", "--remote-script", "s.mid", "--remote-map", "map.toml"],
                  "slow.wav: the WAV prompt lasts 40000 s at its declared 1 Hz")


def crafted_grid_file(path: Path, shape) -> Path:
    """An .npz whose distance array's header claims ``shape`` (float64), its data cut short: the
    size a loader would allocate comes from the header alone."""
    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(head, {"descr": "<f8", "fortran_order": False, "shape": tuple(shape)})
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("distance.npy", head.getvalue() + bytes(4096))
    return path


def test_live_recording_source_gets_the_header_check_render_has(tmp_path):
    crafted_grid_file(tmp_path / "big.npz", (90000, 64, 64))  # 2.9 GB of float64 distances
    for argv in (["render", "big.npz", "-o", "o.wav"], ["live", "--source", "recording:big.npz"]):
        refused_small(tmp_path, argv, "big.npz: 90000 grids of 64x64 are 368640000 values: more than the 134217728 limit")


def test_grid_refuses_a_sequence_over_the_grid_file_budget_before_the_first_frame(tmp_path):
    (tmp_path / "s.toml").write_text(SCENE)
    refused_small(tmp_path, ["grid", "s.toml", "--fps", "1000", "--duration", "600", "-o", "g.npz"],
                  "would be 600000 grids of")


def test_a_sequence_within_the_budget_is_written(tmp_path, run_cli):
    (tmp_path / "s.toml").write_text(SCENE)
    code, out, err = run_cli("grid", tmp_path / "s.toml", "--fps", "20", "-o", tmp_path / "g.npz")
    assert code == 0, err
    from sonify.grid import load_grids

    assert len(load_grids(tmp_path / "g.npz")) == 6  # 0.3 s at 20 fps


def test_bench_seconds_1e12_is_refused_before_it_runs(tmp_path):
    refused_small(tmp_path, ["bench", "--seconds", "1e12"], "--seconds")
