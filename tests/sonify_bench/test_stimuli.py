"""The [stimuli] benchmark (issue 22's case): the generated table of binaural tones, the peer's
tones taken from sonify's own cues, and a small run of real ``sonify stimuli`` and slab children."""

import numpy as np
import pytest
import soundfile as sf

from sonify.audio.binaural import woodworth_itd_s
from sonify.bench.stimuli import PAN_LAW, REQUIRED, bench_stimuli, child_env, slab_tones, tone_table
from sonify.experiments.trials import parse_table
from sonify.grid import cell_angles_deg


def test_the_table_is_200_binaural_half_second_ramped_tones_spread_over_every_cell_row_and_column(tmp_path):
    trials = parse_table(tone_table(tmp_path / "t.csv"))
    assert len(trials) == 200 and len({t.trial_id for t in trials}) == 200
    assert {t.duration_s for t in trials} == {0.5} and {t.ramp_ms for t in trials} == {10.0}
    assert {t.overrides for t in trials} == {(f"audio.pan_law={PAN_LAW}",)}
    az = np.round(cell_angles_deg(16, 60.0), 3)
    el = np.round(-cell_angles_deg(15, 45.0), 3)
    assert sorted({t.azimuth_deg for t in trials}) == sorted(az.tolist())  # every column, at its centre
    assert sorted({t.elevation_deg for t in trials}) == sorted(el.tolist())  # every row
    assert len({(t.azimuth_deg, t.elevation_deg, t.distance_m) for t in trials}) == 200


def test_the_peers_tones_are_sonifys_voices_with_woodworths_itd_and_the_laws_ild(tmp_path):
    tones = slab_tones(tone_table(tmp_path / "t.csv", n=6))
    assert len(tones) == 6
    for (name, dur, sr, ramp_s, voices), t in zip(tones, parse_table(tmp_path / "t.csv")):
        assert name == f"{t.trial_id}.wav" and (dur, sr, ramp_s) == (0.5, 48000, 0.01)
        (freq, amp, itd, ild), = voices  # one object, one cell: one voice
        assert 65 < freq < 1600 and 0 < amp <= 1
        assert itd == pytest.approx(float(woodworth_itd_s(np.array([t.azimuth_deg]))[0]), abs=1e-9)
        assert np.sign(ild) == -np.sign(t.azimuth_deg)  # louder in the ear nearer the source


def test_the_children_cache_their_bytecode_outside_the_source_tree(tmp_path, monkeypatch):
    monkeypatch.setenv("PYTHONDONTWRITEBYTECODE", "1")
    env = child_env(tmp_path / "pyc")
    assert "PYTHONDONTWRITEBYTECODE" not in env and env["PYTHONPYCACHEPREFIX"] == str(tmp_path / "pyc")


def test_a_small_run_reports_rates_and_the_start_up_from_real_children():
    r = bench_stimuli(n=3, repeats=1, peer=False)  # slab's own program: the test below (its import is slow)
    assert r["sonify_stimuli_per_s_1_job"] > 0 and r["sonify_stimuli_per_s_2_jobs"] > 0
    assert r["sonify_startup_s"] > 0 and r["slab_stimuli_per_s"] is None and r["slab"] == "not run"


def test_the_ratios_are_slabs_time_over_sonifys(monkeypatch):
    from sonify.bench import stimuli

    monkeypatch.setattr(stimuli, "_have_slab", lambda: True)
    monkeypatch.setattr(stimuli, "_work", lambda folder, n, slab: (folder, folder))
    times = {"sonify_1": 4.0, "sonify_2": 2.5, "sonify_startup": 0.4, "slab": 5.0, "slab_startup": 2.0,
             "slab_loop": 1.0}
    monkeypatch.setattr(stimuli, "_round", lambda root, work, env: dict(times))
    r = bench_stimuli(n=200, repeats=2)
    assert r["sonify_stimuli_per_s_1_job"] == 50 and r["slab_stimuli_per_s"] == 40
    assert r["sonify_1_job_vs_slab"] == 1.25 and r["sonify_2_jobs_vs_slab"] == 2.0 and r["sonify_2_jobs_vs_1"] == 1.6
    assert r["slab_loop_stimuli_per_s"] == 200 and set(REQUIRED) <= set(r)


def test_slabs_program_writes_the_ramped_binaural_tones(tmp_path):
    pytest.importorskip("slab")
    import json
    import subprocess
    import sys

    from sonify.bench.stimuli import SLAB_PROGRAM

    spec = tmp_path / "s.json"
    spec.write_text(json.dumps(slab_tones(tone_table(tmp_path / "t.csv", n=2))))
    (tmp_path / "o").mkdir()
    subprocess.run([sys.executable, "-c", SLAB_PROGRAM, str(spec), str(tmp_path / "o")], check=True)
    audio, sr = sf.read(str(tmp_path / "o" / "tone-001.wav"))
    assert sr == 48000 and audio.shape == (24000, 2)
    assert np.abs(audio[:5]).max() < 1e-3 < np.abs(audio[12000:12480]).max()  # the onset ramp
