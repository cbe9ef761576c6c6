"""``sonify bench``: run every benchmark and report it as plain text or JSON.

Each benchmark reports ratios against a baseline measured in the same run (never a bare wall time):
the audio engine against a naive renderer (:mod:`sonify.bench.audio`), the belt encoders against the
tonal encoder (:mod:`sonify.bench.belt`), stimulus batches against slab (:mod:`sonify.bench.stimuli`),
the stereo front end against the bare OpenCV matcher (``sonify.stereo.bench``) and, on request, live
output on a paced JACK dummy server and the ALSA null device (:mod:`sonify.bench.live`).
"""

from __future__ import annotations

import os
from typing import Any, Callable

from sonify.bench.audio import bench_audio
from sonify.bench.belt import bench_belt
from sonify.bench.encoders import bench_encoders
from sonify.bench.env import UNSET_NOTE
from sonify.bench.live import bench_live
from sonify.bench.render import bench_render
from sonify.bench.stimuli import bench_stimuli


def run_all(seconds: float = 60.0, live: bool = False,
            on_stage: Callable[[str, int, int], None] | None = None) -> dict[str, Any]:
    """Every benchmark, one section each; ``seconds`` is the audio timeline (and each live run).
    ``on_stage(name, n, total)`` is called before each section (for the caller's progress)."""
    from sonify.stereo.bench import bench_frontend  # OpenCV: loaded only when the benchmark runs

    results: dict[str, Any] = {"environment": {
        "unset_for_this_run": os.environ.get(UNSET_NOTE, ""),
        "threads": os.environ.get("OPENBLAS_NUM_THREADS", "default"),
    }}
    stages: list[tuple[str, Callable[[], Any]]] = [
        ("audio", lambda: bench_audio(seconds)), ("belt", lambda: flatten(bench_belt())),
        ("encoders", lambda: flatten(bench_encoders())), ("stimuli", bench_stimuli), ("render", bench_render),
        ("frontend", lambda: bench_frontend(frames=10))]
    if live:
        stages.append(("live", lambda: flatten(bench_live(seconds=seconds))))
    for n, (name, bench) in enumerate(stages, 1):
        if on_stage is not None:
            on_stage(name, n, len(stages))
        results[name] = bench()
    return results


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested result dicts as one level of 'a.b' keys, for the plain-text report."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def format_results(results: dict[str, Any]) -> str:
    """The plain-text report: a note on unset variables, then ``[section]`` and ``  key: value`` lines
    (floats to 4 significant digits); the front end as its own table."""
    lines = []
    env = results.get("environment", {})
    if env.get("unset_for_this_run"):
        lines.append(f"note: {env['unset_for_this_run']} unset for this benchmark run (they slow numpy's BLAS here)")
    for section, values in results.items():
        if section == "environment":
            continue
        if section == "frontend":  # a table reads better than flattened keys
            from sonify.stereo.bench import format_report

            lines.append("[frontend]")
            lines.extend("  " + line for line in format_report(values).splitlines())
            continue
        lines.append(f"[{section}]")
        for k, v in values.items():
            lines.append(f"  {k}: {v:.4g}" if isinstance(v, float) else f"  {k}: {v}")
    return "\n".join(lines)
