"""End-to-end render benchmark (the ``[render]`` section of ``sonify bench``): ``sonify render`` of
a grid sequence file to a WAV on disk, each run a child process, against the engine alone and a
naive per-cell numpy synthesiser measured in the same run.

The input: 15x16 grids at 15 fps (:func:`sonify.bench.gridseq.write_grid_sequence`, every frame
different), rendered with the default preset at 48 kHz stereo float. Reported:

- ``end_to_end_marginal_x_realtime``: (long - short) audio seconds / (long - short) wall seconds
  of the two ``sonify render`` children, so start-up (imports, opening the file) cancels out;
  ``end_to_end_marginal_cpu_x_realtime``: the same over the children's CPU seconds (user +
  system, ``resource.getrusage(RUSAGE_CHILDREN)`` of a wrapper that ran only that child), steadier
  than wall time on a shared machine (another process's load stretches wall time, not CPU time);
- ``marginal_x_realtime.<grid|scene>.<preset>`` (and ``marginal_cpu_x_realtime.…``, CPU): the same
  for the grid sequence with ``default`` and for a scene input (the built-in demo street, 15x16
  with supersample 6, a person walking) with ``visual-system`` and ``default`` (:data:`OTHER_RUNS`);
- ``engine_x_realtime`` / ``naive_x_realtime``: the same cues (the short sequence's, visual-system)
  through the engine an offline render uses (:func:`sonify.render.offline.new_offline_engine`: the
  chunked engine), alone, in memory, and through the naive synthesiser (one np.sin per sounding
  cell per frame, its first 10 s); ``engine_block_x_realtime``: the per-block AudioEngine (the live
  path and the reference) on those cues; ``engine_x_realtime.default``: the offline engine on the
  ``default`` preset's cues; ``encode_ms_per_frame`` (and ``.default``): the encoder alone, frame
  by frame (``encode``); ``encode_many_ms_per_frame`` (and ``.default``): the path a render takes
  (``Resolved.encode_many``, :data:`sonify.pipeline.ENCODE_CHUNK` frames at a time, contained);
- ``end_to_end_vs_engine`` (and ``end_to_end_vs_engine.grid.default``): the end-to-end marginal
  speed over the engine alone, same preset, same run: how much of the engine's speed a whole
  render keeps (1 = the rest of the render costs nothing);
- ``peak_rss_mib``: each child's peak RSS (``resource.getrusage(RUSAGE_CHILDREN)`` of a wrapper
  process that ran only that child), for the short, long and ``memory_s`` (an hour) renders: a
  streamed render's memory does not grow with the duration.

Children run without the BLAS-slowing variables (:func:`sonify.bench.env.clean_env`), one thread.
Nothing here asserts a wall time.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from typing import Any, NamedTuple

#: The wrapper: runs one ``sonify render`` and prints its wall time, the child's CPU time (user +
#: system, s) and its peak RSS (KiB): this process waits for that one child only, so RUSAGE_CHILDREN
#: is that child's.
_WRAPPER = textwrap.dedent("""
    import resource, subprocess, sys, time
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "sonify", "render", *sys.argv[1:]], capture_output=True, text=True)
    wall = time.perf_counter() - t
    if p.returncode:
        sys.exit(p.stderr.strip() or f"sonify render exited {p.returncode}")
    u = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(wall, u.ru_utime + u.ru_stime, u.ru_maxrss)
""")


class Run(NamedTuple):
    """One ``sonify render`` child: wall seconds, CPU seconds (user + system), peak RSS MiB."""

    wall_s: float
    cpu_s: float
    rss_mib: float


def run_render(npz: Path, wav: Path, extra: tuple[str, ...] = ()) -> Run:
    """Wall and CPU seconds and peak RSS of ``sonify render NPZ -o WAV`` in a clean child."""
    from sonify.bench.env import clean_env

    env, _ = clean_env(pythonpath=True, OPENBLAS_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", _WRAPPER, str(npz), "-o", str(wav), *extra], env=env,
                         capture_output=True, text=True)
    if out.returncode:
        raise RuntimeError(f"sonify render failed: {out.stderr.strip()}")
    wall, cpu, kib = out.stdout.split()
    return Run(float(wall), float(cpu), int(kib) / 1024.0)


def marginal(audio_s: float, short: Run, long: Run) -> tuple[float, float]:
    """(wall, CPU) marginal speed: the extra audio seconds of the long render over the extra wall
    and the extra child CPU seconds it took (start-up cancels out)."""
    return (audio_s / max(long.wall_s - short.wall_s, 1e-9), audio_s / max(long.cpu_s - short.cpu_s, 1e-9))


def _engine_alone(npz: Path, seconds: float, preset: str, naive: bool = False) -> dict[str, float]:
    """The engine-alone figures for ``preset``'s cues of the sequence (see the module docstring):
    the offline (chunked) engine, and with ``naive`` the per-block engine and the naive synthesiser."""
    from sonify.audio.engine import AudioEngine
    from sonify.bench.audio import _best_of, naive_render
    from sonify.inputs.open import open_input
    from sonify.pipeline import ENCODE_CHUNK, resolve
    from sonify.preset import load_preset
    from sonify.render.offline import new_offline_engine, offline_block, render_timeline

    r = resolve(load_preset(preset))
    tl = open_input(str(npz), r)
    grids = list(tl.grids())
    state = r.new_encoder_state()
    t = time.perf_counter()
    cues = [r.encoder.encode(g, state) for g in grids]
    t_encode = time.perf_counter() - t
    state = r.new_encoder_state()
    t = time.perf_counter()
    for k in range(0, len(grids), ENCODE_CHUNK):   # as the render encodes: a chunk at a time, contained
        r.encode_many(grids[k:k + ENCODE_CHUNK], state)
    t_many = time.perf_counter() - t
    sr = r.audio.sample_rate
    t_engine = _best_of(lambda: render_timeline(cues, new_offline_engine(r.audio, tl.fps, chunked=True), seconds), 3)
    suffix = "" if preset == "visual-system" else f".{preset}"
    out = {f"engine_x_realtime{suffix}": round(seconds / t_engine, 1),
           f"encode_ms_per_frame{suffix}": round(1000 * t_encode / len(grids), 3),
           f"encode_many_ms_per_frame{suffix}": round(1000 * t_many / len(grids), 3)}
    if naive:
        t_block = _best_of(lambda: render_timeline(cues, AudioEngine(r.audio, block=offline_block(sr, tl.fps)),
                                                   seconds), 3)
        naive_s = min(seconds, 10.0)
        t_naive = _best_of(lambda: naive_render([c for c in cues if c.t < naive_s], r.audio, naive_s, sr), 1)
        out["engine_block_x_realtime"] = round(seconds / t_block, 1)
        out["naive_x_realtime"] = round(naive_s / t_naive, 1)
    return out


def _engine_and_naive(npz: Path, seconds: float) -> dict[str, float]:
    """The engine-alone baselines of both grid presets (visual-system with the naive one)."""
    return {**_engine_alone(npz, seconds, "visual-system", naive=True), **_engine_alone(npz, seconds, "default")}


#: The other (input, preset) pairs whose marginal speed the section reports beside the grid
#: sequence with visual-system: every shipped tonal preset on both kinds of input.
OTHER_RUNS = (("grid", "default"), ("scene", "visual-system"), ("scene", "default"))


def marginal_runs(npz: dict[float, Path], d: Path, short_s: float, long_s: float) -> dict[str, float]:
    """``marginal_x_realtime.<input>.<preset>`` for :data:`OTHER_RUNS`: as the headline figure,
    (long - short) audio seconds over (long - short) wall seconds of two ``sonify render``
    children; the scene input is the built-in demo street (15x16, supersample 6) for that long."""
    from importlib.resources import files

    scene = Path(str(files("sonify") / "data" / "demo-street.toml"))
    out = {}
    for kind, preset in OTHER_RUNS:
        runs = {}
        for s in (short_s, long_s):
            src, extra = (npz[s], ()) if kind == "grid" else (scene, ("--duration", f"{s:g}"))
            runs[s] = run_render(src, d / "other.wav", ("--preset", preset, *extra))
        wall, cpu = marginal(long_s - short_s, runs[short_s], runs[long_s])
        out[f"marginal_x_realtime.{kind}.{preset}"] = round(wall, 1)
        out[f"marginal_cpu_x_realtime.{kind}.{preset}"] = round(cpu, 1)
    return out


def bench_render(short_s: float = 60.0, long_s: float = 600.0, memory_s: float | None = 3600.0) -> dict[str, Any]:
    """The ``[render]`` section: see the module docstring. ``memory_s`` None skips the hour."""
    from sonify.bench.gridseq import write_grid_sequence

    with tempfile.TemporaryDirectory(prefix="sonify-bench-render-") as tmp:
        d = Path(tmp)
        runs: dict[float, Run] = {}
        for s in [short_s, long_s] + ([memory_s] if memory_s else []):
            npz = write_grid_sequence(d / f"walk{s:g}.npz", s)
            runs[s] = run_render(npz, d / "out.wav")
            side = json.loads((d / "out.json").read_text())
            if side["frames"] != round(s * 15):
                raise RuntimeError(f"sonify render played {side['frames']} frames of {round(s * 15)}")
            (d / "out.wav").unlink()
            if s not in (short_s, long_s):
                npz.unlink()
        others = marginal_runs({s: d / f"walk{s:g}.npz" for s in (short_s, long_s)}, d, short_s, long_s)
        baseline = _engine_and_naive(d / f"walk{short_s:g}.npz", short_s)
    short, long = runs[short_s], runs[long_s]
    wall, cpu = marginal(long_s - short_s, short, long)
    out: dict[str, Any] = {
        "input": f"{short_s:g} s and {long_s:g} s grid sequences, 15x16 at 15 fps, visual-system, 48000 Hz float WAV",
        "end_to_end_marginal_x_realtime": round(wall, 1),
        "end_to_end_marginal_cpu_x_realtime": round(cpu, 1),
        f"end_to_end_{short_s:g}s_x_realtime": round(short_s / short.wall_s, 1),
        f"end_to_end_{long_s:g}s_x_realtime": round(long_s / long.wall_s, 1),
        **others,
        **baseline,
        "end_to_end_vs_engine": round(wall / baseline["engine_x_realtime"], 3),
        "end_to_end_vs_engine.grid.default": round(others["marginal_x_realtime.grid.default"]
                                                   / baseline["engine_x_realtime.default"], 3),
        "end_to_end_vs_naive": round(wall / baseline["naive_x_realtime"], 1),
        f"peak_rss_mib_{short_s:g}s": round(short.rss_mib, 1),
        f"peak_rss_mib_{long_s:g}s": round(long.rss_mib, 1),
    }
    if memory_s:
        out[f"peak_rss_mib_{memory_s:g}s"] = round(runs[memory_s].rss_mib, 1)
        out[f"peak_rss_growth_mib_{long_s:g}s_to_{memory_s:g}s"] = round(runs[memory_s].rss_mib - long.rss_mib, 1)
    return out
