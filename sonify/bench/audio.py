"""Audio engine benchmark (the ``[audio]`` section of ``sonify bench``): speed as ratios against a
baseline measured in the same run.

The timeline: 60 s at 15 fps of 15x16 grids (a moving synthetic street, every frame different, so
every frame starts a gain ramp) rendered at 48 kHz stereo by the AudioEngine, against a naive
renderer in the same process (one numpy sine per sounding cell per frame, summed). Results are
× real time; nothing here asserts a wall time.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable

import numpy as np


def _best_of(fn: Callable[[], Any], repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def bench_grids(seconds: float, fps: float = 15.0, rows: int = 15, cols: int = 16):
    """A deterministic busy street: walls on both sides, poles, boxes and people drifting
    towards the camera; every frame differs. 15x16 cells."""
    from sonify.scene import Camera, Scene, SceneObject

    rng = np.random.default_rng(1)
    walls = (SceneObject(kind="wall", start_m=(-2.2, 0.5), end_m=(-2.2, 12.0), height_m=2.5),
             SceneObject(kind="wall", start_m=(2.4, 0.5), end_m=(2.4, 12.0), height_m=1.2))
    objects = walls + tuple(
        SceneObject(kind=str(rng.choice(["pole", "box", "person"])), x_m=float(rng.uniform(-1.8, 1.8)),
                    y_m=float(rng.uniform(2, 9)), width_m=float(rng.uniform(0.3, 1.2)), height_m=float(rng.uniform(0.8, 2.5)),
                    radius_m=0.15, velocity_mps=(float(rng.uniform(-0.2, 0.2)), -float(rng.uniform(0.02, 0.12))))
        for _ in range(8))
    scene = Scene(camera=Camera(height_m=1.2, pitch_deg=10, max_range_m=8), objects=objects)
    n = int(round(seconds * fps))
    return [scene.grid(rows, cols, k / fps, supersample=2) for k in range(n)]


def naive_render(cues_list, params, duration_s: float, sr: int) -> np.ndarray:
    """The baseline: for each frame, one np.sin per sounding voice over the frame's samples."""
    from sonify.audio.pan import pan_gains

    total = int(round(duration_s * sr))
    out = np.zeros((total, 2), dtype=np.float32)
    ref = 10.0 ** (params.master_gain_db / 20.0)
    for i, c in enumerate(cues_list):
        start = int(round(c.t * sr))
        end = int(round(cues_list[i + 1].t * sr)) if i + 1 < len(cues_list) else total
        if start >= total:
            break
        end = min(end, total)
        t = np.arange(start, end) / sr
        bank = c.bank
        gl, gr = pan_gains(params, bank.azimuth_deg)
        for f, g, l, r in zip(bank.freq_hz, bank.gain, gl, gr):
            s = (g * ref) * np.sin(2 * np.pi * f * t)
            out[start:end, 0] += s * l
            out[start:end, 1] += s * r
    return out


def bench_audio(seconds: float = 60.0) -> dict[str, Any]:
    """Engine and naive renders of the same cues: × real time each, their ratio, and the encode cost.

    The naive baseline renders at most 10 s (it is slow); every rate is audio seconds per wall second.
    """
    from sonify.encoders.tonal import TonalEncoder
    from sonify.render.offline import render_timeline
    from sonify.render.offline import offline_block
    from sonify.audio.engine import AudioEngine, AudioParams

    fps, sr = 15.0, 48000
    grids = bench_grids(seconds, fps)
    enc = TonalEncoder()
    state = enc.new_state()
    t = time.perf_counter()
    cues = [enc.encode(g, state) for g in grids]
    t_encode = time.perf_counter() - t
    voices = float(np.mean([len(c.bank) for c in cues]))
    params = AudioParams(sample_rate=sr)
    t_engine = _best_of(lambda: render_timeline(cues, AudioEngine(params, block=offline_block(sr, fps)), seconds), 3)
    naive_s = min(seconds, 10.0)
    naive_cues = [c for c in cues if c.t < naive_s]
    t_naive = _best_of(lambda: naive_render(naive_cues, params, naive_s, sr), 1)
    return {
        "timeline": f"{seconds:g} s, {fps:g} fps, 15x16 grids, {sr} Hz stereo, {voices:.0f} sounding cells per frame on average",
        "engine_x_realtime": round(seconds / t_engine, 1),
        "naive_x_realtime": round(naive_s / t_naive, 1),
        "engine_vs_naive": round((seconds / t_engine) / (naive_s / t_naive), 1),
        "encode_ms_per_frame": round(1000 * t_encode / len(grids), 3),
        "end_to_end_x_realtime": round(seconds / (t_engine + t_encode), 1),
    }
