"""The audio benchmark's naive baseline renders the sines it claims to (so the ratio is against a
correct renderer), and bench_audio reports consistent ratios (tiny sizes; no wall time asserted)."""

import numpy as np
import pytest

from sonify.audio.engine import AudioParams
from sonify.bench.audio import bench_audio, bench_grids, naive_render
from sonify.cues import Cues, VoiceArrays


def test_naive_render_is_the_panned_sine():
    sr, params = 8000, AudioParams(sample_rate=16000, master_gain_db=-12.0)
    cues = [Cues(0.0, VoiceArrays(["a"], [500.0], [1.0], [0.0])),
            Cues(0.5, VoiceArrays(["b"], [250.0], [0.5], [45.0]))]  # hard right at the 45 deg span
    out = naive_render(cues, params, 1.0, sr)
    assert out.shape == (8000, 2) and out.dtype == np.float32
    ref = 10 ** (-12 / 20)
    t = np.arange(4000) / sr
    # centre: -3.01 dB per ear (equal power)
    np.testing.assert_allclose(out[:4000, 0], ref * 10 ** (-3.0103 / 20) * np.sin(2 * np.pi * 500 * t), atol=1e-6)
    np.testing.assert_allclose(out[:4000, 1], out[:4000, 0], atol=1e-7)
    t2 = np.arange(4000, 8000) / sr
    np.testing.assert_allclose(out[4000:, 1], 0.5 * ref * np.sin(2 * np.pi * 250 * t2), atol=1e-6)
    assert np.max(np.abs(out[4000:, 0])) < 1e-6


def test_bench_grids_differ_every_frame():
    grids = bench_grids(1.0, fps=5.0, rows=6, cols=8)
    assert len(grids) == 5 and grids[0].rows == 6 and grids[0].cols == 8
    assert [g.t for g in grids] == pytest.approx([0.0, 0.2, 0.4, 0.6, 0.8])
    assert all(not np.array_equal(a.distance, b.distance, equal_nan=True) for a, b in zip(grids, grids[1:]))


def test_bench_audio_ratios_are_consistent():
    r = bench_audio(seconds=1.0)
    assert r["engine_x_realtime"] > 0 and r["naive_x_realtime"] > 0
    assert r["engine_vs_naive"] == pytest.approx(r["engine_x_realtime"] / r["naive_x_realtime"], rel=0.1)
    assert r["end_to_end_x_realtime"] <= r["engine_x_realtime"]
    assert r["timeline"].startswith("1 s, 15 fps, 15x16 grids, 48000 Hz stereo")
