"""Checking trials before rendering: levels refused before anything is written, the target cell,
the spec hash."""

import pytest

from sonify.errors import ParameterError
from sonify.experiments.batch import run_batch
from sonify.experiments.prepare import Options, prepare, target_cell

from experiments.stimtools import cal_file, manifest, table


def test_level_above_the_limiter_ceiling_is_refused_not_normalised(tmp_path):
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,level_db\n"
                             "a,visual-system,2,0,1,-3\n")
    with pytest.raises(ParameterError, match="row 1 .trial a.: reference level -3.0 dBFS is above the limiter ceiling"):
        run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
    assert not (tmp_path / "o").exists()


def test_level_over_the_spl_ceiling_is_refused_before_anything_is_written(tmp_path):
    cal = cal_file(tmp_path)
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,level_spl\n"
                             "a,visual-system,2,0,1,70\nb,visual-system,2,0,1,85\n")
    with pytest.raises(ParameterError, match=r"row 2 \(trial b\): level 85.0 dB SPL exceeds the ceiling 80 dB SPL"):
        run_batch(trials, Options(out_dir=tmp_path / "o", calibration=cal), progress="none")
    assert not (tmp_path / "o").exists()
    # a higher ceiling is a deliberate choice
    run_batch(trials, Options(out_dir=tmp_path / "o", calibration=cal, ceiling_spl=90), progress="none")
    assert len(manifest(tmp_path / "o")) == 2


def test_level_spl_without_a_calibration_is_refused(tmp_path):
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,level_spl\na,visual-system,2,0,1,60\n")
    with pytest.raises(ParameterError, match="needs a headphone calibration"):
        run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
