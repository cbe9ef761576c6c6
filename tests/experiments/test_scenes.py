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
from sonify.experiments.scenes import pattern_thirds, timeline_for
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


@pytest.mark.parametrize("preset, cols, thirds", [
    ("visual-system", 16, ([0, 1, 2, 3, 4], [5, 6, 7, 8, 9, 10], [11, 12, 13, 14, 15])),
    ("varde-belt", 16, ([0, 1, 2, 3, 4], [5, 6, 7, 8, 9, 10], [11, 12, 13, 14, 15])),
])
def test_belt_pattern_blocks_the_thirds_of_the_view(tmp_path, preset, cols, thirds):
    """Each blocked third: every one of its columns sees the wall, nearest at the pattern's distance,
    standing in the walker's path and under the camera (clear of the head-height band);
    the free third: not one cell of its columns sees anything, in any row."""
    trials = table(tmp_path, "trial_id,preset,belt_pattern,distance_m\n"
                             f"l,{preset},left,2\nb,{preset},blocked,1.2\nc,{preset},centre,3\nr,{preset},right,4.5\n")
    assert [list(x) for x in pattern_thirds(cols)] == [list(x) for x in thirds]
    for t in trials:
        p = prepare(t, Options(out_dir=tmp_path))
        g = next(iter(timeline_for(p).grids()))
        assert g.shape[1] == cols
        want_free = {"left": 0, "centre": 1, "right": 2, "blocked": None}[t.belt_pattern]
        for i, third in enumerate(thirds):
            d = g.distance[:, third]
            if i == want_free:
                assert np.isposinf(d).all(), (t.belt_pattern, i)
            else:
                assert np.isfinite(d).any(axis=0).all(), (t.belt_pattern, i)
                assert np.nanmin(np.where(np.isfinite(d), d, np.nan), axis=0) == \
                    pytest.approx(np.full(len(third), t.distance_m), rel=0.05)
        lo, hi = g.height_span_m()
        wall = np.isfinite(g.distance)
        # in every column that sees a wall, some of it stands in a belt's path band (0.15..2 m
        # above the ground); every cell that sees a wall looks at it at or below its top, 0.15 m
        # under the camera (so nothing at head height)
        in_path = wall & (hi > 0.15) & (lo < 2.0)
        assert (in_path.any(axis=0) == wall.any(axis=0)).all() and wall.any()
        assert (lo[wall] <= p.resolved.camera.height_m - 0.15 + 1e-6).all()
        assert not np.isnan(g.distance).any()


def test_thirds_of_other_grid_widths():
    assert [list(x) for x in pattern_thirds(12)] == [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9, 10, 11]]
    assert [list(x) for x in pattern_thirds(9)] == [[0, 1, 2], [3, 4, 5], [6, 7, 8]]
    assert [len(x) for x in pattern_thirds(10)] == [3, 4, 3]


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
