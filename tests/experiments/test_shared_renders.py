"""Each distinct stimulus is rendered once per batch, across the rows of a table and the tables
of several participants, and every row still gets its own files, byte-identical to a render of
that stimulus alone."""

import json
from collections import defaultdict

import numpy as np
import soundfile as sf

import sonify.experiments.rendering as rendering
from experiments.stimtools import manifest
from sonify.experiments.batch import run_batches
from sonify.experiments.prepare import Options
from sonify.experiments.trials import make_trials, parse_table, rows_to_csv

FACTORS = [("distance_m", ["1", "2", "3"]), ("azimuth_deg", ["-20", "0", "20"]), ("elevation_deg", ["0", "10"])]


def participants(tmp_path, n=4):
    """n participants' tables: 18 conditions x 3 reps = 54 rows each, shuffled per participant."""
    tables = []
    for k in range(1, n + 1):
        header, rows = make_trials(FACTORS, reps=3, seed=7, order="shuffled", participant=f"P{k:02d}",
                                   constants=[("duration_s", "0.1"), ("ramp_ms", "5")])
        p = tmp_path / f"trials_P{k:02d}.csv"
        p.write_text(rows_to_csv(header, rows))
        tables.append(p)
    return tables


def test_four_participants_of_54_rows_over_18_stimuli_are_18_renders(tmp_path, monkeypatch):
    calls = []
    real = rendering._render_audio
    monkeypatch.setattr(rendering, "_render_audio", lambda *a: calls.append(a[0].trial.trial_id) or real(*a))
    tables = participants(tmp_path)
    parts = [(parse_table(t), Options(out_dir=tmp_path / "stim" / t.stem)) for t in tables]
    res = run_batches(parts, progress="none")
    assert not res.failures and res.total == 216 and res.rendered == 216
    assert res.renders == 18 and len(calls) == 18  # the batch's count and the engine's actual runs
    # each row its own WAV and sidecar, in its own table's folder, named by its own trial
    by_stimulus = defaultdict(list)
    for t in tables:
        rows = manifest(tmp_path / "stim" / t.stem)
        assert len(rows) == 54
        for r in rows:
            side = json.loads((tmp_path / "stim" / t.stem / f"{r['trial_id']}.json").read_text())
            assert side["trial"]["trial_id"] == r["trial_id"] and side["trial"]["meta"]["participant"] == t.stem[-3:]
            key = (r["distance_m"], r["azimuth_deg"], r["elevation_deg"])
            by_stimulus[key].append(tmp_path / "stim" / t.stem / r["file"])
    assert len(by_stimulus) == 18 and all(len(v) == 12 for v in by_stimulus.values())
    # a render of each stimulus alone (a one-row table, another trial id and seed): the same bytes
    for (d, az, el), files in by_stimulus.items():
        alone = tmp_path / f"alone_{d}_{az}_{el}.csv"
        alone.write_text("trial_id,preset,duration_s,ramp_ms,distance_m,azimuth_deg,elevation_deg,seed\n"
                         f"solo,visual-system,0.1,5,{d},{az},{el},1\n")
        out = tmp_path / "alone" / alone.stem
        assert not run_batches([(parse_table(alone), Options(out_dir=out))], progress="none").failures
        want = (out / "solo.wav").read_bytes()
        assert np.abs(sf.read(str(out / "solo.wav"))[0]).max() > 0  # a sound, not a silent file
        assert all(f.read_bytes() == want for f in files)


def test_a_rerun_renders_nothing_and_a_missing_row_only_rewrites_that_row(tmp_path, monkeypatch):
    tables = participants(tmp_path, n=2)
    parts = lambda: [(parse_table(t), Options(out_dir=tmp_path / "stim" / t.stem)) for t in tables]
    assert run_batches(parts(), progress="none").renders == 18
    res = run_batches(parts(), progress="none")
    assert (res.renders, res.rendered, res.unchanged) == (0, 0, 108)
    gone = tmp_path / "stim" / tables[1].stem / "t007.wav"
    gone.unlink()
    res = run_batches(parts(), progress="none")
    assert (res.renders, res.rendered, res.unchanged) == (1, 1, 107) and gone.exists()


def test_rows_differing_only_in_their_level_are_distinct_stimuli(tmp_path):
    t = tmp_path / "t.csv"
    t.write_text("trial_id,preset,distance_m,duration_s,level_db,meta.c\n"
                 "a,visual-system,1,0.1,-12,x\nb,visual-system,1,0.1,-12,y\nc,visual-system,1,0.1,-18,x\n")
    res = run_batches([(parse_table(t), Options(out_dir=tmp_path / "o"))], progress="none")
    assert res.renders == 2
    a, b, c = ((tmp_path / "o" / f"{n}.wav").read_bytes() for n in "abc")
    assert a == b != c
