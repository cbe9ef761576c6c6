"""The ``[belt]`` table of a preset: actuator realism and WAV rendering settings for a belt.

The number of motors and their layout are not settings: they come from the encoder's
HapticFrames. Times are in milliseconds, frequencies in Hz, duties and levels 0..1.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from sonify.errors import ParameterError
from sonify.params import build, param


@dataclass(frozen=True)
class BeltParams:
    """The ``[belt]`` table. The number of motors and their layout come from the HapticFrames."""

    min_on_ms: float = param(30.0, min=0, max=2000, doc="a motor that turns on stays on at least this long")
    kick_ms: float = param(0.0, min=0, max=500, doc="ERM kick pulse length when starting a low duty (0 = off)")
    kick_duty: float = param(1.0, gt=0, max=1, doc="duty of the kick pulse")
    kick_below: float = param(0.5, min=0, max=1, doc="kick only starts whose duty is below this")
    max_update_hz: float = param(0.0, min=0, max=10000, doc="belt-wide update-rate limit (0 = none)")
    duty_steps: int = param(0, min=0, max=65535, doc="quantise duties to this many steps (0 = continuous; naviBelt 100)")
    pulse_on_fraction: float = param(0.5, gt=0, lt=1, doc="fraction of each pulse period that is on")
    off_at_end: bool = param(True, doc="switch every motor off at the end of the stream")
    wav_mode: str = param("pwm", choices=("pwm", "carrier"), doc="WAV rendering: PWM or sine carrier")
    sample_rate: int = param(8000, min=1000, max=192000, doc="WAV sample rate, Hz")
    pwm_hz: float = param(200.0, gt=0, max=96000, doc="PWM frequency, Hz")
    carrier_hz: float = param(250.0, gt=0, max=96000, doc="carrier frequency, Hz")
    carrier_ramp_ms: float = param(0.0, min=0, max=100,
                                   doc="carrier: linear amplitude ramp at each change (0 = steps; 2-5 ms avoids clicks)")
    level: float = param(1.0, gt=0, max=1, doc="WAV amplitude of duty 1 (full scale = 1)")
    subtype: str = param("PCM_16", choices=("PCM_16", "PCM_24", "FLOAT"), doc="WAV sample format")
    channel_mask: int = param(0, min=0, max=0xFFFFFFFF,
                              doc="WAVEX speaker mask; 0 = none: channel n is motor n, never routed to a speaker (LFE)")

    def validate(self) -> None:
        nyq = self.sample_rate / 2
        if self.pwm_hz > nyq:
            raise ParameterError(f"pwm_hz = {self.pwm_hz} is not allowed: must be <= sample_rate / 2 = {nyq:g}")
        if self.carrier_hz >= nyq:
            raise ParameterError(f"carrier_hz = {self.carrier_hz} is not allowed: must be < sample_rate / 2 = {nyq:g}")


def belt_params(table: Mapping[str, Any] | None, where: str = "[belt]") -> BeltParams:
    """BeltParams from a preset's ``[belt]`` table (unknown keys and bad values: one-line ParameterError)."""
    return build(BeltParams, table, where)
