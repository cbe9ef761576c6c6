"""Preparing Cues: voices pooled by pitch, the layout path equal to the general one."""

import numpy as np
import pytest

from sonify.audio.engine import AudioEngine, AudioParams
from sonify.audio.timbres import TIMBRES
from sonify.cues import Cues, Voice, VoiceArrays, VoiceLayout
from sonify.errors import ParameterError


@pytest.mark.parametrize("timbre", TIMBRES)
def test_layout_pooling_matches_the_general_path(timbre):
    # A layout's cached pooling (one bincount for both channels) gives the pitches and gains of
    # the general path; partials above 0.45·sr are dropped in both (the 9 kHz cells' upper ones).
    rng = np.random.default_rng(3)
    freqs = np.repeat([110.0, 220.0, 330.0, 9000.0, 2000.0], 6)
    az = np.tile(np.linspace(-60, 60, 6), 5)
    layout = VoiceLayout(list(range(len(freqs))), freqs, az, timbre=timbre)
    e = AudioEngine(AudioParams(), block=512)
    for _ in range(3):
        index = np.sort(rng.choice(len(freqs), size=17, replace=False))
        gain = rng.uniform(0.05, 1.0, size=len(index))
        fast = e.prepare(Cues(0, VoiceArrays.from_layout(layout, index, gain)))
        plain = e.prepare(Cues(0, VoiceArrays(list(index), freqs[index], gain, az[index], timbre=timbre)))
        assert fast.keys == plain.keys and fast.all_sound
        np.testing.assert_allclose(fast.gains, plain.gains, rtol=1e-12, atol=1e-15)


def test_voices_at_one_pitch_pool_into_one_key_with_summed_gains():
    # two sine voices at 440 Hz, gains 1 and 0.5, hard left and at the centre (45 deg span):
    # left = ref·(1 + 0.5/√2), right = ref·0.5/√2, ref = 10^(−12/20) = 0.251189
    e = AudioEngine(AudioParams(), block=256)
    p = e.prepare(Cues(0, [Voice("a", 440.0, 1.0, -45.0), Voice("b", 440.0, 0.5, 0.0), Voice("c", 880.0, 0.0, 0.0)]))
    assert p.keys == [440000, 880000]
    ref = 0.251189
    assert p.gains[0, 0].real == pytest.approx(ref * (1 + 0.5 * 0.707107), rel=1e-5)
    assert p.gains[0, 1].real == pytest.approx(ref * 0.5 * 0.707107, rel=1e-5)
    assert not p.all_sound  # the 880 Hz voice is silent


def test_partials_above_0_45_sr_are_dropped_and_unknown_timbres_refused():
    e = AudioEngine(AudioParams(sample_rate=16000), block=256)
    p = e.prepare(Cues(0, [Voice("a", 2000.0, 1.0, 0.0, timbre="harmonic")]))
    assert p.keys == [2000000, 4000000, 6000000]  # 8, 10, 12 kHz are at or above 7.2 kHz
    with pytest.raises(ParameterError, match="unknown timbre"):
        e.prepare(Cues(0, [Voice("a", 200.0, 1.0, 0.0, timbre="kazoo")]))


@pytest.mark.parametrize("timbre", TIMBRES)
def test_a_chunk_pooled_ahead_prepares_as_each_frame_alone(timbre):
    # Preparer.pool_ahead (an offline walk's chunk): every frame's Prepared equal bit for bit to
    # one prepared alone, whatever the frames hold: partly silent pitches (gain 0), no voice at
    # all, two layouts in turn, a bank that pool_ahead never saw, cells above 0.45·sr.
    rng = np.random.default_rng(7)
    freqs = np.repeat([110.0, 220.0, 330.0, 9000.0, 2000.0], 6)
    az = np.tile(np.linspace(-60, 60, 6), 5)
    layouts = [VoiceLayout(list(range(len(freqs))), freqs * k, az, timbre=timbre) for k in (1.0, 1.5)]
    frames = []
    for f in range(24):
        layout = layouts[(f // 7) % 2]
        index = np.sort(rng.choice(len(freqs), size=int(rng.integers(0, 20)), replace=False))
        gain = rng.uniform(0.05, 1.0, size=len(index)) * (rng.random(len(index)) < 0.8)
        frames.append(Cues(f / 15, VoiceArrays.from_layout(layout, index, gain)))
    ahead, alone = AudioEngine(AudioParams(), block=512), AudioEngine(AudioParams(), block=512)
    ahead._preparer.pool_ahead(frames[:20])
    for c in frames:
        a, b = ahead.prepare(c), alone.prepare(c)
        assert a.keys == b.keys and a.all_sound == b.all_sound and a.gains.dtype == b.gains.dtype
        assert a.gains.shape == b.gains.shape and a.gains.tobytes() == b.gains.tobytes()
    assert not ahead._preparer._ahead  # each pooled frame was taken
