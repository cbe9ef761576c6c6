"""Stimulus-batch benchmark: stimuli per second for the ``visual-system-combined`` battery (75 trials
of 2 s at 48 kHz stereo) rendered end to end by ``sonify stimuli`` (table check, preset, scene ray
cast per frame, encoder, AudioEngine, ramps, WAV + sidecar, hashes, manifest) with 1 and 2 jobs,
and, as the peer in the same run, the same tones made with slab (``slab.Sound.tone`` per voice at
the voice's pitch, scaled by its level and pan gains, summed, slab's 10 ms raised-cosine ramp,
``Sound.write`` to a WAV). slab only synthesises given tones: the voices are taken from sonify's
own encoder first, outside the timing. slab is optional (``pip install slab``); without it the peer
is reported as missing. Nothing here asserts a wall time.

Run it alone with ``python -m sonify.bench.stimuli`` (prints JSON); ``sonify bench`` re-runs
itself without the BLAS-slowing variables (see sonify.bench.env) and can include :func:`bench_stimuli`.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

BATTERY = "visual-system-combined"


REPEATS = 3  # best of: the machines are shared, one slow run says little


def _sonify_rate(trials, jobs: int, root: Path, repeats: int = REPEATS) -> float:
    from sonify.experiments.batch import run_batch
    from sonify.experiments.prepare import Options

    best = float("inf")
    for k in range(repeats):
        out = root / f"jobs{jobs}-{k}"
        t = time.perf_counter()
        res = run_batch(trials, Options(out_dir=out, force=True), jobs=jobs, progress="none")
        best = min(best, time.perf_counter() - t)
        if res.failures or res.rendered != len(trials):
            raise RuntimeError(f"bench: {len(res.failures)} failures: {res.failures[:1]}")
    return len(trials) / best


def _voices(trials) -> list[tuple[float, list[tuple[float, float, float, float]]]]:
    """Per trial: (duration, [(freq, amplitude, left gain, right gain)]) from sonify's encoder."""
    from sonify.experiments.pictures import middle_snapshot
    from sonify.experiments.prepare import Options, prepare
    from sonify.audio.pan import pan_gains

    out = []
    for t in trials:
        p = prepare(t, Options(out_dir=Path(".")))
        (grid, cues), = middle_snapshot(p)
        bank = cues.bank
        gl, gr = pan_gains(p.resolved.audio, bank.azimuth_deg, bank.freq_hz)
        ref = 10 ** (p.reference_dbfs / 20)
        out.append((t.duration_s, [(float(f), float(g * ref), float(abs(a)), float(abs(b)))
                                   for f, g, a, b in zip(bank.freq_hz, bank.gain, gl, gr)]))
    return out


def _slab_rate(voices, root: Path, sr: int = 48000, repeats: int = REPEATS) -> float:
    import slab

    best = float("inf")
    for k in range(repeats):
        out = root / f"slab-{k}"
        out.mkdir(parents=True, exist_ok=True)
        t = time.perf_counter()
        for i, (dur, vs) in enumerate(voices):
            data = np.zeros((int(round(dur * sr)), 2))
            for f, amp, gl, gr in vs:
                tone = slab.Sound.tone(frequency=f, duration=dur, samplerate=sr, n_channels=1)
                data += tone.data[:, :1] * (amp * np.array([gl, gr]))
            snd = slab.Sound(data, samplerate=sr).ramp(when="both", duration=0.01)
            snd.write(str(out / f"s{i:03d}.wav"), normalise=False, fmt="WAV")
        best = min(best, time.perf_counter() - t)
    return len(voices) / best


def bench_stimuli(limit: int | None = None) -> dict[str, Any]:
    """Stimuli per second for the combined battery: sonify with 1 and 2 jobs, slab as the peer."""
    from sonify.experiments.batch import load_trials

    trials, _ = load_trials(None, BATTERY, limit)
    result: dict[str, Any] = {
        "battery": f"{BATTERY}: {len(trials)} stimuli of {trials[0].duration_s:g} s, 48000 Hz stereo, FLOAT WAV + sidecar",
        "cpus": os.cpu_count(),
        "timing": f"best of {REPEATS} runs each",
    }
    with tempfile.TemporaryDirectory(prefix="sonify-bench-stimuli-") as tmp:
        root = Path(tmp)
        _sonify_rate(trials[:2], 1, root / "warm")  # imports, entry points, caches
        result["sonify_stimuli_per_s_1_job"] = round(_sonify_rate(trials, 1, root), 1)
        result["sonify_stimuli_per_s_2_jobs"] = round(_sonify_rate(trials, 2, root), 1)
        try:
            import slab  # noqa: F401
        except ImportError:
            result["slab_stimuli_per_s"] = None
            result["slab"] = "not installed (pip install slab)"
        else:
            voices = _voices(trials)
            result["slab_stimuli_per_s"] = round(_slab_rate(voices, root), 1)
            result["slab"] = f"slab {slab.__version__}: Sound.tone per voice, summed, ramp, write (voices given)"
            result["sonify_1_job_vs_slab"] = round(result["sonify_stimuli_per_s_1_job"] / result["slab_stimuli_per_s"], 2)
    result["audio_seconds_per_s_2_jobs"] = round(result["sonify_stimuli_per_s_2_jobs"] * trials[0].duration_s, 1)
    return result


if __name__ == "__main__":
    print(json.dumps(bench_stimuli(), indent=2))
