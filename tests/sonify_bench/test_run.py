"""run_all assembles every benchmark's section (the live one only on request) and format_results
prints them as plain text; the benchmarks themselves are replaced by fakes here (they have their
own tests), so this checks the assembly, not the speed."""

import pytest

import sonify.bench.run as run
import sonify.stereo.bench as frontend_bench


@pytest.fixture
def fakes(monkeypatch):
    calls = []
    monkeypatch.setattr(run, "bench_audio", lambda seconds: calls.append(("audio", seconds)) or {"engine_x_realtime": 50.0})
    monkeypatch.setattr(run, "bench_belt", lambda: {"per_frame": {"tonal": {"encode_us": 12.5}}, "frames": 200})
    monkeypatch.setattr(run, "bench_encoders", lambda: {"15x16": {"tonal_us": 80.0}})
    monkeypatch.setattr(run, "bench_stimuli", lambda: {"sonify_stimuli_per_s_1_job": 9.0})
    monkeypatch.setattr(run, "bench_render", lambda: {"end_to_end_marginal_x_realtime": 20.0})
    monkeypatch.setattr(run, "bench_live", lambda seconds: calls.append(("live", seconds)) or {"alsa_null": {"underruns": 0}})
    monkeypatch.setattr(frontend_bench, "bench_frontend", lambda frames: {"frames": frames})
    monkeypatch.setattr(frontend_bench, "format_report", lambda r: f"frames {r['frames']}\nrow two")
    return calls


def test_run_all_sections(fakes, monkeypatch):
    monkeypatch.setenv("SONIFY_BENCH_UNSET", "OPENBLAS_CORETYPE")
    r = run.run_all(seconds=3.0)
    assert list(r) == ["environment", "audio", "belt", "encoders", "stimuli", "render", "frontend"]
    assert r["environment"]["unset_for_this_run"] == "OPENBLAS_CORETYPE"
    assert r["belt"] == {"per_frame.tonal.encode_us": 12.5, "frames": 200}
    assert fakes == [("audio", 3.0)]
    r = run.run_all(seconds=2.0, live=True)
    assert r["live"] == {"alsa_null.underruns": 0} and ("live", 2.0) in fakes


def test_format_results_text(fakes, monkeypatch):
    monkeypatch.setenv("SONIFY_BENCH_UNSET", "OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE")
    text = run.format_results(run.run_all(seconds=1.0))
    lines = text.splitlines()
    assert lines[0] == "note: OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE unset for this benchmark run (they slow numpy's BLAS here)"
    assert lines[1:] == ["[audio]", "  engine_x_realtime: 50", "[belt]", "  per_frame.tonal.encode_us: 12.5",
                         "  frames: 200", "[encoders]", "  15x16.tonal_us: 80", "[stimuli]", "  sonify_stimuli_per_s_1_job: 9",
                         "[render]", "  end_to_end_marginal_x_realtime: 20", "[frontend]",
                         "  frames 10", "  row two"]


def test_no_note_when_nothing_was_unset(fakes, monkeypatch):
    monkeypatch.delenv("SONIFY_BENCH_UNSET", raising=False)
    assert run.format_results(run.run_all(seconds=1.0)).splitlines()[0] == "[audio]"


def test_flatten_nested():
    assert run.flatten({"a": {"b": {"c": 1}, "d": 2.5}, "e": "x"}) == {"a.b.c": 1, "a.d": 2.5, "e": "x"}

