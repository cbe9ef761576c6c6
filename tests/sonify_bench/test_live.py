"""The live benchmark's report: every run (JACK dummy scene, stereo pairs quiet and loaded, ALSA
null) summarised against its target, with the device's output latency and the dropped frames;
the live children, the JACK server, the pairs and the CPU hogs replaced by fakes (the assembly
and the arithmetic of the targets are checked, never a time)."""

import contextlib

import pytest

import sonify.bench.live as live
from sonify.cli.bench import FIXED_S, LIVE_RUNS, PER_TIMELINE_S, estimate_s


def _stats(p99_s: float, out_s: float = 0.0125, dropped: int = 0) -> dict:
    """What ``sonify live --stats`` writes, the fields the summary reads."""
    return {"device": "fake", "wall_s": 2.0, "audio_s": 2.0, "callbacks": 375, "underruns": 0,
            "callback_load": {"p50": 0.01, "p99": 0.02, "max": 0.05},
            "latency_s": {"p50": p99_s / 2, "p99": p99_s, "max": p99_s}, "output_latency_s": out_s,
            "frames": {"source": 60, "applied": 60 - dropped, "dropped": dropped, "dropped_stale": dropped,
                       "dropped_at_capture": 0, "dropped_at_source": 0, "replaced_before_played": 0,
                       "frame_interval_s": 1 / 30, "age_at_encode_s": {"p50": 0.01, "p99": 0.02}},
            "sensor_lost": 0, "errors": {"pipeline": 0}}


@pytest.fixture
def faked(monkeypatch, tmp_path):
    runs = []
    p99 = {"jack": 0.030, "pairs": 0.050, "pairs-loaded": 0.090, "alsa": 0.2}

    def run(source, seconds, device, env, tmp, name):
        runs.append((name, device, source[1].split(":")[0]))
        return _stats(p99[name], dropped=7 if name == "pairs-loaded" else 0)

    @contextlib.contextmanager
    def server():
        yield "fake-server"

    @contextlib.contextmanager
    def hogs():
        yield [101, 102]

    monkeypatch.setattr(live, "_run", run)

    def floor(seconds, env):
        runs.append(("floor", "JACK", "none"))
        return {"callbacks": 100, "underruns": 1, "underrun_at_s": [0.5], "seconds": seconds, "underruns_per_min": 30.0}

    monkeypatch.setattr(live, "floor_run", floor)
    monkeypatch.setattr(live, "_jack_server", server)
    monkeypatch.setattr(live, "cpu_hogs", hogs)
    monkeypatch.setattr(live, "make_pairs", lambda d, seconds, fps: tmp_path / "calib.json")
    monkeypatch.setattr(live.shutil, "which", lambda name: "/usr/bin/" + name)
    return runs


def test_bench_live_reports_the_stereo_runs_quiet_and_loaded(faked):
    r = live.bench_live(2.0)
    assert [name for name, _, _ in faked] == ["jack", "pairs", "pairs-loaded", "floor", "floor", "alsa"]
    assert [src for _, _, src in faked] == ["scene", "pairs", "pairs", "none", "none", "scene"]
    assert {k for k in r} >= {"jack_dummy", "jack_dummy_pairs", "jack_dummy_pairs_loaded", "alsa_null",
                              "stereo_setup", "jack_dummy_floor", "jack_dummy_floor_loaded"}
    # the machine's own underruns beside ours, per minute (2 s runs of 375 callbacks, 0 underruns)
    assert r["jack_dummy_floor"]["underruns"] == 1 and r["jack_dummy_pairs"]["underruns_per_min"] == 0
    quiet, loaded = r["jack_dummy_pairs"], r["jack_dummy_pairs_loaded"]
    # the target: one frame interval + two blocks + the device's output latency; loaded: twice it
    expected = 1000 * (1 / live.FPS + 2 * live.BLOCK / live.SR) + 12.5
    assert quiet["output_latency_ms"] == 12.5
    assert quiet["latency_target_p99_ms"] == pytest.approx(expected, abs=0.01)
    assert loaded["latency_target_p99_ms"] == pytest.approx(2 * quiet["latency_target_p99_ms"], abs=0.01)
    assert quiet["meets_latency_target"] is True                # 50 ms against 56.5 ms
    assert loaded["cpu_hogs"] == 2
    assert loaded["frames_dropped"] == loaded["frames_dropped_stale"] == 7
    assert loaded["meets_latency_target"] is True               # 90 ms against twice the quiet target
    for run in ("jack_dummy", "jack_dummy_pairs", "jack_dummy_pairs_loaded", "alsa_null"):
        s = r[run]
        assert {"underruns", "callback_load_p99_pct", "latency_p50_ms", "latency_p99_ms", "frames_dropped",
                "frames_dropped_stale", "frames_replaced_before_played", "meets_load_target"} <= set(s)
    assert "unpaced" in r["alsa_null"]["note"]


def test_a_run_over_its_target_is_reported_as_missing_it(faked, monkeypatch):
    monkeypatch.setattr(live, "_run", lambda source, seconds, device, env, tmp, name: _stats(0.5))
    r = live.bench_live(2.0)
    assert r["jack_dummy_pairs"]["meets_latency_target"] is False
    assert r["jack_dummy_pairs_loaded"]["meets_latency_target"] is False


def test_a_failed_run_is_its_error_line(faked, monkeypatch):
    monkeypatch.setattr(live, "_run", lambda *a: {"error": "sonify: error: no such device"})
    r = live.bench_live(2.0)
    assert r["jack_dummy_pairs"] == {"error": "sonify: error: no such device"}
    assert r["jack_dummy_pairs_loaded"]["error"] == "sonify: error: no such device"


def test_the_estimate_counts_every_live_run():
    assert LIVE_RUNS == 4
    assert estimate_s(60, True) - estimate_s(60, False) >= 4 * 60 + 4 + 2 * 30   # four runs, the pairs, the floor
    assert estimate_s(60, False) == FIXED_S + PER_TIMELINE_S * 60
