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


def test_the_ceiling_is_on_the_rendered_level_not_the_reference_level(tmp_path):
    """A 3 m object at level_spl 90 (the reference: a 0 dB voice hard to one ear) plays ~20 dB
    under it and renders; the same object at 0.3 m (E4, 329.6 Hz: A-weighting -6.5 dB) reaches
    LAFmax ~81 dB(A) and is refused."""
    cal = cal_file(tmp_path)
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,level_spl\n"
                             "far,visual-system,2,0,3,90\nnear,visual-system,2,0,0.3,90\n")
    res = run_batch(trials, Options(out_dir=tmp_path / "o", calibration=cal), progress="none")
    assert len(res.failures) == 1 and "trial near" in res.failures[0] and "over the ceiling 80.00 dB(A)" in res.failures[0]
    (row,) = manifest(tmp_path / "o")
    assert row["trial_id"] == "far" and float(row["lafmax_right_db"]) < 70.0
    # a higher ceiling is a deliberate choice
    run_batch(trials, Options(out_dir=tmp_path / "o", calibration=cal, ceiling_spl=90), progress="none")
    assert len(manifest(tmp_path / "o")) == 2


def test_level_spl_without_a_calibration_is_refused(tmp_path):
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,level_spl\na,visual-system,2,0,1,60\n")
    with pytest.raises(ParameterError, match="needs a headphone calibration"):
        run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")


@pytest.mark.parametrize("az, el, cell", [
    (0, 0, (7, 8)),  # on the boundary between columns 7 and 8: the cell right of it
    (-30, 22.5, (0, 0)), (30, -22.5, (14, 15)),  # the view's corners belong to the outer cells
    (-29.9, 0, (7, 0)), (29.9, 0, (7, 15)),
    (2.067, 0, (7, 8)), (-2.067, 0, (7, 7)),
])
def test_target_cell_of_the_angles(tmp_path, az, el, cell):
    (t,) = table(tmp_path, f"trial_id,preset,azimuth_deg,elevation_deg,distance_m\na,visual-system,{az},{el},1\n")
    p = prepare(t, Options(out_dir=tmp_path))
    assert p.cell == cell == target_cell(t, p.resolved)


@pytest.mark.parametrize("az, el", [(30.01, 0), (0, -22.6), (-45, 10)])
def test_angles_outside_the_view_are_refused_with_the_row(tmp_path, az, el):
    (t,) = table(tmp_path, f"trial_id,preset,azimuth_deg,elevation_deg,distance_m\na,visual-system,{az},{el},1\n")
    with pytest.raises(ParameterError, match=r"row 1 \(trial a\): azimuth_deg = .* is outside the view of preset "
                                             r"visual-system \(60 x 45 deg\)"):
        prepare(t, Options(out_dir=tmp_path))


def test_spec_hash_follows_what_defines_the_stimulus_and_nothing_else(tmp_path):
    head = "trial_id,preset,azimuth_deg,elevation_deg,distance_m,meta.block"
    base = "a,visual-system,2,0,1,x"

    def digest(text, **opts):
        trials = table(tmp_path, f"{head}\n{text}\n")
        return prepare(trials[-1], Options(out_dir=tmp_path, **opts)).spec_sha256

    h = digest(base)
    assert len(h) == 64 and digest(base) == h
    assert digest("b,visual-system,5,0,2,y\n" + base) == h  # another row before it: not part of the spec
    assert digest(base, png=True, force=True) == h  # how the batch runs, not what it renders
    changed = [digest(base.replace(",1,x", ",1.5,x")), digest(base.replace(",x", ",y")),
               digest(base, subtype="PCM_24"), digest(base, ceiling_spl=85.0),
               digest(base, calibration=cal_file(tmp_path), ceiling_spl=90.0),
               prepare(table(tmp_path, f"{head},set.encoder.max_distance_m\n{base},4\n")[0],
                       Options(out_dir=tmp_path)).spec_sha256]
    assert len({h, *changed}) == len(changed) + 1


def test_reference_level_is_the_presets_unless_the_row_sets_one(tmp_path):
    text = ("trial_id,preset,azimuth_deg,elevation_deg,distance_m,level_db,level_spl\n"
            "p,visual-system,2,0,1,,\nd,visual-system,2,0,1,-20,\ns,visual-system,2,0,1,,61\n")
    cal = Options(out_dir=tmp_path, calibration=cal_file(tmp_path, 100.0, 102.0))
    p, d, s = (prepare(t, Options(out_dir=tmp_path) if t.level_spl is None else cal) for t in table(tmp_path, text))
    assert p.reference_dbfs == -12.0 and p.resolved.audio.master_gain_db == -12.0
    assert d.reference_dbfs == -20.0 and d.resolved.audio.master_gain_db == -20.0
    # calibrated: the quieter channel's 100 dB SPL at 0 dBFS counts (the louder one is trimmed to it)
    assert s.reference_dbfs == -39.0 and s.resolved.audio.master_gain_db == -39.0
