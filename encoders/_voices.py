"""Loudness per object, shared by the tonal and scan encoders: the law is the level of an *object*,
not of each of its cells, so a wall is as loud as a pole at the same distance.

Private to the encoders package; imports only numpy (the caller brings its level law).
"""

from __future__ import annotations

from typing import Callable

import numpy as np


def per_object_gains(lab: np.ndarray, pitch: np.ndarray, npitch: int, amp: np.ndarray, distance: np.ndarray,
                     n: int, level_db: Callable[[np.ndarray], np.ndarray] | None = None,
                     law_amp: np.ndarray | None = None) -> np.ndarray:
    """Linear gains of the sounding voices, scaled so that each object's voices together are one
    voice at the law's level for the object's nearest distance.

    Per voice: ``lab`` its object's label (0..``n``), ``pitch`` its pitch index (0..``npitch`` - 1),
    ``amp`` its amplitude by the per-cell law (linear), ``distance`` its depth (m). ``level_db``
    maps depths (m) to the law's level (dB re the engine's reference). Voices of one pitch add in
    amplitude (they are one oscillator in the engine), different pitches in power; so an object's
    gains are multiplied by target / sqrt(sum over its pitches of (sum of its amplitudes at that
    pitch)^2), target = 10^(level_db(nearest) / 20). An object with no power keeps gain 0.

    ``law_amp`` (instead of ``level_db``): each voice's law amplitude 10^(level_db(distance) / 20)
    (linear, before any split of its power), as the caller already computed it for the frame; the
    target is then that of the object's nearest voice: the same number (the law at the same depth),
    without evaluating the law a second time per frame."""
    s = np.bincount(lab * npitch + pitch, weights=amp, minlength=(n + 1) * npitch)
    power = (s * s).reshape(n + 1, npitch).sum(axis=1)
    nearest = np.full(n + 1, np.inf)
    np.minimum.at(nearest, lab, distance)
    if law_amp is None:
        target = 10.0 ** (level_db(nearest) / 20.0)
    else:
        target = np.zeros(n + 1)
        at = distance == nearest[lab]            # each object's nearest voices (equal law amplitudes)
        target[lab[at]] = law_amp[at]
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(power > 0, target / np.sqrt(power), 0.0)
    return amp * k[lab]
