"""The itd_ild pan law, measured on the engine's output: Woodworth's delay by cross-correlation
(+-20 us), the head shadow's level difference, and a sphere's front/back symmetry."""

import numpy as np
import pytest

from sonify.audio.binaural import HEAD_RADIUS_M, SPEED_OF_SOUND_MPS, itd_ild_gains, woodworth_itd_s
from sonify.cues import Cues, Voice
from sonify.audio.engine import AudioEngine, AudioParams

from measure import rms_db

SR = 48000


def render(az, freq=150.0, timbre="harmonic", seconds=1.0):
    e = AudioEngine(AudioParams(pan_law="itd_ild"), block=4800)
    e.set_cues(Cues(0, [Voice("a", freq, 1.0, az, timbre=timbre)]))
    n = int(seconds * SR / 4800)
    return np.concatenate([e.render(4800).copy() for _ in range(n + 1)])[4800:]


def lag_s(x, up=16):
    """The lag k maximising sum_n left[n + k] right[n], searched within +-1 ms, in seconds."""
    left, right = x[:, 0].astype(np.float64), x[:, 1].astype(np.float64)
    cc = np.fft.irfft(np.fft.rfft(left) * np.conj(np.fft.rfft(right)), len(left) * up)
    window = int(0.001 * SR * up)
    lags = np.r_[np.arange(0, window), np.arange(-window, 0)]
    return lags[np.argmax(np.r_[cc[:window], cc[-window:]])] / up / SR


def test_woodworth_formula():
    a_c = HEAD_RADIUS_M / SPEED_OF_SOUND_MPS
    assert woodworth_itd_s(90.0) == pytest.approx(a_c * (np.pi / 2 + 1))  # ~0.66 ms
    assert woodworth_itd_s(90.0) == pytest.approx(655.6e-6, abs=1e-6)
    assert woodworth_itd_s(30.0) == pytest.approx(a_c * (np.pi / 6 + 0.5))
    assert woodworth_itd_s(-30.0) == -woodworth_itd_s(30.0)
    assert woodworth_itd_s(0.0) == 0.0
    assert woodworth_itd_s(150.0) == pytest.approx(woodworth_itd_s(30.0))  # front/back fold


@pytest.mark.parametrize("az", [-85.0, -60.0, -30.0, -10.0, -3.0, 3.0, 10.0, 30.0, 60.0, 85.0])
def test_measured_delay_matches_woodworth_within_20_us(az):
    x = render(az)
    assert lag_s(x) == pytest.approx(float(woodworth_itd_s(az)), abs=20e-6)


@pytest.mark.parametrize("freq", [100.0, 220.0, 400.0])
def test_delay_holds_across_pitches(freq):
    x = render(40.0, freq=freq)
    assert lag_s(x) == pytest.approx(float(woodworth_itd_s(40.0)), abs=20e-6)


def test_straight_ahead_is_centred_like_equal_power():
    x = render(0.0, freq=440.0, timbre="sine")
    assert np.max(np.abs(x[:, 0] - x[:, 1])) < 1e-6
    assert 20 * np.log10(np.abs(x[:, 0]).max()) == pytest.approx(-12 - 3.01, abs=0.02)


def test_head_shadow_grows_with_frequency_and_favours_the_near_ear():
    ild = []
    for f in (200.0, 1000.0, 4000.0):
        x = render(60.0, freq=f, timbre="sine")
        ild.append(rms_db(x[:, 1]) - rms_db(x[:, 0]))
    assert ild[0] > 0 and ild[0] < ild[1] < ild[2]
    gl, gr = itd_ild_gains(np.array([60.0]), np.array([4000.0]))
    assert ild[2] == pytest.approx(20 * np.log10(abs(gr[0]) / abs(gl[0])), abs=0.05)


@pytest.mark.parametrize("az", [10.0, 45.0, 80.0])
def test_front_and_back_mirror_images_have_the_same_level_difference(az):
    f = np.array([500.0, 2000.0, 6000.0])
    for a in (az, -az):
        gl, gr = itd_ild_gains(np.full(3, a), f)
        back = np.sign(a) * 180.0 - a
        bl, br = itd_ild_gains(np.full(3, back), f)
        np.testing.assert_allclose(np.abs(gl), np.abs(bl), rtol=1e-12)
        np.testing.assert_allclose(np.abs(gr), np.abs(br), rtol=1e-12)


AZIMUTHS = [-85.0, -60.0, -30.0, -10.0, -3.0, 3.0, 10.0, 30.0, 60.0, 85.0]


def render_from_silence(az, law="itd_ild", freq=300.0, seconds=0.3):
    """The engine's own onset: a voice starting from silence glides in over ramp_ms (20 ms)."""
    e = AudioEngine(AudioParams(pan_law=law), block=480)
    e.set_cues(Cues(0, [Voice("a", freq, 1.0, az, timbre="sine")]))
    return np.concatenate([e.render(480).copy() for _ in range(int(seconds * SR / 480))])


@pytest.mark.parametrize("az", AZIMUTHS)
def test_onset_is_delayed_like_the_fine_structure(az):
    from itd_measure import fine_structure_itd_s, onset_itd_s

    x = render_from_silence(az)
    onset, fine = onset_itd_s(x, SR, 0.05, SR // 300), fine_structure_itd_s(x[SR // 10:], SR)
    assert onset == pytest.approx(float(woodworth_itd_s(az)), abs=20e-6)
    assert fine == pytest.approx(float(woodworth_itd_s(az)), abs=20e-6)
    assert onset == pytest.approx(fine, abs=10e-6)


def test_phase_only_law_keeps_both_onsets_together():
    from itd_measure import fine_structure_itd_s, onset_itd_s

    x = render_from_silence(45.0, law="itd_ild_phase")
    assert abs(onset_itd_s(x, SR, 0.05, SR // 300)) < 20e-6
    assert fine_structure_itd_s(x[SR // 10:], SR) == pytest.approx(float(woodworth_itd_s(45.0)), abs=20e-6)


def test_a_level_change_reaches_the_far_ear_late():
    """Not only the onset: a gain step mid-stream glides in the far ear the delay later."""
    from itd_measure import xcorr_lag


    e = AudioEngine(AudioParams(pan_law="itd_ild", ramp_ms=5.0), block=480)
    e.set_cues(Cues(0, [Voice("a", 1000.0, 0.2, 60.0, timbre="sine")]))
    pre = [e.render(480).copy() for _ in range(20)]
    e.set_cues(Cues(0, [Voice("a", 1000.0, 1.0, 60.0, timbre="sine")]))
    x = np.concatenate(pre + [e.render(480).copy() for _ in range(20)])[len(pre) * 480 - 2400:]
    w = np.full(48, 1 / 48)  # one period of 1 kHz, three times
    w = np.convolve(np.convolve(w, w), w)
    env = np.sqrt(np.stack([np.convolve(x[:, c].astype(np.float64) ** 2, w, mode="same") for c in (0, 1)], 1))
    env = (env - env[:1000].mean(axis=0)) / (env[-1000:].mean(axis=0) - env[:1000].mean(axis=0))
    rise = np.diff(env[200:4800], axis=0)  # (the first samples are the smoothing's edge)
    assert xcorr_lag(rise[:, 0], rise[:, 1], SR) == pytest.approx(float(woodworth_itd_s(60.0)), abs=20e-6)
