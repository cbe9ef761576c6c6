"""Object stimuli play at the requested azimuth exactly (not the grid cell's centre); what the
grid must quantise (the elevation, i.e. the row's pitch) is in the manifest and warned about."""

import io

import numpy as np
import pytest

from sonify.audio.engine import AudioParams
from sonify.audio.pan import pan_gains
from sonify.experiments.batch import run_batch
from sonify.experiments.placement import moved_levels
from sonify.experiments.prepare import Options

from experiments.stimtools import cal_file, manifest, read, steady, table
from measure import rms_db

HEAD = "trial_id,preset,azimuth_deg,elevation_deg,distance_m,set.audio.pan_law,set.encoder.timbre\n"


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("placement")
    rows = "".join(f"{law}{i},visual-system,{az:g},-15,1,{law},sine\n"
                   for law in ("equal_power", "linear", "itd_ild") for i, az in enumerate((-30, 0, 30)))
    err = io.StringIO()
    res = run_batch(table(tmp, HEAD + rows), Options(out_dir=tmp / "o"), progress="none", stream=err)
    assert not res.failures
    return tmp / "o", manifest(tmp / "o"), err.getvalue(), res


def level_difference_db(out, row):
    x = steady(read(out, row))
    return rms_db(x[:, 1]) - rms_db(x[:, 0])


@pytest.mark.parametrize("law", ["equal_power", "linear", "itd_ild"])
def test_zero_degrees_is_centred(batch, law):
    out, rows, _, _ = batch
    (row,) = [r for r in rows if r["trial_id"] == f"{law}1"]
    assert abs(level_difference_db(out, row)) < 0.1
    assert float(row["placed_azimuth_deg"]) == 0.0


@pytest.mark.parametrize("law", ["equal_power", "linear", "itd_ild"])
@pytest.mark.parametrize("i, az", [(0, -30.0), (2, 30.0)])
def test_thirty_degrees_is_the_pan_laws_value_at_exactly_thirty(batch, law, i, az):
    out, rows, _, _ = batch
    (row,) = [r for r in rows if r["trial_id"] == f"{law}{i}"]
    x = steady(read(out, row))
    spec = np.abs(np.fft.rfft(x[:, 0] + x[:, 1]))
    freq = np.array([np.argmax(spec) * 48000 / len(x)])  # the sine's frequency (the row's pitch)
    gl, gr = pan_gains(AudioParams(pan_law=law), np.array([az]), freq)
    want = 20 * np.log10(abs(gr[0]) / abs(gl[0]))
    assert level_difference_db(out, row) == pytest.approx(want, abs=0.2)
    assert float(row["placed_azimuth_deg"]) == az


def test_quantised_elevation_is_in_the_manifest_with_one_warning_per_level(batch):
    _, rows, err, res = batch
    placed = {float(r["placed_elevation_deg"]) for r in rows}
    assert len(placed) == 1 and abs(placed.pop() - -15.0) > 0.1  # the row's centre, not -15
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines == res.warnings
    assert lines[0].startswith("warning: elevation_deg = -15 is played at -15.44 deg")


def test_moved_levels_lists_each_moved_factor_level_once():
    rows = [{"azimuth_deg": 0.0, "placed_azimuth_deg": 2.07, "elevation_deg": 5, "placed_elevation_deg": 5.0},
            {"azimuth_deg": 0.0, "placed_azimuth_deg": 2.07, "elevation_deg": 5, "placed_elevation_deg": 5.0},
            {"azimuth_deg": 10.0, "placed_azimuth_deg": 10.0, "elevation_deg": 5, "placed_elevation_deg": ""}]
    assert moved_levels(rows) == ["warning: azimuth_deg = 0 is played at 2.07 deg; the manifest's placed_azimuth_deg says so"]


def test_a_1_khz_tone_calibrated_to_70_db_spl_reads_70_in_each_ear(tmp_path):
    """Centred at 0 deg under equal power each ear gets the reference minus 3.01 dB: a reference
    of 73.01 dB SPL puts 70.0 dB SPL in each ear; LZFmax and LAFmax (0 dB A-weighting at 1 kHz)."""
    cal = cal_file(tmp_path)
    tone = ("trial_id,preset,azimuth_deg,elevation_deg,distance_m,level_spl,set.encoder.scale,"
            "set.encoder.frequencies_hz\nt,visual-system,0,0,0.3,73.0103,custom,[1000]\n")
    res = run_batch(table(tmp_path, tone), Options(out_dir=tmp_path / "o", calibration=cal), progress="none")
    assert not res.failures
    (row,) = manifest(tmp_path / "o")
    for ear in ("left", "right"):
        assert float(row[f"lzfmax_{ear}_db"]) == pytest.approx(70.0, abs=0.1)
        assert float(row[f"lafmax_{ear}_db"]) == pytest.approx(float(row[f"lzfmax_{ear}_db"]), abs=0.1)
    assert float(row["lzfmax_db"]) == pytest.approx(70.0, abs=0.1)
