"""Onset and offset gates of a stimulus, per ear: a raised cosine, delayed in the far ear by the
binaural delay under the pan law ``itd_ild``.

The engine is pre-rolled (its own glide is over before the stimulus starts), so a stimulus's onset
is the gate applied here. Under ``itd_ild`` the far ear's gate starts Woodworth's delay later
(fractional samples: the raised cosine evaluated at k - d), matching the fine structure's delay,
so onset and ongoing interaural time differences agree. The delay of each ear is that of the
first frame's voices (their gain-weighted mean: exact when they share one azimuth, as an object
covering one cell does). To end at zero in both ears, the near ear's gate closes ``ceil(max d)``
samples (at most 32 at 48 kHz, 0.66 ms) before the end of the file, the far ear's that much later.
"""

from __future__ import annotations

import math

import numpy as np

from sonify.audio.binaural import ear_delays_s


def delayed_raised_cosine(n_total: int, n_ramp: int, delays: tuple[float, float]) -> np.ndarray:
    """(n_total, 2) gates: ``0.5 - 0.5 cos(pi t / n_ramp)`` rising over the first ``n_ramp`` samples
    and falling over the last, with t = k - d per ear (``delays`` in samples, >= 0)."""
    span = int(math.ceil(max(delays)))
    length = n_total - span
    n_ramp = max(1, min(n_ramp, length // 2))
    out = np.empty((n_total, 2))
    for c, d in enumerate(delays):
        # Only the two ramps need the cosine: between them both gates are exactly 1.0 (the clip
        # gives n_ramp, cos of pi·n_ramp/n_ramp rounds to -1.0), so a 0.5 s stimulus evaluates
        # ~2 x 480 cosines per ear instead of 2 x 24 000. The ramps are the same formula, sample
        # for sample.
        a = min(n_total, int(math.ceil(d + n_ramp)) + 1)                 # t >= n_ramp from here
        b = max(0, int(math.floor(length - 1 - n_ramp + d)) - 1)         # length-1-t < n_ramp+1 from here
        parts = [(0, n_total)] if b <= a else [(0, a), (b, n_total)]
        if b > a:
            out[a:b, c] = 1.0
        for lo, hi in parts:
            t = np.arange(lo, hi, dtype=np.float64) - d
            up = 0.5 - 0.5 * np.cos(np.pi * np.clip(t, 0.0, n_ramp) / n_ramp)
            down = 0.5 - 0.5 * np.cos(np.pi * np.clip(length - 1 - t, 0.0, n_ramp) / n_ramp)
            out[lo:hi, c] = np.minimum(up, down)
    return out


def stimulus_ear_delays(resolved, timeline) -> tuple[float, float] | None:
    """(left, right) delay in samples of the stimulus's onset: under ``itd_ild`` the gain-weighted
    mean Woodworth delay of each ear over the first frame's voices, else None (no delay)."""
    if resolved.audio.pan_law != "itd_ild":
        return None
    from sonify.experiments.placement import first_cues

    first = first_cues(resolved, timeline)
    if first is None:
        return None
    bank = first.bank
    w = np.abs(np.asarray(bank.gain, dtype=np.float64))
    if not len(bank) or not w.sum() > 0:
        return None
    sr = resolved.audio.sample_rate
    left, right = ear_delays_s(np.asarray(bank.azimuth_deg, dtype=np.float64))
    return (float(np.sum(w * left) / w.sum() * sr), float(np.sum(w * right) / w.sum() * sr))
