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
