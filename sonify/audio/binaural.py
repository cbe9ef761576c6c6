"""Binaural panning for headphones: interaural time and level differences of a spherical head.

- ITD: Woodworth's formula for a rigid sphere, τ = (a / c)·(θ + sin θ) for a source at azimuth θ
  (radians, 0 = ahead, folded front/back for |θ| > 90°), head radius ``a`` = 8.75 cm, speed of
  sound ``c`` = 343 m/s: at most ≈ 0.66 ms. The ear away from the source is delayed.
- ILD: the head-shadow model of Brown & Duda (1998), a one-pole/one-zero filter per ear whose
  high-frequency gain α depends on the angle between the source and that ear; only its magnitude
  is used (the delay is Woodworth's), normalised so a source straight ahead has 1/√2 in each ear
  (the same centre level as the equal-power law).

The ear's delay is a true delay of the whole signal, in two parts that agree to the sample:
the fine structure, a tone of frequency f delayed by τ being the phase factor exp(-i·2π·f·τ) (the
audio engine carries per-channel *complex* gains, so this costs nothing per sample), and the
envelope: every gain glide of that ear starts τ later (:func:`ear_delays_s`, fractional samples,
linearly interpolated, in the engine's ramp). The pan law ``itd_ild_phase`` keeps the phase only
(the ongoing cue without the onset cue) for comparison with older renders.
"""

from __future__ import annotations

import numpy as np

HEAD_RADIUS_M = 0.0875
SPEED_OF_SOUND_MPS = 343.0
_ALPHA_MIN = 0.1
_THETA_MIN_DEG = 150.0


def woodworth_itd_s(azimuth_deg: np.ndarray, radius_m: float = HEAD_RADIUS_M,
                    c_mps: float = SPEED_OF_SOUND_MPS) -> np.ndarray:
    """Interaural time difference in seconds, positive when the source is on the right
    (the left ear hears it later)."""
    az = np.radians(np.asarray(azimuth_deg, dtype=np.float64))
    lateral = np.abs(az)
    lateral = np.where(lateral > np.pi / 2, np.pi - lateral, lateral)  # front/back fold
    return np.sign(az) * (radius_m / c_mps) * (lateral + np.sin(lateral))


def _shadow(freq_hz: np.ndarray, angle_from_ear_deg: np.ndarray, radius_m: float, c_mps: float) -> np.ndarray:
    """|H| of Brown & Duda's head-shadow filter for an ear, source at the given angle from that ear."""
    alpha = (1 + _ALPHA_MIN / 2) + (1 - _ALPHA_MIN / 2) * np.cos(np.radians(angle_from_ear_deg) / np.radians(_THETA_MIN_DEG) * np.pi)
    w = 2 * np.pi * np.asarray(freq_hz, dtype=np.float64)
    w0 = c_mps / radius_m
    return np.abs((1 + 1j * alpha * w / (2 * w0)) / (1 + 1j * w / (2 * w0)))


def _angle_between(az_deg: np.ndarray, ear_deg: float) -> np.ndarray:
    """Great-circle angle (0..180 deg) between a source azimuth and an ear on the horizontal plane.
    (A plain |az - ear| ran past 180 deg for sources behind the head: at -170 deg the right ear's
    angle came out 260 instead of 100 deg, and the head shadow was that of a source in front.)"""
    d = np.mod(np.asarray(az_deg, dtype=np.float64) - ear_deg + 180.0, 360.0) - 180.0
    return np.abs(d)


def itd_ild_gains(azimuth_deg: np.ndarray, freq_hz: np.ndarray, radius_m: float = HEAD_RADIUS_M,
                  c_mps: float = SPEED_OF_SOUND_MPS) -> tuple[np.ndarray, np.ndarray]:
    """Complex (left, right) gains for tones at ``freq_hz`` from ``azimuth_deg`` (negative = left)."""
    az = np.asarray(azimuth_deg, dtype=np.float64)
    f = np.asarray(freq_hz, dtype=np.float64)
    centre = _shadow(f, np.full_like(az, 90.0), radius_m, c_mps)
    left = _shadow(f, _angle_between(az, -90.0), radius_m, c_mps) / centre / np.sqrt(2)
    right = _shadow(f, _angle_between(az, 90.0), radius_m, c_mps) / centre / np.sqrt(2)
    itd = woodworth_itd_s(az, radius_m, c_mps)
    phase = -2j * np.pi * f
    left = left * np.exp(phase * np.maximum(itd, 0.0))
    right = right * np.exp(phase * np.maximum(-itd, 0.0))
    return left, right


def ear_delays_s(azimuth_deg: np.ndarray, radius_m: float = HEAD_RADIUS_M,
                 c_mps: float = SPEED_OF_SOUND_MPS) -> tuple[np.ndarray, np.ndarray]:
    """(left, right) delay in seconds of a source at ``azimuth_deg``: the far ear is late by
    Woodworth's ITD, the near ear is not delayed (as the phases of :func:`itd_ild_gains`)."""
    itd = woodworth_itd_s(azimuth_deg, radius_m, c_mps)
    return np.maximum(itd, 0.0), np.maximum(-itd, 0.0)


MAX_ITD_S = float(woodworth_itd_s(90.0))  # the largest delay of either ear, s (~0.656 ms)
