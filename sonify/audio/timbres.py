"""Timbres: the partials a voice sounds as, each a (harmonic number, amplitude) pair.

Amplitudes are normalised so every timbre has the power of a sine of the same gain: a voice's
level does not depend on its timbre. Partials at or above 0.45 × the sample rate are dropped by
the engine (no aliasing).
"""

from __future__ import annotations

import math


def _normalised(partials):
    norm = math.sqrt(sum(a * a for _, a in partials))
    return tuple((h, a / norm) for h, a in partials)


#: timbre name -> ((harmonic number, amplitude), ...), normalised to the power of a sine
TIMBRE_PARTIALS = {k: _normalised(v) for k, v in {
    "sine": ((1, 1.0),),
    "harmonic": tuple((h, 1.0 / h) for h in range(1, 7)),
    "square": tuple((h, 1.0 / h) for h in range(1, 12, 2)),
    "triangle": tuple((h, (-1.0) ** k / h ** 2) for k, h in enumerate(range(1, 12, 2))),
}.items()}
TIMBRES = tuple(TIMBRE_PARTIALS)
