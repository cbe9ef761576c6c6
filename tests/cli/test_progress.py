"""Progress on stderr (sonify.cli.progress): on a terminal one line rewritten in place often enough
that a 10-minute render shows a change at least every 2 s of wall time; elsewhere plain lines at
most one every few seconds; nothing with --quiet. The rate limits run on a fake clock (no wall
time is asserted); the commands' wiring runs on a pseudo-terminal and through run_cli."""

import os
import subprocess
import sys

import pytest

import sonify.bench.run as bench_run
import sonify.cli.progress as progress_mod
from sonify.cli.progress import Progress, ProgressWriter, clock_text

import test_calibration as chess  # tests/stereo: rendered chessboard views of a known rig

SCENE = "samples/scenes/street.toml"
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class Stream:
    """A stderr stand-in recording each write with the fake clock's time."""

    def __init__(self, clock, tty):
        self.clock, self.tty, self.writes = clock, tty, []

    def write(self, text):
        self.writes.append((self.clock(), text))

    def flush(self):
        pass

    def isatty(self):
        return self.tty

    @property
    def text(self):
        return "".join(t for _, t in self.writes)


class FakeWav:
    sample_rate = 48000
    channels = 2

    def __init__(self):
        self.frames = 0

    def write(self, block):
        self.frames += len(block)


def render_ten_minutes(tty, wall_per_block=0.03, block=4096):
    """600 s of audio written in ``block``-sample blocks through a ProgressWriter, the fake clock
    advancing ``wall_per_block`` wall seconds per block (a render about 3 times real time)."""
    clock = FakeClock()
    stream = Stream(clock, tty)
    wav = FakeWav()
    total = 600 * wav.sample_rate
    with Progress("render", 600.0, "s", stream=stream, clock=clock) as p:
        writer = ProgressWriter(wav, p)
        while wav.frames < total:
            clock.t += wall_per_block
            writer.write(range(min(block, total - wav.frames)))
    return stream, clock, wav


def test_a_ten_minute_render_on_a_terminal_changes_at_least_every_two_seconds():
    stream, clock, wav = render_ten_minutes(tty=True)
    assert wav.frames == 600 * 48000 and wav.channels == 2  # the writer passes everything through
    draws = [(t, text) for t, text in stream.writes if text.startswith("\r")]
    times = [0.0] + [t for t, _ in draws] + [clock.t]
    assert max(b - a for a, b in zip(times, times[1:])) <= 2.0
    assert len(draws) >= clock.t / 2.0
    assert "\n" not in "".join(text for _, text in draws[:-1])  # one line, rewritten in place
    assert stream.text.endswith("\n")
    assert "render: 600.0 of 600.0 s (100 %)" in stream.writes[-2][1]
    assert "left" in draws[len(draws) // 2][1]  # the wall time left, once a second has passed


def test_off_a_terminal_plain_lines_at_most_one_every_few_seconds():
    stream, clock, _ = render_ten_minutes(tty=False)
    assert "\r" not in stream.text
    times = [t for t, _ in stream.writes]
    assert all(text.endswith("\n") and text.count("\n") == 1 for _, text in stream.writes)
    assert min(b - a for a, b in zip(times, times[1:])) >= progress_mod.PLAIN_EVERY_S
    assert len(times) >= clock.t / progress_mod.PLAIN_EVERY_S - 1  # and still regular
    assert stream.writes[0][1].startswith("render: ") and " of 600.0 s (" in stream.writes[0][1]


def test_a_short_run_off_a_terminal_prints_nothing():
    clock = FakeClock()
    stream = Stream(clock, tty=False)
    with Progress("grid", 10, "frames", stream=stream, clock=clock) as p:
        for _ in range(10):
            clock.t += 0.1
            p.advance(1)
    assert stream.writes == []


@pytest.mark.parametrize("tty", [True, False])
def test_quiet_prints_nothing(tty):
    clock = FakeClock()
    stream = Stream(clock, tty)
    with Progress("render", 600.0, "s", stream=stream, clock=clock, quiet=True) as p:
        for _ in range(100):
            clock.t += 10
            p.advance(6.0)
    assert stream.writes == []


def test_an_error_leaves_the_terminal_line_blank():
    clock = FakeClock()
    stream = Stream(clock, tty=True)
    with pytest.raises(RuntimeError):
        with Progress("render", 60.0, "s", stream=stream, clock=clock) as p:
            p.update(1.0)
            raise RuntimeError("boom")
    width = len(stream.writes[0][1]) - 1
    assert stream.writes[-1][1] == "\r" + " " * width + "\r"


def test_the_line_says_what_how_far_and_how_long_is_left():
    clock = FakeClock()
    p = Progress("render", 600.0, "s", stream=Stream(clock, True), clock=clock)
    clock.t = 20.0
    p.update(300.0)
    assert p.text() == "render: 300.0 of 600.0 s (50 %), 0:20 left"
    p = Progress("grid", 40, "frames", stream=Stream(clock, True), clock=clock)
    p.update(10)
    assert p.text() == "grid: 10 of 40 frames (25 %)"  # under a second: no estimate yet
    assert (clock_text(59.6), clock_text(61), clock_text(3725)) == ("1:00", "1:01", "1:02:05")


def run_on_pty(args, cwd):
    """Run ``python -m sonify ARGS`` with stderr on a pseudo-terminal: (status, stdout, what the
    terminal got)."""
    master, slave = os.openpty()
    try:
        proc = subprocess.Popen([sys.executable, "-m", "sonify", *map(str, args)], cwd=cwd,
                                stdout=subprocess.PIPE, stderr=slave, stdin=subprocess.DEVNULL)
    finally:
        os.close(slave)
    got = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:  # EIO: the child closed the terminal
            break
        if not chunk:
            break
        got += chunk
    os.close(master)
    out = proc.stdout.read().decode()
    proc.stdout.close()
    return proc.wait(timeout=300), out, got.decode()


@pytest.mark.parametrize("command, what", [
    (["render", f"{ROOT}/{SCENE}", "--duration", "2", "-o", "x.wav"], "render: "),
    (["grid", f"{ROOT}/{SCENE}", "--duration", "1", "-o", "x.npz"], "grid: "),
])
def test_commands_draw_progress_on_a_terminal_and_none_with_quiet(tmp_path, command, what):
    code, out, tty = run_on_pty(command, tmp_path)
    assert code == 0, tty
    assert f"\r{what}" in tty and "(100 %)" in tty and tty.endswith("\n")
    assert "wrote" in out and what not in out  # results on stdout, progress on stderr only
    code, out, tty = run_on_pty([*command[:-1], "y" + command[-1]] + ["--quiet"], tmp_path)
    assert code == 0 and tty == "" and "wrote" in out


def test_render_off_a_terminal_writes_plain_lines(run_cli, monkeypatch, tmp_path):
    monkeypatch.setattr(progress_mod, "PLAIN_EVERY_S", 0.0)  # every block: the wiring, not the rate
    # the offline engine writes 64 blocks at a time (4.3 s of audio at 15 fps): 20 s gives 5 lines
    code, _, err = run_cli("render", SCENE, "--duration", "20", "-o", tmp_path / "a.wav")
    assert code == 0 and "\r" not in err
    lines = err.splitlines()
    assert len(lines) > 3 and all(line.startswith("render: ") and " of 20.0 s (" in line for line in lines)
    code, _, err = run_cli("render", SCENE, "--duration", "1", "-o", tmp_path / "b.wav", "--quiet")
    assert code == 0 and err == ""


def test_bench_says_how_long_it_runs_and_counts_its_sections(run_cli, monkeypatch):
    monkeypatch.setattr(progress_mod, "PLAIN_EVERY_S", 0.0)
    monkeypatch.setenv("SONIFY_BENCH_CHILD", "1")  # measure here, no clean re-run

    def fake(seconds, live, on_stage=None):
        for n, name in enumerate(["audio", "belt"], 1):
            on_stage(name, n, 6)
        return {"environment": {"unset_for_this_run": ""}, "audio": {"engine_x_realtime": 42.0}}

    monkeypatch.setattr(bench_run, "run_all", fake)
    code, out, err = run_cli("bench", "--seconds", "60")
    lines = err.splitlines()
    assert code == 0 and out.splitlines() == ["[audio]", "  engine_x_realtime: 42"]
    assert lines[0] == "bench: runs about 2 minutes on 2 cores (6 benchmarks, a 60 s timeline); --quiet hides the progress"
    assert lines[1:] == ["bench, running audio: 0 of 6 benchmarks done (0 %)",
                         "bench, running belt: 1 of 6 benchmarks done (16 %)"]
    _, _, longer = run_cli("bench", "--seconds", "3600", "--live")
    assert longer.splitlines()[0] != lines[0]  # the estimate follows --seconds and --live
    code, out, err = run_cli("bench", "--quiet")
    assert code == 0 and err == "" and out


def test_calibrate_counts_the_pairs_searched(run_cli, monkeypatch, tmp_path):
    monkeypatch.setattr(progress_mod, "PLAIN_EVERY_S", 0.0)
    lefts, rights = chess.write_views(tmp_path, *chess.render_views(2))
    code, _, err = run_cli("calibrate", "--left", *lefts, "--right", *rights, "-o", tmp_path / "c.json")
    lines = err.splitlines()
    assert code == 2 and lines[:2] == ["calibrate: 1 of 2 pairs searched (50 %)",
                                       "calibrate: 2 of 2 pairs searched (100 %)"]
    assert len(lines) == 3 and lines[2].startswith("sonify: error: ")


def test_demo_and_stimuli_progress_and_quiet(run_cli, monkeypatch, tmp_path):
    monkeypatch.setattr(progress_mod, "PLAIN_EVERY_S", 0.0)
    code, out, err = run_cli("demo", "-o", tmp_path / "d1")
    assert code == 0 and err.splitlines()[0].startswith("demo: ") and " of 8.0 s (" in err
    code, out, err = run_cli("demo", "-o", tmp_path / "d2", "--quiet")
    assert code == 0 and err == "" and "wrote" in out
    battery = ["stimuli", "--battery", "visual-system-distance", "--limit", "1"]
    code, _, err = run_cli(*battery, "-o", tmp_path / "s1")
    lines = err.splitlines()
    assert code == 0 and len(lines) == 1 and lines[0].startswith("[1/1] dist-001: rendered")
    code, _, err = run_cli(*battery, "-o", tmp_path / "s2", "--quiet")
    assert code == 0 and err == ""
