"""encoders/_voices.py: loudness per object, the rule tonal and scan share."""

from __future__ import annotations

import numpy as np
import pytest

from sonify.encoders._voices import per_object_gains


def law(z):
    """A level law for the test: -20 dB per metre from 0 dB at 0 m (linear: 10^(-z))."""
    return -20.0 * np.asarray(z, float)


def test_one_object_is_one_voice_at_its_nearest_distance():
    """Object 1: three voices, two on pitch 0 (they add in amplitude) and one on pitch 2 (adds in
    power), nearest at 0.5 m; object 0: a lone voice at 2 m. Each object ends at exactly the law's
    amplitude for its nearest distance, and within it the gains keep their proportions."""
    lab = np.array([1, 1, 1, 0])
    pitch = np.array([0, 0, 2, 1])
    amp = np.array([0.3, 0.1, 0.2, 0.05])
    dist = np.array([0.5, 0.8, 1.0, 2.0])
    g = per_object_gains(lab, pitch, 3, amp, dist, 1, law)
    same_pitch = g[0] + g[1]
    assert np.hypot(same_pitch, g[2]) == pytest.approx(10 ** -0.5, rel=1e-12)
    assert g[3] == pytest.approx(10 ** -2.0, rel=1e-12)
    assert g[:3] / g[0] == pytest.approx(amp[:3] / amp[0], rel=1e-12)


def test_an_object_without_power_stays_silent():
    g = per_object_gains(np.array([0, 1]), np.array([0, 0]), 1, np.array([0.0, 0.2]), np.array([1.0, 1.0]), 1, law)
    assert g[0] == 0.0 and g[1] == pytest.approx(0.1, rel=1e-12)
