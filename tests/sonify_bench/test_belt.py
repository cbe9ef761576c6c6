"""bench_belt runs and reports what `sonify bench` prints (tiny sizes; no wall time asserted)."""

from sonify.bench.belt import bench_belt, format_report


def test_bench_belt_smoke():
    r = bench_belt(frames=5, wav_seconds=2.0)
    assert set(r["per_frame"]) >= {"tonal", "varde-belt (mode)", "ring-belt (8)", "lechal"}
    assert r["per_frame"]["tonal"]["x_tonal_encode"] == 1.0
    assert r["wav_10min"]["motors"] == 8 and r["wav_10min"]["pwm_8000hz"]["x_realtime"] > 0
    assert "x real time" in format_report(r)
