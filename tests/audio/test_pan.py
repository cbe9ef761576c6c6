"""Pan laws against fixed numbers worked out by hand, not against the code's own formula.

With x = clip(azimuth / pan_span_deg, -1, 1):
- equal power: L = cos θ, R = sin θ, θ = (x + 1)·45°; so L − R = 20·log10(cot θ) dB;
- linear: L = (1 − x)/2, R = (1 + x)/2.
Azimuths at and beyond ±pan_span_deg are hard left/right. The numbers below use only
cos 45° = 1/√2, cos 67.5° = √(2 − √2)/2, tan 22.5° = √2 − 1 and tan 33.75° (table value).
"""

import numpy as np
import pytest

from sonify.audio.engine import AudioEngine, AudioParams
from sonify.audio.pan import pan_gains
from sonify.cues import Cues, Voice
from sonify.errors import ParameterError

from measure import rms_db

# (azimuth deg, pan_span_deg, expected L dB, expected R dB), equal power. None = silent (gain 0).
EQUAL_POWER = [
    # 0 deg: θ = 45°, L = R = 1/√2 = 0.707107: 20·log10(1/√2) = −3.0103 dB per ear
    (0.0, 45.0, -3.0103, -3.0103),
    # +22.5 deg of a 45 deg span: x = 0.5, θ = 67.5°: L = cos 67.5° = 0.382683 (−8.3432 dB),
    # R = sin 67.5° = 0.923880 (−0.6877 dB); L − R = 20·log10(tan 22.5°) = 20·log10(0.414214) = −7.6555 dB
    (22.5, 45.0, -8.3432, -0.6877),
    (-22.5, 45.0, -0.6877, -8.3432),  # the mirror image
    # +11.25 deg: x = 0.25, θ = 56.25°: L = cos 56.25° = 0.555570 (−5.1052 dB), R = 0.831470 (−1.6031 dB)
    (11.25, 45.0, -5.1052, -1.6031),
    # the span edges: x = ±1, θ = 90° / 0°: one ear at 0 dB, the other silent
    (45.0, 45.0, None, 0.0),
    (-45.0, 45.0, 0.0, None),
    # beyond the span: clipped to the edge
    (60.0, 45.0, None, 0.0),
    (-90.0, 45.0, 0.0, None),
    (180.0, 45.0, None, 0.0),
    # a 90 deg span: +45 deg is x = 0.5 (the same as +22.5 deg of a 45 deg span), +22.5 deg is x = 0.25
    (45.0, 90.0, -8.3432, -0.6877),
    (22.5, 90.0, -5.1052, -1.6031),
    (90.0, 90.0, None, 0.0),
    # a 30 deg span: −22.5 deg is x = −0.75, θ = 11.25°: L = cos 11.25° = 0.980785 (−0.1685 dB),
    # R = sin 11.25° = 0.195090 (−14.1953 dB)
    (-22.5, 30.0, -0.1685, -14.1953),
]

LINEAR = [
    # 0 deg: L = R = 0.5: 20·log10(0.5) = −6.0206 dB per ear
    (0.0, 45.0, -6.0206, -6.0206),
    # +22.5 deg: x = 0.5: L = 0.25 (−12.0412 dB), R = 0.75 (−2.4988 dB); L − R = 20·log10(1/3) = −9.5424 dB
    (22.5, 45.0, -12.0412, -2.4988),
    # −11.25 deg: x = −0.25: L = 0.625 (−4.0824 dB), R = 0.375 (−8.5194 dB)
    (-11.25, 45.0, -4.0824, -8.5194),
    (45.0, 45.0, None, 0.0),
    (-70.0, 45.0, 0.0, None),
    # 90 deg span: +45 deg is x = 0.5
    (45.0, 90.0, -12.0412, -2.4988),
]


def _db(g):
    return 20 * np.log10(abs(g))


def _check(gain, expected_db):
    if expected_db is None:
        assert abs(gain) < 1e-12
    else:
        assert _db(gain) == pytest.approx(expected_db, abs=1e-4)


@pytest.mark.parametrize("law, az, span, left_db, right_db",
                         [("equal_power", *row) for row in EQUAL_POWER] + [("linear", *row) for row in LINEAR])
def test_pan_gains_are_the_worked_out_values(law, az, span, left_db, right_db):
    gl, gr = pan_gains(AudioParams(pan_law=law, pan_span_deg=span), np.array([az]))
    _check(gl[0], left_db)
    _check(gr[0], right_db)


def test_equal_power_left_minus_right_at_22_5_deg_is_7_66_db():
    gl, gr = pan_gains(AudioParams(pan_law="equal_power", pan_span_deg=45.0), np.array([22.5, -22.5]))
    # 20·log10(tan 22.5°) = 20·log10(√2 − 1) = −7.6555 dB
    assert _db(gl[0]) - _db(gr[0]) == pytest.approx(-7.6555, abs=1e-4)
    assert _db(gl[1]) - _db(gr[1]) == pytest.approx(7.6555, abs=1e-4)


def _render(law, span, az, seconds=0.5):
    e = AudioEngine(AudioParams(pan_law=law, pan_span_deg=span), block=1200)
    e.set_cues(Cues(0, [Voice("a", 440.0, 1.0, az)]))
    n = int(seconds * 48000 / 1200)
    return np.concatenate([e.render(1200).copy() for _ in range(n)])[2400:]  # past the 20 ms glide


@pytest.mark.parametrize("law, az, span, left_db, right_db",
                         [("equal_power", *EQUAL_POWER[i]) for i in (0, 1, 2, 4, 6, 9, 12)]
                         + [("linear", *LINEAR[i]) for i in (0, 1, 2, 3, 5)])
def test_engine_output_has_the_worked_out_ear_levels(law, az, span, left_db, right_db):
    """Measured on the rendered samples: a 0 dB voice's peak per ear is the −12 dBFS reference
    plus the pan gain (RMS of a sine is its peak − 3.0103 dB)."""
    x = _render(law, span, az)
    for ch, want in ((0, left_db), (1, right_db)):
        if want is None:
            assert np.abs(x[:, ch]).max() < 1e-6
        else:
            assert rms_db(x[:, ch]) == pytest.approx(-12.0 + want - 3.0103, abs=0.02)


def test_itd_ild_needs_frequencies():
    with pytest.raises(ParameterError, match="itd_ild"):
        pan_gains(AudioParams(pan_law="itd_ild"), np.array([10.0]))
