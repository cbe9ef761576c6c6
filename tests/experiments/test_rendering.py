"""Rendering one trial, measured on its WAV: raised-cosine ramps, the limiter ceiling, the reference
level, the calibration, the SPL ceiling by measurement, ITD/ILD stimuli."""

import json

import numpy as np
import pytest
import soundfile as sf

from sonify.audio.binaural import woodworth_itd_s
from sonify.audio.engine import AudioParams
from sonify.audio.pan import pan_gains
from sonify.encoders.tonal import TonalParams, level_db
from sonify.experiments.batch import run_batch
from sonify.experiments.prepare import Options
from sonify.experiments.rendering import raised_cosine
from sonify.grid import DepthGrid, cell_angles_deg

from experiments.stimtools import CEILING, SR, cal_file, manifest, read, steady, table
from measure import rms_db


def test_onset_and_offset_are_raised_cosine_ramps(tmp_path):
    text = "trial_id,preset,azimuth_deg,elevation_deg,distance_m,ramp_ms\n"
    trials = table(tmp_path, text + "r,visual-system,2.067,0,1,10\nflat,visual-system,2.067,0,1,0\n")
    run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
    ramped = sf.read(str(tmp_path / "o" / "r.wav"))[0][:, 1]
    flat = sf.read(str(tmp_path / "o" / "flat.wav"))[0][:, 1]
    n = int(0.010 * SR)
    env = raised_cosine(len(flat), n)
    assert ramped[0] == 0.0 and ramped[-1] == 0.0
    ok = np.abs(flat) > 0.1 * np.abs(flat).max()
    np.testing.assert_allclose(ramped[ok], (flat * env)[ok], atol=2e-7)
    np.testing.assert_array_equal(ramped[n:-n], flat[n:-n])
    # the flat stimulus starts at full level: the pre-roll took the engine's own glide away
    assert np.abs(flat[:SR // 100]).max() == pytest.approx(np.abs(flat).max(), rel=1e-3)


def crowd(tmp_path, distance_m=0.3):
    """A grid file of 64 separate near objects (every other row and column; free between them):
    each sounds at the level law's full level, so together they add up far over the ceiling."""
    d = np.full((15, 16), np.inf, np.float32)
    d[::2, ::2] = distance_m
    DepthGrid(d, np.ones_like(d), 60.0, 45.0).save(tmp_path / "crowd.npz")


def test_peaks_stay_within_the_ceiling_even_for_a_crowd_of_voices(tmp_path):
    crowd(tmp_path)
    trials = table(tmp_path, "trial_id,preset,grid,duration_s\nw,visual-system,crowd.npz,0.5\n")
    run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
    (row,) = manifest(tmp_path / "o")
    x = read(tmp_path / "o", row)
    assert np.abs(x).max() <= CEILING + 1e-7 and int(row["limited_blocks"]) > 0


def test_level_db_sets_the_reference_and_keeps_the_law(tmp_path):
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,level_db\n"
                             "a,visual-system,2.067,0,0.3,-30\nb,visual-system,2.067,0,3,-30\n")
    run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
    a, b = (steady(read(tmp_path / "o", r)) for r in manifest(tmp_path / "o"))
    gl, gr = pan_gains(AudioParams(), cell_angles_deg(16, 60.0)[8:9])
    assert 20 * np.log10(np.abs(a[:, 1]).max()) == pytest.approx(-30 + 20 * np.log10(gr[0]), abs=0.02)
    assert rms_db(b) - rms_db(a) == pytest.approx(float(level_db(TonalParams(), 3.0)), abs=0.15)


def test_calibrated_level_spl_reaches_the_ears_at_that_level(tmp_path):
    cal = cal_file(tmp_path)
    assert cal.channel_trim_db == (0.0, -2.0)
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,level_spl\n"
                             "a,visual-system,2.067,0,0.3,70\n")
    run_batch(trials, Options(out_dir=tmp_path / "o", calibration=cal), progress="none")
    (row,) = manifest(tmp_path / "o")
    x = steady(read(tmp_path / "o", row))
    gl, gr = pan_gains(AudioParams(), cell_angles_deg(16, 60.0)[8:9])
    # at the ear: dBFS + the channel's calibration; the right channel was trimmed by 2 dB
    left_spl = 20 * np.log10(np.abs(x[:, 0]).max()) + 100.0
    right_spl = 20 * np.log10(np.abs(x[:, 1]).max()) + 102.0
    assert left_spl == pytest.approx(70 + 20 * np.log10(gl[0]), abs=0.03)
    assert right_spl == pytest.approx(70 + 20 * np.log10(gr[0]), abs=0.03)
    side = json.loads((tmp_path / "o" / "a.json").read_text())
    assert side["reference_spl"] == 70.0 and side["calibration"]["channel_trim_db"] == [0.0, -2.0]
    assert side["levels"]["lzfmax_right_db"] == pytest.approx(right_spl, abs=0.05)
    assert float(row["lzfmax_right_db"]) == side["levels"]["lzfmax_right_db"]
    assert float(row["lafmax_left_db"]) <= 80.0 and float(row["lafmax_right_db"]) <= 80.0


def test_a_stimulus_that_renders_over_the_ceiling_is_refused_by_measurement(tmp_path):
    """Nominal level fine, but 64 voices add up to the limiter ceiling: 94 dB SPL here."""
    cal = cal_file(tmp_path, 100.0, 100.0)
    crowd(tmp_path)
    trials = table(tmp_path, "trial_id,preset,grid,duration_s,level_spl\n"
                             "ok,visual-system,crowd.npz,0.5,40\nloud,visual-system,crowd.npz,0.5,75\n")
    res = run_batch(trials, Options(out_dir=tmp_path / "o", calibration=cal), progress="none")
    assert len(res.failures) == 1 and "row 2 (trial loud)" in res.failures[0] and "over the ceiling" in res.failures[0]
    assert [r["trial_id"] for r in manifest(tmp_path / "o")] == ["ok"]
    assert not (tmp_path / "o" / "loud.wav").exists() and not (tmp_path / "o" / "loud.json").exists()


def woodworth_lag(x, up=16):
    left, right = x[:, 0], x[:, 1]
    cc = np.fft.irfft(np.fft.rfft(left) * np.conj(np.fft.rfft(right)), len(left) * up)
    window = int(0.001 * SR * up)  # lags within +-1 ms
    lags = np.r_[np.arange(0, window), np.arange(-window, 0)]
    return lags[np.argmax(np.r_[cc[:window], cc[-window:]])] / up / SR


@pytest.mark.parametrize("col", [0, 3, 6, 9, 12, 15])
def test_itd_ild_stimuli_delay_matches_woodworth(tmp_path, col):
    az = cell_angles_deg(16, 60.0)[col]
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,set.audio.pan_law,set.encoder.timbre\n"
                             f"b,visual-system,{az:.4f},-15,1,itd_ild,harmonic\n")
    run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
    x = steady(sf.read(str(tmp_path / "o" / "b.wav"))[0], ms=100)
    # woodworth_itd_s > 0: the left ear hears it later, left(t) = right(t - itd): the
    # cross-correlation sum_n left[n + k] right[n] peaks at k = itd
    assert woodworth_lag(x) == pytest.approx(float(woodworth_itd_s(az)), abs=20e-6)
    assert (rms_db(x[:, 1]) > rms_db(x[:, 0])) == (az > 0)


@pytest.mark.parametrize("subtype", ["FLOAT", "PCM_24"])
def test_a_stimulus_wav_made_in_memory_has_the_bytes_libsndfile_writes_to_a_file(tmp_path, subtype):
    from sonify.audio.wav import write_samples
    from sonify.experiments.rendering import write_wav_file

    audio = (np.random.default_rng(3).uniform(-0.9, 0.9, (4801, 2))).astype(np.float32)
    write_samples(tmp_path / "file.wav", audio, SR, subtype)
    write_wav_file(tmp_path / "memory.wav", audio, SR, subtype)
    assert (tmp_path / "memory.wav").read_bytes() == (tmp_path / "file.wav").read_bytes()
    bad = audio.copy()
    bad[7, 1] = np.nan
    with pytest.raises(Exception, match="bad.wav: refusing to write non-finite samples"):
        write_wav_file(tmp_path / "bad.wav", bad, SR, subtype)
    assert not (tmp_path / "bad.wav").exists()
