"""A stimulus batch's worker pool, the parts that do not touch the batch's own state: how the
groups are given out (contiguous, balanced chunks), what is imported before the workers fork,
and how the workers are stopped when the parent is interrupted. Times in seconds."""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

#: a worker's chunks: about this many per worker (the pool gives the next to whichever is free, so
#: uneven stimuli still balance), at most CHUNK_MAX groups each (progress arrives chunk by chunk)
CHUNKS_PER_WORKER, CHUNK_MAX = 4, 8


def chunks(n: int, workers: int) -> list[range]:
    """Groups 0..n-1 in contiguous chunks of equal size (the last may be shorter)."""
    size = max(1, min(CHUNK_MAX, -(-n // (workers * CHUNKS_PER_WORKER))))
    return [range(a, min(n, a + size)) for a in range(0, n, size)]


def warm_imports() -> None:
    """Import what rendering a stimulus imports on first use (the engine, the offline renderer,
    the inputs, the sidecar, the WAV writer) before the workers fork, so they share it."""
    import importlib

    for name in ("sonify.audio.engine", "sonify.render.offline", "sonify.render.sidecar", "sonify.audio.wav",
                 "sonify.inputs.open", "sonify.inputs.timeline"):
        importlib.import_module(name)


def stop_pool(pool, out: Path, wait_s: float = 5.0) -> None:
    """End a batch's workers now (the parent was interrupted, or failed): pending trials cancelled,
    each worker sent SIGTERM (which ends it at once: sonify.experiments.batch.die_with_parent), waited for
    (SIGKILL after ``wait_s`` seconds), then the temporaries the workers left in ``out`` removed
    (their processes are gone, so :func:`sonify.files.clean_stale` takes them)."""
    from sonify.files import clean_stale

    procs = list((getattr(pool, "_processes", None) or {}).values())  # the executor's worker processes
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    deadline = time.monotonic() + wait_s
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(max(0.0, deadline - time.monotonic()))
            if p.is_alive():
                p.kill()
                p.join(1.0)
    clean_stale(out)
