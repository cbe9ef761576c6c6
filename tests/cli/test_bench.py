"""`sonify bench`: its flags, and the clean re-run: with a BLAS-slowing variable set, the command
runs itself again without it (one thread, the child flag set, what was unset named); without, or
in that child, it runs the benchmarks here."""

import subprocess
import sys

import pytest

import sonify.bench.run as bench_run
from sonify.cli.bench import child_command
from sonify.cli.main import build_parser


def test_parser():
    a = build_parser().parse_args(["bench"])
    assert (a.json, a.seconds, a.live) == (False, 60.0, False)
    a = build_parser().parse_args(["bench", "--json", "--seconds", "5", "--live"])
    assert (a.json, a.seconds, a.live) == (True, 5.0, True)


def test_child_command_repeats_the_flags():
    a = build_parser().parse_args(["bench", "--json", "--seconds", "5", "--live"])
    assert child_command(a) == [sys.executable, "-m", "sonify", "bench", "--seconds", "5.0", "--json", "--live"]
    a = build_parser().parse_args(["bench"])
    assert child_command(a) == [sys.executable, "-m", "sonify", "bench", "--seconds", "60.0"]


@pytest.fixture
def no_benchmarks(monkeypatch):
    """run_all replaced: records its arguments, returns a tiny result."""
    calls = []

    def fake(seconds, live, on_stage=None):
        calls.append((seconds, live))
        return {"environment": {"unset_for_this_run": ""}, "audio": {"engine_x_realtime": 42.0}}

    monkeypatch.setattr(bench_run, "run_all", fake)
    return calls


def test_reruns_without_the_slowing_variables(monkeypatch, run_cli, no_benchmarks):
    seen = []
    monkeypatch.setattr(subprocess, "call", lambda argv, env: seen.append((argv, env)) or 3)
    monkeypatch.setenv("OPENBLAS_CORETYPE", "haswell")
    monkeypatch.delenv("OPENBLAS_L2_SIZE", raising=False)
    monkeypatch.delenv("SONIFY_BENCH_CHILD", raising=False)
    code, out, _ = run_cli("bench", "--seconds", "2")
    assert code == 3 and out == "" and no_benchmarks == []  # the child's status, nothing run here
    (argv, env), = seen
    assert argv[-3:] == ["bench", "--seconds", "2.0"]
    assert "OPENBLAS_CORETYPE" not in env
    assert (env["SONIFY_BENCH_CHILD"], env["SONIFY_BENCH_UNSET"]) == ("1", "OPENBLAS_CORETYPE")
    assert (env["OPENBLAS_NUM_THREADS"], env["OMP_NUM_THREADS"]) == ("1", "1")


def test_reruns_on_one_blas_thread_where_blas_would_use_more(monkeypatch, run_cli, no_benchmarks):
    """No slowing variable, but BLAS free to use every core: the in-process baselines (the engine
    alone) would run multi-threaded while the render children run on one; re-run on one thread."""
    seen = []
    monkeypatch.setattr(subprocess, "call", lambda argv, env: seen.append((argv, env)) or 0)
    for v in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "SONIFY_BENCH_CHILD", "OPENBLAS_NUM_THREADS"):
        monkeypatch.delenv(v, raising=False)
    code, out, _ = run_cli("bench", "--seconds", "2")
    assert code == 0 and out == "" and no_benchmarks == []
    (argv, env), = seen
    assert (env["SONIFY_BENCH_CHILD"], env["SONIFY_BENCH_UNSET"]) == ("1", "")  # nothing unset to report
    assert (env["OPENBLAS_NUM_THREADS"], env["OMP_NUM_THREADS"]) == ("1", "1")


@pytest.mark.parametrize("child", [True, False])
def test_runs_here_in_the_child_or_without_the_variables(monkeypatch, run_cli, no_benchmarks, child):
    monkeypatch.setattr(subprocess, "call", lambda *a, **k: pytest.fail("must not re-run"))
    if child:
        monkeypatch.setenv("OPENBLAS_CORETYPE", "haswell")
        monkeypatch.setenv("SONIFY_BENCH_CHILD", "1")
    else:
        monkeypatch.delenv("OPENBLAS_CORETYPE", raising=False)
        monkeypatch.delenv("OPENBLAS_L2_SIZE", raising=False)
        monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")  # already one BLAS thread: measured here
    code, out, _ = run_cli("bench", "--seconds", "2", "--live")
    assert code == 0 and no_benchmarks == [(2.0, True)]
    assert out.splitlines() == ["[audio]", "  engine_x_realtime: 42"]
    code, out, _ = run_cli("bench", "--json")
    assert code == 0 and '"engine_x_realtime": 42.0' in out
