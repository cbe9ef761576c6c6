"""Interaural delays measured on a stereo signal: of the fine structure and of the onset.

Sign convention of sonify.audio.binaural.woodworth_itd_s: positive when the left ear is late."""

import numpy as np


def xcorr_lag(left, right, sr, up=32, max_s=0.001):
    """The lag k (s) maximising sum_n left[n + k] right[n], within +-``max_s``, resolved to
    1/``up`` sample by zero-padding the spectrum."""
    left, right = np.asarray(left, np.float64), np.asarray(right, np.float64)
    n = len(left)
    cc = np.fft.irfft(np.fft.rfft(left, 2 * n) * np.conj(np.fft.rfft(right, 2 * n)), 2 * n * up)
    window = int(max_s * sr * up)
    lags = np.r_[np.arange(0, window), np.arange(-window, 0)]
    return lags[np.argmax(np.r_[cc[:window], cc[-window:]])] / up / sr


def fine_structure_itd_s(x, sr):
    """Cross-correlation of the two ears' waveforms (a steady stretch of ``x``)."""
    return xcorr_lag(x[:, 0], x[:, 1], sr)


def onset_itd_s(x, sr, onset_s, period_samples):
    """Cross-correlation of the two ears' onset envelopes over the first ``onset_s`` seconds
    (which must end within ``x``'s plateau). Envelope: the signal squared, averaged over a moving
    window of exactly one period of the tone (``period_samples``, an integer: the ripple at twice
    the tone's frequency cancels, so the fine structure cannot leak into it; the same centred
    window in both ears, so it shifts neither), its square root, normalised to each ear's own
    plateau (the level difference is not a delay); then differentiated: the onset's rise, a bump
    whose position is the onset's time."""
    n = int(onset_s * sr)
    w = np.full(int(period_samples), 1.0 / int(period_samples))
    w = np.convolve(np.convolve(w, w), w)
    pad = np.zeros((len(w), 2))  # the silence before the signal: the envelope starts from 0
    x = np.concatenate([pad, np.asarray(x, np.float64)])
    n += len(w)
    env = np.sqrt(np.stack([np.convolve(x[:, c] ** 2, w, mode="same") for c in (0, 1)], axis=1))[:n]
    env /= np.median(env[int(0.8 * n):], axis=0)
    rise = np.diff(env, axis=0)
    return xcorr_lag(rise[:, 0], rise[:, 1], sr)
