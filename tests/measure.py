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


def glide_steps(pan_law: str, voices: int = 15, every: int = 8):
    """(engine, step): an engine of 256-sample blocks and a ``step()`` that renders one block,
    applying a new frame (``voices`` voices whose gains and pans change, prepared beforehand as
    the pipeline does) every ``every`` blocks, so glides and held blocks alternate. The step's own
    counter wraps below 257: a larger Python int is a new object, the measuring loop's allocation."""
    from sonify.audio.engine import AudioEngine, AudioParams
    from sonify.cues import Cues, Voice

    e = AudioEngine(AudioParams(pan_law=pan_law), block=256)
    frames = [e.prepare(Cues(0, [Voice(i, 100.0 * (i + 1), 0.5 + 0.3 * ((i + k) % 2), -40 + 6 * i + k)
                                 for i in range(voices)])) for k in range(8)]
    state = {"n": 0}

    def step():
        n = state["n"]
        if n % every == 0:
            e.apply(frames[(n // every) % len(frames)])
        state["n"] = (n + 1) % (every * len(frames))
        e.render(256)

    return e, step
