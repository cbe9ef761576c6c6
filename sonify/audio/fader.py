"""The output gain: volume steps and fades to silence and back, gliding so they never click.

Linear gain, applied after voices and earcons and before the limiter (whose ceiling still caps
whatever the gain). A glide moves linearly per sample and stops exactly on its target.
"""

from __future__ import annotations

import math

import numpy as np

from sonify.errors import ParameterError

#: the largest output gain allowed (+24 dB): the limiter keeps the peak at its ceiling anyway
MAX_GAIN = 16.0


class Fader:
    """Output gain for blocks of up to ``block`` samples at ``sample_rate`` Hz. Public state:
    ``gain`` now (linear), ``target`` where it is gliding to, ``step`` its change per sample
    (0 when not gliding). At rest (gain 1, step 0) the engine skips it."""

    def __init__(self, sample_rate: int, block: int) -> None:
        self.sr = int(sample_rate)
        self.gain = 1.0
        self.target = 1.0
        self.step = 0.0
        self._ramp = np.arange(1, int(block) + 1, dtype=np.float32)
        self._env = np.zeros(int(block), dtype=np.float32)

    def set(self, gain: float, ramp_ms: float = 50.0) -> None:
        """Glide to ``gain`` (0..16, linear) over ``ramp_ms`` milliseconds (at least one sample)."""
        if not (math.isfinite(gain) and 0.0 <= gain <= MAX_GAIN):
            raise ParameterError(f"output gain {gain!r} is not allowed: must be within 0..{MAX_GAIN:g}")
        samples = max(1.0, ramp_ms * 1e-3 * self.sr)
        self.target = float(gain)
        self.step = (self.target - self.gain) / samples

    def reset(self) -> None:
        """Jump to the target at once (a glide in progress ends)."""
        self.gain = self.target
        self.step = 0.0

    def process(self, out: np.ndarray) -> None:
        """Apply the gain to ``out`` ((n, 2) float32) in place, advancing any glide by n samples."""
        n = out.shape[0]
        g0, step, target = self.gain, self.step, self.target
        if step == 0.0:
            if g0 != 1.0:
                out *= g0
            return
        env = np.multiply(self._ramp[:n], step, out=self._env[:n])
        env += g0
        np.clip(env, min(g0, target), max(g0, target), out=env)
        out[:, 0] *= env
        out[:, 1] *= env
        self.gain = float(env[-1])
        if self.gain == target:
            self.step = 0.0
