"""The benchmark function the CLI calls (`sonify bench`): structure only, never a wall time."""

from sonify.stereo.bench import bench_frontend, format_report


def test_bench_report_structure():
    rep = bench_frontend(frames=2, sizes=((160, 120),), matchers=("sad",), input_size=(320, 240))
    assert rep["threads"] == 1 and rep["input_size"] == [320, 240]
    (r,) = rep["results"]
    assert r["matcher"] == "sad" and r["match_size"] == [160, 120]
    assert r["ratio"] > 0 and r["fps"] > 0 and set(r["stages_ms"]) >= {"match", "ground", "grid", "total"}
    assert "sad" in format_report(rep)
