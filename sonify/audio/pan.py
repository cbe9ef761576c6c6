"""Pan laws: the left and right gain of a voice from its azimuth.

``equal_power`` and ``linear`` map the azimuth linearly onto x = azimuth / ``pan_span_deg``,
clipped to -1..1 (at or beyond ±``pan_span_deg`` a voice is hard left/right), then

- equal power: L = cos θ, R = sin θ with θ = (x + 1)·π/4, so L² + R² = 1 at every angle
  (−3.01 dB per ear at 0°);
- linear: L = (1 − x)/2, R = (1 + x)/2 (−6.02 dB per ear at 0°).

``itd_ild`` is binaural (:mod:`sonify.audio.binaural`): complex gains at the physical azimuth,
whose phase is the interaural delay of the fine structure, so they depend on the tone's frequency,
and the engine delays the far ear's gain glides by the same delay (the onset); ``itd_ild_phase``
has the same gains but no envelope delay. ``pan_span_deg`` applies to neither.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from sonify.audio.binaural import itd_ild_gains
from sonify.errors import ParameterError

PAN_LAWS = ("equal_power", "linear", "itd_ild", "itd_ild_phase")
BINAURAL_LAWS = ("itd_ild", "itd_ild_phase")


class PanSettings(Protocol):
    """What a pan law reads from the ``[audio]`` table (AudioParams has both)."""

    pan_law: str
    pan_span_deg: float


def pan_gains(params: PanSettings, azimuth_deg: np.ndarray, freq_hz: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """Left and right gains (linear amplitude factors) for each azimuth in degrees (negative =
    left) under ``params.pan_law``; real for equal power and linear, complex for ``itd_ild``,
    which needs ``freq_hz`` (a delay is a frequency-dependent phase)."""
    if params.pan_law in BINAURAL_LAWS:
        if freq_hz is None:
            raise ParameterError(f"pan law {params.pan_law} needs the tone frequencies")
        return itd_ild_gains(azimuth_deg, freq_hz)
    x = np.clip(np.asarray(azimuth_deg, dtype=np.float64) / params.pan_span_deg, -1.0, 1.0)
    if params.pan_law == "linear":
        return (1.0 - x) / 2.0, (1.0 + x) / 2.0
    theta = (x + 1.0) * (math.pi / 4.0)
    return np.cos(theta), np.sin(theta)
