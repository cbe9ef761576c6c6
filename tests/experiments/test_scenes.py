"""Trials as timelines: an object lands in its cell at its depth, belt patterns block thirds of the
view, moving objects approach, scene and grid files go through the inputs."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from sonify.encoders.tonal import TonalParams, row_frequencies
from sonify.experiments.batch import run_batch
from sonify.experiments.prepare import Options, prepare
from sonify.experiments.scenes import timeline_for
from sonify.grid import DepthGrid

from experiments.stimtools import SR, manifest, read, steady, table
from measure import dominant_freq, rms_db


def test_every_object_sounds_as_exactly_its_cell(tmp_path):
    """The object lands in the intended cell, alone, at the intended depth."""
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,set.camera.pitch_deg\n"
                             "a,visual-system,-25.131,18.334,0.5,10\nb,visual-system,14.176,-12,2.9,0\n"
                             "c,visual-system,2,-21,3,25\n")
    for t in trials:
        p = prepare(t, Options(out_dir=tmp_path))
        g = next(iter(timeline_for(p).grids()))
        assert np.flatnonzero(np.isfinite(g.distance)).tolist() == [p.cell[0] * 16 + p.cell[1]]
        assert float(g.distance[p.cell]) == pytest.approx(t.distance_m, rel=0.004)


def test_belt_pattern_blocks_the_thirds_of_the_view(tmp_path):
    trials = table(tmp_path, "trial_id,preset,belt_pattern,distance_m\nl,visual-system,left,2\n"
                             "b,visual-system,blocked,1.2\nc,visual-system,centre,3\n")
    for t in trials:
        g = next(iter(timeline_for(prepare(t, Options(out_dir=tmp_path))).grids()))
        lower = g.distance[8:]  # below the horizon
        thirds = [lower[:, :5], lower[:, 6:10], lower[:, 11:]]
        blocked = [bool(np.isfinite(x).all()) for x in thirds]
        free = [bool(np.isposinf(x).all()) for x in thirds]
        want = {"left": (0,), "centre": (1,), "right": (2,), "blocked": ()}[t.belt_pattern]
        for i in range(3):
            assert (free[i] if i in want else blocked[i]), (t.belt_pattern, i)
        finite = g.distance[np.isfinite(g.distance)]
        assert finite.min() == pytest.approx(t.distance_m, rel=0.05)


def test_moving_object_approaches_and_gets_louder(tmp_path):
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,approach_mps,duration_s\n"
                             "m,visual-system,2.067,0,3,1.0,2\n")
    run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
    x = sf.read(str(tmp_path / "o" / "m.wav"))[0]
    quarter = len(x) // 4
    assert rms_db(x[quarter:2 * quarter]) < rms_db(x[2 * quarter:3 * quarter]) < rms_db(x[3 * quarter:-2000])


def test_scene_and_grid_file_trials_render_through_the_pipeline(tmp_path):
    root = Path(__file__).resolve().parents[2]
    shutil.copy(root / "samples" / "scenes" / "street.toml", tmp_path / "street.toml")
    d = np.full((15, 16), np.inf, np.float32)
    d[3, 12] = 1.0
    DepthGrid(d, np.ones_like(d), 60.0, 45.0).save(tmp_path / "one.npz")
    trials = table(tmp_path, "trial_id,preset,scene,grid,duration_s\ns,visual-system,street.toml,,1.5\n"
                             "g,visual-system,,one.npz,0.5\n")
    run_batch(trials, Options(out_dir=tmp_path / "o", subtype="PCM_24"), progress="none")
    s, g = manifest(tmp_path / "o")
    assert s["kind"] == "scene" and s["input"].endswith("street.toml")
    assert sf.info(str(tmp_path / "o" / "s.wav")).subtype == "PCM_24"
    assert sf.info(str(tmp_path / "o" / "s.wav")).duration == pytest.approx(1.5)
    x = steady(read(tmp_path / "o", g))
    assert dominant_freq(x.sum(axis=1), SR) == pytest.approx(row_frequencies(TonalParams(), 15)[3], rel=0.003)
    side = json.loads((tmp_path / "o" / "s.json").read_text())
    assert side["input"]["kind"] == "scene" and len(side["input"]["sha256"]) == 64
