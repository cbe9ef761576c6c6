"""Stimulus-batch benchmark (issue 22's case): stimuli per second for 200 binaural 0.5 s tones with
10 ms raised-cosine ramps written as WAV, sonify against slab, each in a fresh process.

The trial table is generated (:func:`tone_table`): the ``visual-system`` preset under the
``itd_ild`` pan law (the binaural law the experiments use), one object a row at 0.5, 1 or 2 m on
a cell centre of its 15 x 16 grid (azimuths and elevations spread over the whole view), 0.5 s,
``ramp_ms`` 10. sonify runs it as ``python -m sonify stimuli TABLE -o DIR --jobs N`` (N = 1 and
2) in a child process, so the time includes process start, imports, the table check, the presets,
the ray cast, the encoder, the engine, the ramps and writing each WAV + sidecar + the manifest. The
peer is slab (``pip install slab``, the ``bench`` extra), also a fresh child, making the same tones:
per voice ``slab.Binaural.tone`` at the voice's pitch, scaled to its level, ``itd`` (Woodworth's,
as sonify's law) and ``ild`` (sonify's law's level difference), summed, ``ramp`` 10 ms, ``write``
to a WAV. slab only synthesises given tones: the voices come from sonify's encoder first, outside
the timing. Without slab the peer is reported as missing. The runs are interleaved (sonify 1 job,
2 jobs, slab, then again) and each rate is the best of :data:`REPEATS` (the machines are shared).
Reported: stimuli per second, the ratios against slab, and each side's start-up alone (sonify:
``stimuli --battery list``; slab: ``import slab``) and slab's loop rate inside its process, which
show how much of a 200-stimulus batch is process start. Nothing here asserts a wall time.

Run it alone with ``python -m sonify.bench.stimuli`` (prints JSON); ``sonify bench`` re-runs
itself without the BLAS-slowing variables (see sonify.bench.env) and includes :func:`bench_stimuli`.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

TONES = 200
TONE_S = 0.5
RAMP_MS = 10.0
PRESET = "visual-system"
PAN_LAW = "itd_ild"
DISTANCES_M = (0.5, 1.0, 2.0)
REPEATS = 3  # best of: the machines are shared, one slow run says little
WARM_TONES = 2  # the untimed first round's table
#: issue 22: sonify's stimuli per second over slab's, with 1 job and with 2
REQUIRED = {"sonify_1_job_vs_slab": 1.0, "sonify_2_jobs_vs_slab": 1.8}

#: The peer's program (run with ``python -c``; argv: the tones' JSON, the output folder). It imports
#: only slab and json, and prints its loop's own wall time (s) for the start-up split.
SLAB_PROGRAM = """
import json, sys, time
import slab
spec = json.load(open(sys.argv[1]))
t0 = time.perf_counter()
for name, dur, sr, ramp_s, voices in spec:
    snd = None
    for freq, amp, itd_s, ild_db in voices:
        tone = slab.Binaural.tone(frequency=freq, duration=dur, samplerate=sr)
        tone.data *= amp
        tone = tone.itd(duration=itd_s).ild(dB=ild_db)
        snd = tone if snd is None else snd + tone
    snd.ramp(when="both", duration=ramp_s).write(sys.argv[2] + "/" + name, normalise=False, fmt="WAV")
print(time.perf_counter() - t0)
"""


def tone_table(path: Path, n: int = TONES) -> Path:
    """Write the benchmark's trial table: ``n`` objects of ``TONE_S`` s with ``RAMP_MS`` ramps
    under ``PAN_LAW``, row k at column 7k mod 16 and row 4k mod 15 of the preset's grid (cell
    centres, so each sounds as one cell at its requested angles), distance cycling DISTANCES_M."""
    from sonify.experiments.trials import rows_to_csv
    from sonify.grid import cell_angles_deg

    az = [round(float(a), 3) for a in cell_angles_deg(16, 60.0)]
    el = [round(-float(a), 3) + 0.0 for a in cell_angles_deg(15, 45.0)]  # row 0 (top) first
    header = ["trial_id", "preset", "duration_s", "ramp_ms", "azimuth_deg", "elevation_deg", "distance_m",
              "set.audio.pan_law"]
    rows = [{"trial_id": f"tone-{k + 1:03d}", "preset": PRESET, "duration_s": f"{TONE_S:g}", "ramp_ms": f"{RAMP_MS:g}",
             "azimuth_deg": f"{az[(7 * k) % 16]:g}", "elevation_deg": f"{el[(4 * k) % 15]:g}",
             "distance_m": f"{DISTANCES_M[k % len(DISTANCES_M)]:g}", "set.audio.pan_law": PAN_LAW}
            for k in range(n)]
    path.write_text(rows_to_csv(header, rows), encoding="utf-8")
    return path


def slab_tones(table: Path) -> list:
    """The peer's work, per trial: [WAV name, duration s, rate Hz, ramp s, [(freq Hz, amplitude,
    ITD s, ILD dB) per voice]], from sonify's own encoder at the middle of the stimulus (the voices
    at their placed azimuth): the level is the voice's gain at the trial's reference level, the ITD
    Woodworth's for that azimuth (negative: the source is to the left, as slab's ``itd`` takes it)
    and the ILD the level difference of sonify's ``itd_ild`` gains (left over right, dB)."""
    import numpy as np

    from sonify.audio.binaural import woodworth_itd_s
    from sonify.audio.pan import pan_gains
    from sonify.experiments.pictures import middle_snapshot
    from sonify.experiments.prepare import Options, prepare
    from sonify.experiments.trials import parse_table

    out = []
    for t in parse_table(table):
        p = prepare(t, Options(out_dir=table.parent))
        (_grid, cues), = middle_snapshot(p)
        bank = cues.bank
        gl, gr = pan_gains(p.resolved.audio, bank.azimuth_deg, bank.freq_hz)
        ref = 10 ** (p.reference_dbfs / 20)
        itd = np.atleast_1d(woodworth_itd_s(np.asarray(bank.azimuth_deg, float)))
        voices = [(float(f), float(g * ref), float(d), float(20 * np.log10(abs(a) / abs(b))))
                  for f, g, d, a, b in zip(bank.freq_hz, bank.gain, itd, gl, gr) if g > 0]
        out.append([f"{t.trial_id}.wav", t.duration_s, p.resolved.audio.sample_rate, t.ramp_ms / 1000, voices])
    return out


def _timed(cmd: list[str], cwd: Path, env: dict[str, str]) -> tuple[float, str]:
    """Wall seconds of one child process (and its stdout); a failure raises with its stderr."""
    t = time.perf_counter()
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    secs = time.perf_counter() - t
    if done.returncode != 0:
        raise RuntimeError(f"bench: {' '.join(cmd[:4])} ... failed ({done.returncode}): "
                           f"{done.stderr.strip().splitlines()[-1:] or ''}")
    return secs, done.stdout


def _work(folder: Path, n: int, slab: bool) -> tuple[Path, Path | None]:
    """The trial table of ``n`` tones in ``folder`` and (with slab) the peer's tones as JSON."""
    folder.mkdir()
    table = tone_table(folder / "tones.csv", n)
    if not slab:
        return table, None
    spec = folder / "slab-tones.json"
    spec.write_text(json.dumps(slab_tones(table)), encoding="utf-8")
    return table, spec


def _round(root: Path, work: tuple[Path, Path | None], env: dict[str, str]) -> dict[str, float]:
    """One round in ``root``: the wall seconds of sonify with 1 and 2 jobs, of sonify's start-up
    alone, and (with slab's tones given) of slab's program, of ``import slab`` and of its loop."""
    py, (table, spec) = sys.executable, work
    root.mkdir()
    runs = {f"sonify_{j}": [py, "-m", "sonify", "stimuli", str(table), "--jobs", str(j), "--quiet", "-o",
                            str(root / f"sonify-{j}")] for j in (1, 2)}
    runs["sonify_startup"] = [py, "-m", "sonify", "stimuli", "--battery", "list"]
    if spec is not None:
        (root / "slab").mkdir()
        runs["slab"] = [py, "-c", SLAB_PROGRAM, str(spec), str(root / "slab")]
        runs["slab_startup"] = [py, "-c", "import slab"]
    secs = {}
    for name, cmd in runs.items():
        secs[name], stdout = _timed(cmd, root, env)
        if name == "slab":
            secs["slab_loop"] = float(stdout.split()[-1])
    return secs


def _have_slab() -> bool:
    import importlib.util

    return importlib.util.find_spec("slab") is not None


def _slab_version() -> str:
    """slab's installed version, or "(version unknown)" where it has no package metadata."""
    import importlib.metadata

    try:
        return importlib.metadata.version("slab")
    except importlib.metadata.PackageNotFoundError:
        return "(version unknown)"


def child_env(pycache: Path) -> dict[str, str]:
    """The children's environment: this one, with Python's bytecode cached in ``pycache`` even
    where PYTHONDONTWRITEBYTECODE is set (as on these machines: every process then compiles
    sonify's ~110 modules again, 0.3 s, which an installed sonify never does; slab's installed
    modules have their bytecode), so both sides start as they would after ``pip install``."""
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env["PYTHONPYCACHEPREFIX"] = str(pycache)
    return env


def bench_stimuli(n: int = TONES, repeats: int = REPEATS, peer: bool = True) -> dict[str, Any]:
    """Stimuli per second for ``n`` binaural tones: sonify with 1 and 2 jobs and slab, each run a
    fresh process, interleaved, best of ``repeats`` after one untimed round (the bytecode cached,
    :func:`child_env`); the ratios against slab and the start-ups. ``peer=False``: sonify alone."""
    result: dict[str, Any] = {
        "case": f"{n} binaural {TONE_S:g} s tones ({PRESET}, pan law {PAN_LAW}, {RAMP_MS:g} ms raised-cosine ramps, "
                "48000 Hz), each a WAV; every run a fresh process",
        "cpus": os.cpu_count(),
        "timing": f"best of {repeats} interleaved runs each, after one untimed round (bytecode cached)",
    }
    slab = peer and _have_slab()
    best: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="sonify-bench-stimuli-") as tmp:
        root = Path(tmp)
        env = child_env(root / "pycache")
        _round(root / "warm", _work(root / "warm-tones", WARM_TONES, slab), env)  # untimed: caches the bytecode
        work = _work(root / "tones", n, slab)
        for k in range(repeats):
            for name, secs in _round(root / f"round-{k}", work, env).items():
                best[name] = min(best.get(name, secs), secs)
    result["sonify_stimuli_per_s_1_job"] = round(n / best["sonify_1"], 1)
    result["sonify_stimuli_per_s_2_jobs"] = round(n / best["sonify_2"], 1)
    result["sonify_2_jobs_vs_1"] = round(best["sonify_1"] / best["sonify_2"], 2)
    result["sonify_startup_s"] = round(best["sonify_startup"], 2)
    if not slab:
        result["slab_stimuli_per_s"] = None
        result["slab"] = "not installed (pip install slab)" if peer else "not run"
        return result
    result["slab_stimuli_per_s"] = round(n / best["slab"], 1)
    result["slab_loop_stimuli_per_s"] = round(n / best["slab_loop"], 1)
    result["slab_startup_s"] = round(best["slab_startup"], 2)
    result["slab"] = (f"slab {_slab_version()}: Binaural.tone per voice, itd, ild, summed, ramp, "
                      "write (voices given)")
    for j, key in ((1, "sonify_1_job_vs_slab"), (2, "sonify_2_jobs_vs_slab")):
        result[key] = round(best["slab"] / best[f"sonify_{j}"], 2)
    result["required"] = ", ".join(f"{k} >= {v:g}" for k, v in REQUIRED.items())
    return result


if __name__ == "__main__":
    print(json.dumps(bench_stimuli(), indent=2))
