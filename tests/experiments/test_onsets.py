"""itd_ild stimuli delay the whole signal: the onset ITD measured on the WAV (cross-correlation of
the onset envelopes) is Woodworth's and equals the fine structure's; other pan laws keep both
ears' onsets together; the gate itself (sonify.experiments.onsets)."""

import json

import numpy as np
import pytest
import soundfile as sf

from sonify.audio.binaural import woodworth_itd_s
from sonify.experiments.batch import run_batch
from sonify.experiments.onsets import delayed_raised_cosine
from sonify.experiments.prepare import Options
from sonify.experiments.rendering import raised_cosine
from sonify.grid import cell_angles_deg

from experiments.stimtools import table
from itd_measure import fine_structure_itd_s, onset_itd_s

COLUMNS = [0, 2, 3, 5, 6, 9, 10, 12, 13, 15]  # 10 azimuths, -56..+56 deg, one cell each


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("onsets")
    az = cell_angles_deg(16, 60.0)
    rows = "".join(f"c{c},visual-system,{az[c]:.6f},-15,1,itd_ild,sine\n" for c in COLUMNS)
    rows += f"eq,visual-system,{az[12]:.6f},-15,1,equal_power,sine\n"
    trials = table(tmp, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,set.audio.pan_law,"
                        "set.encoder.timbre\n" + rows)
    res = run_batch(trials, Options(out_dir=tmp / "o"), progress="none")
    assert not res.failures
    return tmp / "o", az


def tone_period(x, sr):
    spec = np.abs(np.fft.rfft(x[:, 0] + x[:, 1]))
    return int(round(sr / (np.argmax(spec) * sr / len(x))))


@pytest.mark.parametrize("col", COLUMNS)
def test_onset_itd_on_the_wav_is_woodworth_and_the_fine_structure_itd(rendered, col):
    out, az = rendered
    x, sr = sf.read(str(out / f"c{col}.wav"))
    onset = onset_itd_s(x, sr, 0.05, tone_period(x, sr))
    fine = fine_structure_itd_s(x[sr // 10: -sr // 10], sr)
    woodworth = float(woodworth_itd_s(az[col]))
    assert onset == pytest.approx(woodworth, abs=20e-6)
    assert fine == pytest.approx(woodworth, abs=20e-6)
    assert onset == pytest.approx(fine, abs=10e-6)
    side = json.loads((out / f"c{col}.json").read_text())
    late = "left" if woodworth > 0 else "right"
    assert side["onset_delay_us"][late] == pytest.approx(abs(woodworth) * 1e6, abs=0.01)
    assert not x[0].any() and not x[-1].any()  # both ears' gates close within the file


def test_equal_power_onsets_stay_together(rendered):
    out, _ = rendered
    x, sr = sf.read(str(out / "eq.wav"))
    assert abs(onset_itd_s(x, sr, 0.05, tone_period(x, sr))) < 5e-6
    assert json.loads((out / "eq.json").read_text())["onset_delay_us"] is None


def test_undelayed_gate_is_the_raised_cosine():
    np.testing.assert_allclose(delayed_raised_cosine(1000, 100, (0.0, 0.0)), np.stack([raised_cosine(1000, 100)] * 2, 1))


def test_gate_is_delayed_by_a_fraction_of_a_sample():
    g = delayed_raised_cosine(1000, 100, (0.0, 2.5))
    k = np.arange(1000.0)
    np.testing.assert_allclose(g[:200, 1], np.interp(k[:200] - 2.5, k, g[:, 0]), atol=2e-4)
    half = [np.interp(0.5, g[:100, c], k[:100]) for c in (0, 1)]
    assert half[1] - half[0] == pytest.approx(2.5, abs=1e-3)
    assert g[-1].max() == 0.0 and g[996, 1] > 0.0  # the near ear closes 3 samples early


def test_the_gates_are_the_full_length_formula_sample_for_sample():
    """Only the ramps are evaluated; between them the gate is 1.0 exactly, as the cosine over
    every sample gives it: bit-identical to the formula over the whole stimulus."""
    import math

    import numpy as np

    from sonify.experiments.onsets import delayed_raised_cosine

    def full(n_total, n_ramp, delays):
        length = n_total - int(math.ceil(max(delays)))
        n_ramp = max(1, min(n_ramp, length // 2))
        t = np.arange(n_total, dtype=np.float64)[:, None] - np.asarray(delays)[None, :]
        up = 0.5 - 0.5 * np.cos(np.pi * np.clip(t, 0.0, n_ramp) / n_ramp)
        down = 0.5 - 0.5 * np.cos(np.pi * np.clip(length - 1 - t, 0.0, n_ramp) / n_ramp)
        return np.minimum(up, down)

    rng = np.random.default_rng(3)
    cases = [(24000, 480, (0.0, 0.0)), (24000, 480, (0.0, 31.7)), (100, 480, (3.2, 0.0)), (5, 1, (1.5, 0.0))]
    cases += [(int(rng.integers(40, 30000)), int(rng.integers(1, 3000)),
               tuple(float(x) for x in rng.uniform(0, 33, 2) * (rng.random(2) < 0.7))) for _ in range(300)]
    for n, r, d in cases:
        assert delayed_raised_cosine(n, r, d).tobytes() == full(n, r, d).tobytes(), (n, r, d)
