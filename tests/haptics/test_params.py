"""The [belt] table: defaults, validation, one-line errors naming the file and table."""

from __future__ import annotations

import pytest

from sonify.errors import ParameterError
from sonify.haptics.params import BeltParams, belt_params
from sonify.params import build


@pytest.mark.parametrize("table,message", [
    ({"min_on_ms": -5}, "min_on_ms = -5 is not allowed: must be >= 0"),
    ({"kick_duty": 1.5}, "kick_duty = 1.5 is not allowed: must be > 0 and <= 1"),
    ({"wav_mode": "pdm"}, "wav_mode = 'pdm' is not allowed: must be one of 'pwm', 'carrier'"),
    ({"carrier_hz": 5000.0}, "carrier_hz = 5000.0 is not allowed: must be < sample_rate / 2 = 4000"),
    ({"motors": 8}, "unknown key 'motors'"),
])
def test_bad_belt_values_are_one_line_errors(table, message):
    with pytest.raises(ParameterError) as e:
        build(BeltParams, table, "presets/x.toml [belt]")
    assert str(e.value).startswith("presets/x.toml [belt]: ") and message in str(e.value)



def test_belt_params_from_a_table():
    assert belt_params({"kick_ms": 20}, "p.toml [belt]").kick_ms == 20.0
    with pytest.raises(ParameterError, match=r"^p.toml \[belt\]: unknown key 'kick'"):
        belt_params({"kick": 1}, "p.toml [belt]")


def test_defaults_and_the_nyquist_checks():
    p = BeltParams()
    assert (p.min_on_ms, p.kick_ms, p.wav_mode, p.sample_rate, p.pwm_hz, p.carrier_hz) == (30.0, 0.0, "pwm", 8000, 200.0, 250.0)
    # PWM at exactly sample_rate / 2 is allowed (alternate samples), above it is not
    assert belt_params({"pwm_hz": 4000.0}).pwm_hz == 4000.0
    with pytest.raises(ParameterError, match=r"pwm_hz = 5000.0 is not allowed: must be <= sample_rate / 2 = 4000"):
        belt_params({"pwm_hz": 5000.0}, "p.toml [belt]")
