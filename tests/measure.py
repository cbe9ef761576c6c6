"""Measuring tools for the tests: everything is measured on rendered output."""

from __future__ import annotations

import numpy as np


def dominant_freq(x: np.ndarray, sr: int) -> float:
    """Frequency (Hz) of the strongest FFT bin of ``x`` (mono), refined by parabolic interpolation."""
    x = np.asarray(x, dtype=np.float64)
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    k = int(np.argmax(spec[1:]) + 1)
    if 1 <= k < len(spec) - 1:
        a, b, c = np.log(spec[k - 1:k + 2] + 1e-30)
        k = k + 0.5 * (a - c) / (a - 2 * b + c)
    return k * sr / len(x)


def rms_db(x: np.ndarray) -> float:
    return 10 * np.log10(np.mean(np.square(np.asarray(x, dtype=np.float64))) + 1e-30)


def allocations(step, n: int) -> tuple[int, int]:
    """(worst transient, retained) bytes traced by tracemalloc over ``n`` calls of ``step()``.

    Transient: for each call, its peak of traced memory above what was traced just before it (every
    temporary it makes, even one freed before it returns: an audio callback must not ask the
    allocator for a block of samples). Retained: what is still traced after the ``n`` calls that
    was not before (what accumulates)."""
    import tracemalloc

    tracemalloc.start()
    try:
        start = tracemalloc.get_traced_memory()[0]
        worst = 0
        for _ in range(n):
            base = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            step()
            worst = max(worst, tracemalloc.get_traced_memory()[1] - base)
        retained = tracemalloc.get_traced_memory()[0] - start
    finally:
        tracemalloc.stop()
    return worst, retained
