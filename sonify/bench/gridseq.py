"""A long grid sequence (.npz) written frame block by frame block, for render benchmarks and tests.

The walk: a synthetic street of 15x16 cells at 15 fps whose every frame differs (three obstacles
drift towards the walker and recede, a wall on the left, open space above the horizon, a few
unknown cells), deterministic from ``seed``. The file is the ordinary sequence format of
:mod:`sonify.grid` (``distance``/``confidence`` (frames, rows, cols) float32, ``t`` (frames,)
float64, scalars ``hfov_deg``, ``vfov_deg``, ``max_range_m``), deflate-compressed like
``numpy.savez_compressed``, but written in blocks of frames so that an hour-long file never sits
in memory (the writer's memory does not grow with the duration).

This module imports nothing of ours.
"""

from __future__ import annotations

import math
import os
import zipfile
from pathlib import Path

import numpy as np

#: frames generated and written at once (memory: ~1 MB per array)
CHUNK_FRAMES = 1024


def _frames(k0: int, n: int, fps: float, rows: int, cols: int, rng_phase: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """distance, confidence of frames k0 .. k0+n-1 (float32 (n, rows, cols))."""
    t = (k0 + np.arange(n)) / fps
    r = np.arange(rows)[None, :, None]
    c = np.arange(cols)[None, None, :]
    tt = t[:, None, None]
    d = np.full((n, rows, cols), np.inf, dtype=np.float64)
    # ground below the horizon: depth grows towards the middle rows
    ground = rows // 2
    d = np.where(r > ground, 1.2 * rows / np.maximum(r - ground, 1), d)
    # a wall on the left, at 1.5..2.5 m
    d = np.where(c < 2, 1.5 + 0.5 * (1 + np.sin(0.05 * tt + c)), d)
    # three obstacles drifting towards the walker and back, each a few cells wide
    for j in range(3):
        centre = cols * (0.3 + 0.2 * j) + 2.5 * np.sin(0.11 * tt * (j + 1) + rng_phase[j])
        dist = 1.0 + 3.5 * (1 + np.sin(0.07 * tt * (j + 1) + rng_phase[j + 3]))
        inside = (np.abs(c - centre) < 1.5 + j) & (r > 2 + j) & (r < rows - 1)
        d = np.where(inside, np.minimum(d, dist), d)
    # a few unknown cells that move about
    unknown = ((r * 7 + c * 3 + (k0 + np.arange(n))[:, None, None]) % 37) == 0
    d = np.where(unknown, np.nan, d)
    conf = np.where(np.isnan(d), 0.0, 0.6 + 0.4 * np.cos(0.3 * tt + r + c) ** 2)
    return d.astype(np.float32), conf.astype(np.float32)


def _write_member(z: zipfile.ZipFile, name: str, dtype: str, shape: tuple[int, ...], blocks) -> None:
    """One ``name.npy`` member: the .npy header, then ``blocks`` (C-order chunks) as they come."""
    with z.open(name + ".npy", "w", force_zip64=True) as f:
        np.lib.format.write_array_header_1_0(f, {"descr": np.dtype(dtype).str, "fortran_order": False,
                                                  "shape": shape})
        for b in blocks:
            f.write(np.ascontiguousarray(b, dtype=dtype).tobytes())


def write_grid_sequence(path: str | os.PathLike, seconds: float, fps: float = 15.0, rows: int = 15,
                        cols: int = 16, seed: int = 1) -> Path:
    """Write a ``seconds`` long sequence (``round(seconds·fps)`` frames) to ``path``; returns it."""
    path = Path(path)
    n = int(round(seconds * fps))
    if n < 2:
        raise ValueError(f"a sequence needs at least 2 frames, got {n}")
    phase = np.random.default_rng(seed).uniform(0, 2 * math.pi, 6)

    def chunks(which: int):
        for k0 in range(0, n, CHUNK_FRAMES):
            yield _frames(k0, min(CHUNK_FRAMES, n - k0), fps, rows, cols, phase)[which]

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as z:
        _write_member(z, "distance", "<f4", (n, rows, cols), chunks(0))
        _write_member(z, "confidence", "<f4", (n, rows, cols), chunks(1))
        _write_member(z, "t", "<f8", (n,), [np.arange(n) / fps])
        for name, v in (("hfov_deg", 66.0), ("vfov_deg", 50.0), ("max_range_m", 10.0)):
            _write_member(z, name, "<f8", (), [np.float64(v)])
    return path
