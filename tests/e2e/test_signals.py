"""Every terminating signal, every command (issue 25, item 7; docs/reliability.md): SIGTERM, SIGINT,
SIGHUP and SIGQUIT sent to a real ``sonify`` process once it is writing remove its temporaries and
end it with ``sonify: interrupted`` and exit 128 + N; a ``stimuli --jobs 2`` batch leaves no
worker behind; ``live`` writes its recording and stats on any of them and on a second Ctrl-C."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from livetools import write_scene

ROOT = Path(__file__).resolve().parents[2]
SCENE = '[scene]\nname = "pole"\nduration_s = {d}\n[[object]]\nkind = "pole"\nx_m = 0.3\ny_m = 2.0\n'


def start(*argv, env=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "sonify", *map(str, argv)], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def temporaries(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir() if ".~" in p.name and p.name.endswith(".tmp"))


def wait_for(cond, what: str, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


def children(pid: int) -> set[int]:
    """The processes whose parent is ``pid`` (from /proc/*/stat)."""
    found = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.add(int(entry))
    return found


def gone(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True


def interrupted(p: subprocess.Popen, sig: int, timeout: float = 60.0) -> str:
    """Send ``sig``; the process ends with 128 + sig and the one line; returns its stderr."""
    p.send_signal(sig)
    _, err = p.communicate(timeout=timeout)
    assert p.returncode == 128 + sig, err
    assert err.strip().splitlines()[-1] == "sonify: interrupted", err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP, signal.SIGQUIT])
def test_each_signal_ends_a_render_cleanly(tmp_path, sig):
    (tmp_path / "long.toml").write_text(SCENE.format(d=600.0))
    p = start("render", tmp_path / "long.toml", "-o", tmp_path / "o.wav", "--png", tmp_path / "o.png")
    try:
        wait_for(lambda: temporaries(tmp_path), "the render to start writing")
        interrupted(p, sig)
    finally:
        if p.poll() is None:
            p.kill()
    assert sorted(x.name for x in tmp_path.iterdir()) == ["long.toml"]


def trial_table(tmp_path: Path, n: int) -> Path:
    """``n`` one-second object trials (a few seconds of work in all)."""
    rows = "".join(f"t{i:02d},visual-system,{-20 + i % 40},0,{1 + i % 3}\n" for i in range(n))
    table = tmp_path / "t.csv"
    table.write_text("trial_id,preset,azimuth_deg,elevation_deg,distance_m\n" + rows)
    return table


@pytest.mark.parametrize("jobs", [1, 2])
def test_sigterm_ends_a_stimulus_batch_and_its_workers(tmp_path, jobs):
    out = tmp_path / "out"
    p = start("stimuli", trial_table(tmp_path, 60), "-o", out, "--jobs", jobs, "--progress", "plain")
    try:
        lines = []
        wait_for(lambda: lines.append(p.stderr.readline()) or "rendered" in lines[-1], "a first trial rendered")
        workers = children(p.pid)
        assert len(workers) == (2 if jobs == 2 else 0), workers
        err = interrupted(p, signal.SIGTERM)
    finally:
        if p.poll() is None:
            p.kill()
    wait_for(lambda: all(gone(w) for w in workers), "the workers to end", timeout=2)
    assert temporaries(out) == [], err
    wavs = sorted(x.name for x in out.glob("t*.wav"))
    assert 1 <= len(wavs) < 30, wavs  # what was finished before the signal stays; the rest was not rendered


def live(tmp_path: Path, jack_server: str) -> subprocess.Popen:
    """``sonify live`` on a paced JACK dummy server, recording, once it has started recording."""
    scene = write_scene(tmp_path / "scene.toml", duration=60.0)
    p = start("live", "--source", f"scene:{scene}", "--device", "JACK", "--record", tmp_path / "r.wav",
              "--stats", tmp_path / "st.json", env=dict(os.environ, JACK_DEFAULT_SERVER=jack_server))
    deadline = time.monotonic() + 30
    while "Ctrl-C stops" not in (line := p.stdout.readline()):
        if not line or time.monotonic() > deadline:
            p.kill()
            pytest.fail(p.stderr.read())
    wait_for(lambda: temporaries(tmp_path), "the recording to start")
    time.sleep(0.5)
    return p


def published(tmp_path: Path) -> dict:
    """The recording, its sidecar and the stats are there, whole, and no temporary is left."""
    import soundfile as sf

    assert temporaries(tmp_path) == []
    x, sr = sf.read(str(tmp_path / "r.wav"))
    assert len(x) > sr // 4
    stats = json.loads((tmp_path / "st.json").read_text())
    assert json.loads((tmp_path / "r.json").read_text())["live"]["stats"]["interrupted"] is True
    return stats


@pytest.mark.live
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT])
def test_live_publishes_its_recording_on_each_signal(tmp_path, jack_server, sig):
    p = live(tmp_path, jack_server)
    try:
        interrupted(p, sig, timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    assert published(tmp_path)["signals"] == [signal.Signals(sig).name]


@pytest.mark.live
def test_live_publishes_its_recording_on_a_second_ctrl_c(tmp_path, jack_server):
    p = live(tmp_path, jack_server)
    try:
        p.send_signal(signal.SIGINT)
        time.sleep(0.03)  # the first stop is fading out (80 ms) or writing: the second must not lose the files
        interrupted(p, signal.SIGINT, timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    assert published(tmp_path)["signals"][0] == "SIGINT"  # the second may come after the stats were written
