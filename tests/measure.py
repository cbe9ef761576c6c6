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
