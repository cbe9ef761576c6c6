"""Headphone calibration files; the level meter (IEC 61672-1 fast time weighting, A-weighting by
scipy.signal); levels in the manifest and the ceiling on the rendered LAFmax."""

import json

import re

import numpy as np
import pytest

from sonify.audio.engine import AudioParams
from sonify.audio.pan import pan_gains
from sonify.errors import InputError
from sonify.experiments.batch import run_batch
from sonify.experiments.levels import a_weighting_db, fast_max_dbfs, load_calibration
from sonify.experiments.prepare import Options
from sonify.grid import cell_angles_deg

from experiments.stimtools import cal_file, manifest, table

SR = 48000


@pytest.mark.parametrize("content, fragment", [
    ('{"db_spl_at_0dbfs": {"left": 100}}', "exactly the keys left and right"),
    ('{"db_spl_at_0dbfs": 300}', "within 40..160"),
    ('{"gain": 3, "db_spl_at_0dbfs": 100}', "unknown key 'gain'"),
    ('{"headphone": "x"}', "missing db_spl_at_0dbfs"),
    ("not json", "not valid JSON"),
])
def test_bad_calibration_files(tmp_path, content, fragment):
    p = tmp_path / "c.json"
    p.write_text(content)
    with pytest.raises(InputError, match=fragment):
        load_calibration(p)


def test_fast_level_of_a_sine_reads_its_peak_level():
    t = np.arange(SR) / SR
    x = 10 ** (-20 / 20) * np.sin(2 * np.pi * 1000 * t)
    assert fast_max_dbfs(x, SR) == pytest.approx(-20.0, abs=0.01)
    assert fast_max_dbfs(x, SR, "A") == pytest.approx(-20.0, abs=0.05)  # A-weighting is 0 dB at 1 kHz
    low = 10 ** (-20 / 20) * np.sin(2 * np.pi * 63 * t)
    assert fast_max_dbfs(low, SR, "A") == pytest.approx(-20 - 26.2, abs=0.1)  # IEC 61672: -26.2 dB at 63 Hz


def iec_a_db(f):
    """IEC 61672-1 Annex E: the A-weighting of the analog filter in closed form."""
    f2 = np.square(f)
    ra = 12194.0 ** 2 * f2 ** 2 / ((f2 + 20.6 ** 2) * np.sqrt((f2 + 107.7 ** 2) * (f2 + 737.9 ** 2)) * (f2 + 12194.0 ** 2))
    return 20 * np.log10(ra) + 2.00


def test_a_weighting_filter_follows_the_standard():
    """Exact third-octave frequencies 10^(n/10) from 20 Hz to 5 kHz: within 0.1 dB of the closed
    form (the bilinear transform reads lower above, 1.2 dB at 10 kHz); 0 dB at 1 kHz."""
    f = 10 ** (np.arange(13, 38) / 10)
    np.testing.assert_allclose(a_weighting_db(f, 48000), iec_a_db(f), atol=0.1)
    assert a_weighting_db(np.array([1000.0]))[0] == pytest.approx(0.0, abs=1e-9)
    assert a_weighting_db(np.array([63.0]))[0] == pytest.approx(-26.2, abs=0.1)
    assert -4.0 < a_weighting_db(np.array([10000.0]))[0] - iec_a_db(10000.0) < -0.5


#: IEC 61672-1 (Annex E) pole frequencies, Hz, and the normalisation making 0 dB at 1 kHz
IEC_F1, IEC_F2, IEC_F3, IEC_F4, IEC_A1000 = 20.598997, 107.65265, 737.86223, 12194.217, 2.00
#: IEC 61672-1 table 3: nominal frequency (Hz) -> A-weighting (dB, to 0.1 dB) and the class-1
#: acceptance limits (dB, + and -; None = no lower limit). The weighting is defined at the exact
#: base-ten frequencies 1000 * 10^(n/10) Hz, which the nominal ones round.
IEC_A_TABLE = {
    10: (-70.4, 3.5, None), 12.5: (-63.4, 3.0, None), 16: (-56.7, 2.5, 4.5), 20: (-50.5, 2.5, 2.5),
    25: (-44.7, 2.5, 2.0), 31.5: (-39.4, 2.0, 2.0), 40: (-34.6, 1.5, 1.5), 50: (-30.2, 1.5, 1.5),
    63: (-26.2, 1.5, 1.5), 80: (-22.5, 1.5, 1.5), 100: (-19.1, 1.5, 1.5), 125: (-16.1, 1.5, 1.5),
    160: (-13.4, 1.5, 1.5), 200: (-10.9, 1.5, 1.5), 250: (-8.6, 1.4, 1.4), 315: (-6.6, 1.4, 1.4),
    400: (-4.8, 1.4, 1.4), 500: (-3.2, 1.4, 1.4), 630: (-1.9, 1.4, 1.4), 800: (-0.8, 1.4, 1.4),
    1000: (0.0, 1.1, 1.1), 1250: (0.6, 1.4, 1.4), 1600: (1.0, 1.6, 1.6), 2000: (1.2, 1.6, 1.6),
    2500: (1.3, 1.6, 1.6), 3150: (1.2, 1.6, 1.6), 4000: (1.0, 1.6, 1.6), 5000: (0.5, 2.1, 2.1),
    6300: (-0.1, 2.1, 2.6), 8000: (-1.1, 2.1, 3.1), 10000: (-2.5, 2.6, 3.6), 12500: (-4.3, 3.0, 6.0),
    16000: (-6.6, 3.5, 17.0), 20000: (-9.3, 4.0, None),
}


def exact_base10(nominal: float) -> float:
    """The exact frequency (Hz) behind a nominal third-octave one: 1000 * 10^(n/10)."""
    return 1000.0 * 10 ** (round(10 * np.log10(nominal / 1000.0)) / 10)


def iec_a_exact_db(f):
    """IEC 61672-1 Annex E, with the standard's pole frequencies to all their digits (dB)."""
    f2 = np.square(np.asarray(f, float))
    ra = IEC_F4 ** 2 * f2 ** 2 / ((f2 + IEC_F1 ** 2) * np.sqrt((f2 + IEC_F2 ** 2) * (f2 + IEC_F3 ** 2))
                                  * (f2 + IEC_F4 ** 2))
    return 20 * np.log10(ra) + IEC_A1000


def test_the_iec_formula_reproduces_the_iec_table():
    """The test's own formula against the standard's printed table (34 frequencies, 10 Hz-20 kHz):
    the table is the formula rounded to 0.1 dB, so within 0.05 dB (a typo in either shows). At
    160 Hz the formula with +2.00 dB reads -13.350 and the table -13.4 (normalised exactly at 1 kHz,
    +1.9997 dB, it is -13.3503): hence 0.051."""
    f = np.array([exact_base10(k) for k in IEC_A_TABLE])
    want = np.array([v[0] for v in IEC_A_TABLE.values()])
    np.testing.assert_allclose(iec_a_exact_db(f), want, atol=0.051)


@pytest.mark.parametrize("sample_rate", [44100, 48000, 96000])
def test_a_weighting_filter_is_the_iec_formula_at_the_bilinear_frequency(sample_rate):
    """The digital filter is the analog one through the bilinear transform (no prewarping): at
    frequency f it is exactly the analog response at fa = (fs / pi) tan(pi f / fs), renormalised to
    0 dB at 1 kHz. So it must match the standard's formula there to 0.01 dB at every frequency up
    to 20 kHz; a pole off by 10 % (12 194 -> 14 000 Hz) moves 10 kHz by about 0.9 dB."""
    f = np.array([exact_base10(k) for k in IEC_A_TABLE] + [17.0, 777.0, 3333.0, 11111.0])
    fa = sample_rate / np.pi * np.tan(np.pi * f / sample_rate)
    fa_1k = sample_rate / np.pi * np.tan(np.pi * 1000.0 / sample_rate)
    want = iec_a_exact_db(fa) - iec_a_exact_db(fa_1k)
    np.testing.assert_allclose(a_weighting_db(f, sample_rate), want, atol=0.01)


@pytest.mark.parametrize("sample_rate", [48000, 96000])
def test_a_weighting_filter_is_within_class_1_of_the_iec_table(sample_rate):
    """Against the printed table and its class-1 limits, at every table frequency: the bilinear
    transform reads low at the top (48 kHz: 1.2 dB at 10 kHz, 2.6 dB at 12.5 kHz), still inside."""
    for nominal, (want, plus, minus) in IEC_A_TABLE.items():
        got = float(a_weighting_db(np.array([exact_base10(nominal)]), sample_rate)[0])
        assert got <= want + plus, f"{nominal} Hz at {sample_rate} Hz: {got:.2f} dB > {want} + {plus}"
        if minus is not None:
            assert got >= want - minus, f"{nominal} Hz at {sample_rate} Hz: {got:.2f} dB < {want} - {minus}"
    # up to 5 kHz the filter is the table, to its 0.1 dB rounding
    for nominal, (want, _, _) in IEC_A_TABLE.items():
        if nominal <= 5000:
            got = float(a_weighting_db(np.array([exact_base10(nominal)]), sample_rate)[0])
            assert got == pytest.approx(want, abs=0.1), f"{nominal} Hz at {sample_rate} Hz"


@pytest.mark.parametrize("burst_s, drop_db", [(0.125, -1.99), (0.2, -0.98), (0.5, -0.08), (0.05, -4.82)])
def test_fast_time_weighting_is_exponential_125_ms(burst_s, drop_db):
    """A tone burst of T s reads 10 log10(1 - exp(-T / 0.125 s)) under its steady level (IEC
    61672-1 toneburst response: -1.0 dB at 200 ms, -4.8 dB at 50 ms; a rectangular 125 ms window
    would read a 125 ms burst at 0 dB)."""
    t = np.arange(int(burst_s * SR)) / SR
    x = np.concatenate([np.zeros(SR // 10), 10 ** (-20 / 20) * np.sin(2 * np.pi * 1000 * t), np.zeros(SR // 2)])
    assert fast_max_dbfs(x, SR) == pytest.approx(-20 + drop_db, abs=0.02)
    assert drop_db == pytest.approx(10 * np.log10(1 - np.exp(-burst_s / 0.125)), abs=0.01)


TONE = "trial_id,preset,azimuth_deg,elevation_deg,distance_m,level_spl,set.encoder.scale,set.encoder.frequencies_hz\n"
COL8 = float(cell_angles_deg(16, 60.0)[8])  # a cell centre: the object plays at exactly this azimuth


def test_manifest_and_sidecar_give_lzfmax_and_lafmax_per_ear_and_binaural(tmp_path):
    """A 1 kHz tone (A-weighting 0 dB) whose reference is 70 dB SPL: each ear reads the reference
    times its pan gain, Z and A alike; the binaural value is the ears' energetic mean."""
    cal = cal_file(tmp_path)
    run_batch(table(tmp_path, TONE + f"t,visual-system,{COL8:.6f},0,0.3,70,custom,[1000]\n"),
              Options(out_dir=tmp_path / "o", calibration=cal), progress="none")
    (row,) = manifest(tmp_path / "o")
    gl, gr = pan_gains(AudioParams(), np.array([COL8]))
    want = {"left": 70 + 20 * np.log10(gl[0]), "right": 70 + 20 * np.log10(gr[0])}
    for ear, v in want.items():
        assert float(row[f"lzfmax_{ear}_db"]) == pytest.approx(v, abs=0.05)
        assert float(row[f"lafmax_{ear}_db"]) == pytest.approx(v, abs=0.1)
    mean = 10 * np.log10((10 ** (want["left"] / 10) + 10 ** (want["right"] / 10)) / 2)
    assert float(row["lzfmax_db"]) == pytest.approx(mean, abs=0.05)
    side = json.loads((tmp_path / "o" / "t.json").read_text())
    assert side["levels"]["lzfmax_left_db"] == float(row["lzfmax_left_db"])
    assert "IEC 61672-1 exponential, 125 ms" in side["level_definition"]
    law = side["level_law"]
    assert law["reference_spl"] == 70.0 and law["db_re_reference_at_distance"] == 0.0
    assert law["distance_law"].startswith("level re reference = 0 dB at 0.3 m and nearer, falling linearly in dB to -30 dB at 5 m")


def test_uncalibrated_stimuli_leave_the_spl_columns_empty(tmp_path):
    run_batch(table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m\na,visual-system,2,0,1\n"),
              Options(out_dir=tmp_path / "o"), progress="none")
    (row,) = manifest(tmp_path / "o")
    assert row["lzfmax_left_db"] == row["lafmax_db"] == "" and float(row["peak_dbfs"]) < 0


@pytest.mark.parametrize("ear_db, refused", [(80.1, True), (79.9, False)])
def test_the_ceiling_is_the_rendered_lafmax_per_ear(tmp_path, ear_db, refused):
    """The louder (right) ear of a 1 kHz tone at ear_db dB(A): just over 80 refused, just under rendered."""
    cal = cal_file(tmp_path)
    _, gr = pan_gains(AudioParams(), np.array([COL8]))
    level = ear_db - 20 * np.log10(gr[0])
    res = run_batch(table(tmp_path, TONE + f"t,visual-system,{COL8:.6f},0,0.3,{level:.4f},custom,[1000]\n"),
                    Options(out_dir=tmp_path / "o", calibration=cal), progress="none")
    if refused:
        assert len(res.failures) == 1 and re.search(r"LAFmax 80\.(09|10|11) dB\(A\) in the right ear, over the ceiling "
                                                    r"80\.00 dB\(A\)", res.failures[0]), res.failures
        assert not (tmp_path / "o" / "t.wav").exists()
    else:
        assert not res.failures
        (row,) = manifest(tmp_path / "o")
        assert float(row["lafmax_right_db"]) == pytest.approx(79.9, abs=0.05)
