"""The [render] benchmark: real ``sonify render`` children on generated sequences, their peak RSS
measured, the engine and naive baselines from the same cues."""

import pytest
import numpy as np

from sonify.bench.gridseq import write_grid_sequence
from sonify.bench.render import bench_render, run_render
from sonify.grid import load_grids


def test_the_generated_sequence_is_an_ordinary_grid_file_whose_frames_all_differ(tmp_path):
    grids = load_grids(write_grid_sequence(tmp_path / "w.npz", 10.0))
    assert len(grids) == 150 and grids[0].shape == (15, 16)
    assert np.allclose(np.diff([g.t for g in grids]), 1 / 15)
    assert all(not np.array_equal(a.distance, b.distance, equal_nan=True) for a, b in zip(grids, grids[1:]))
    d = grids[40].distance
    assert np.isnan(d).any() and np.isinf(d).any() and (np.nanmin(d) < 3)  # unknown, free and near cells


def test_a_render_child_reports_its_wall_time_cpu_time_and_peak_rss(tmp_path):
    wall, cpu, rss = run_render(write_grid_sequence(tmp_path / "w.npz", 3.0), tmp_path / "o.wav")
    assert wall > 0 and 20 < rss < 2000 and (tmp_path / "o.wav").is_file()
    assert 0.1 < cpu < 2 * wall + 1      # the child's own CPU (a one-thread render, imports included)


def test_the_section_reports_marginal_speed_baselines_and_rss_for_both_durations():
    r = bench_render(short_s=2.0, long_s=6.0, memory_s=None)
    assert r["end_to_end_marginal_x_realtime"] > 0
    assert r["engine_x_realtime"] > r["naive_x_realtime"] > 0
    # (the report rounds each figure after dividing the unrounded ones: equal to 0.002)
    assert r["end_to_end_vs_engine"] == pytest.approx(r["end_to_end_marginal_x_realtime"] / r["engine_x_realtime"], abs=0.002)
    assert r["end_to_end_vs_engine.grid.default"] == pytest.approx(
        r["marginal_x_realtime.grid.default"] / r["engine_x_realtime.default"], abs=0.002)
    assert r["engine_block_x_realtime"] > 0
    assert r["peak_rss_mib_2s"] > 20 and r["peak_rss_mib_6s"] > 20
    # both tonal presets on both kinds of input (the grid sequence and the demo street scene)
    assert {k for k in r if k.startswith("marginal_x_realtime.")} == {
        "marginal_x_realtime.grid.default", "marginal_x_realtime.scene.visual-system", "marginal_x_realtime.scene.default"}
    assert all(r[k] > 0 for k in r if k.startswith("marginal_x_realtime."))
    # every marginal ratio has its CPU-time twin beside it
    assert {k.replace("_cpu_x_", "_x_") for k in r if "marginal_cpu_x_realtime" in k} == {
        k for k in r if "marginal_x_realtime" in k}
    assert all(r[k] > 0 for k in r if "marginal_cpu_x_realtime" in k)


def test_the_engine_baseline_is_the_offline_engine_for_both_grid_presets(tmp_path):
    """The engine-alone figure is the engine an offline render uses (chunked), the per-block one
    beside it; the default preset has its own baseline and end-to-end ratio (fields, not times)."""
    from sonify.bench.render import _engine_and_naive

    r = _engine_and_naive(write_grid_sequence(tmp_path / "w.npz", 3.0), 3.0)
    assert set(r) == {"engine_x_realtime", "engine_block_x_realtime", "naive_x_realtime", "encode_ms_per_frame",
                      "encode_many_ms_per_frame", "engine_x_realtime.default", "encode_ms_per_frame.default",
                      "encode_many_ms_per_frame.default"}
    assert all(v > 0 for v in r.values())


def test_the_engine_alone_flushes_a_chunked_engine_like_the_block_engine(tmp_path):
    from sonify.audio.engine import AudioEngine
    from sonify.audio.chunked import ChunkedEngine
    from sonify.pipeline import resolve
    from sonify.preset import load_preset
    from sonify.render.offline import offline_block, render_timeline

    res = resolve(load_preset("visual-system"))
    grids = load_grids(write_grid_sequence(tmp_path / "w.npz", 2.0))
    state = res.new_encoder_state()
    cues = [res.encoder.encode(g, state) for g in grids]
    block = offline_block(res.audio.sample_rate, 15.0)
    a = render_timeline(cues, AudioEngine(res.audio, block=block), 2.0).audio
    b = render_timeline(cues, ChunkedEngine(res.audio, block=block), 2.0).audio
    assert np.abs(a).max() > 0.01 and np.abs(a - b).max() <= 1e-6
