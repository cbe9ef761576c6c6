"""Timbres: partials normalised to the power of a sine, and each sounds at its fundamental."""

import math

import numpy as np
import pytest

from sonify.audio.engine import AudioEngine, AudioParams
from sonify.audio.timbres import TIMBRE_PARTIALS, TIMBRES
from sonify.cues import Cues, Voice

from measure import dominant_freq, rms_db

SR = 48000


def test_every_timbre_has_the_power_of_a_sine():
    assert TIMBRES == ("sine", "harmonic", "square", "triangle")
    for name, partials in TIMBRE_PARTIALS.items():
        assert math.fsum(a * a for _, a in partials) == pytest.approx(1.0, abs=1e-12), name
        assert partials[0][0] == 1  # the fundamental comes first


def test_partials_are_the_classic_series():
    # square: odd harmonics at 1/h; triangle: odd harmonics at ±1/h², alternating sign
    sq = dict(TIMBRE_PARTIALS["square"])
    assert sorted(sq) == [1, 3, 5, 7, 9, 11]
    assert sq[3] / sq[1] == pytest.approx(1 / 3)
    tri = dict(TIMBRE_PARTIALS["triangle"])
    assert tri[3] / tri[1] == pytest.approx(-1 / 9) and tri[5] / tri[1] == pytest.approx(1 / 25)
    assert sorted(dict(TIMBRE_PARTIALS["harmonic"])) == [1, 2, 3, 4, 5, 6]


@pytest.mark.parametrize("timbre", TIMBRES)
def test_timbres_have_their_fundamental_and_the_same_level(timbre):
    e = AudioEngine(AudioParams(), block=2048)
    e.set_cues(Cues(0, [Voice("a", 220.0, 1.0, 0.0, timbre=timbre)]))
    x = np.concatenate([e.render(2048).copy() for _ in range(24)])[4096:, 0]
    assert dominant_freq(x, SR) == pytest.approx(220.0, rel=0.01)
    # every timbre at the power of a sine: −12 dBFS reference, −3.01 dB centre pan, −3.01 dB RMS
    assert rms_db(x) == pytest.approx(-12.0 - 3.0103 - 3.0103, abs=0.05)
