"""``sonify live`` on the wearable, end to end as subprocesses: the belt through a serial line (a
pseudo-terminal pair, this test playing the microcontroller), the motors off at once on Ctrl-C and
SIGTERM (measured on the driver's side), an unpaced audio device refused unless allowed, a missing
one in plain words, and ``--record-grids`` replayed offline as the walker heard it live.

Nothing here asserts a wall time but the generous safety bounds: motors off within 0.2 s of the
signal, a line at least every driver timeout (0.3 s)."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
import tty
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from livetools import alsa_null_home, wall_scene, write_scene

ROOT = Path(__file__).resolve().parents[2]


def env_for(**extra):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.update(extra)
    return env


def sonify(*args):
    return [sys.executable, "-m", "sonify", *map(str, args)]


def csv_rows(path):
    lines = Path(path).read_text().splitlines()
    assert lines[0] == "t_s,motor,duty"
    return lines[1:]


def parsed(lines):
    return [(float(t), int(m), float(d)) for t, m, d in (line.split(",") for line in lines)]


class Driver:
    """A microcontroller played by the test: the master side of a pseudo-terminal pair; every
    line received with the monotonic time it arrived."""

    def __init__(self):
        pytest.importorskip("serial", reason="pyserial is the belt-serial extra (pip install 'sonify[belt-serial]')")
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.port = os.ttyname(self.slave)
        self.lines: list[tuple[float, str]] = []
        self._buf = b""
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        while True:
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            if not data:
                return
            now = time.monotonic()
            self._buf += data
            while b"\n" in self._buf:
                line, self._buf = self._buf.split(b"\n", 1)
                self.lines.append((now, line.decode("ascii").rstrip("\r")))

    def rows(self):
        return [line for _, line in self.lines if line[:1].isdigit()]

    def wait_for(self, test, timeout=20.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for at, line in list(self.lines):
                if test(line):
                    return at
            time.sleep(0.002)
        raise AssertionError(f"no such line within {timeout} s: {self.lines[-5:]}")

    def close(self):
        os.close(self.slave)
        os.close(self.master)


@pytest.mark.live
def test_serial_lines_equal_the_belt_record_and_the_offline_schedule(tmp_path, jack_server):
    scene = wall_scene(tmp_path / "wall.toml")
    drv = Driver()
    try:
        r = subprocess.run(sonify("live", "--source", f"scene:{scene}", "--preset", "varde-belt", "--device", "JACK",
                                  "--fps", 15, "--belt-out", f"serial:{drv.port}", "--belt-record", tmp_path / "sent.csv"),
                           env=env_for(), capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        drv.wait_for(lambda line: line == "off", timeout=5)
    finally:
        drv.close()
    lines = [line for _, line in drv.lines]
    assert lines[0] == "sonify-belt 1 keepalive_ms=100 timeout_ms=300" and lines[-1] == "off"
    assert set(lines[1:-1]) - set(drv.rows()) <= {"k"}
    assert drv.rows() == csv_rows(tmp_path / "sent.csv")  # what the driver got is the record
    gaps = np.diff([at for at, _ in drv.lines])
    assert gaps.max() < 0.3, gaps.max()  # never a silence the driver would take for a dead sonify
    assert f"wrote {tmp_path / 'sent.csv'}" in r.stdout
    # ... and the same schedule as the offline render of the same scene
    off = subprocess.run(sonify("render", scene, "--preset", "varde-belt", "--fps", 15, "-o", tmp_path / "o.wav",
                                "--belt", tmp_path / "offline.csv"), env=env_for(), capture_output=True, text=True)
    assert off.returncode == 0, off.stderr
    live, offline = parsed(csv_rows(tmp_path / "sent.csv")), parsed(csv_rows(tmp_path / "offline.csv"))
    assert [(m, d) for _, m, d in live] == [(m, d) for _, m, d in offline]
    assert any(0 < d < 1 for _, _, d in offline) and len(offline) > 12  # kicks, duties, headings
    period = 1 / 15  # the frame period (varde-belt has no update-rate limit)
    assert np.all(np.abs(np.array([t for t, _, _ in live]) - [t for t, _, _ in offline]) <= period)


@pytest.mark.live
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 0), (signal.SIGTERM, 143)])
def test_motors_go_off_within_0_2_s_of_ctrl_c_and_sigterm(tmp_path, jack_server, sig, code):
    scene = wall_scene(tmp_path / "near.toml", duration=30.0, y=1.4, v=0.0)  # a wall 1.4 m ahead: all on
    drv = Driver()
    p = subprocess.Popen(sonify("live", "--source", f"scene:{scene}", "--preset", "varde-belt", "--device", "JACK",
                                "--belt-out", f"serial:{drv.port}", "--belt-record", tmp_path / "sent.csv"),
                         env=env_for(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        drv.wait_for(lambda line: line[:1].isdigit() and float(line.split(",")[2]) > 0)  # a motor is on
        time.sleep(0.5)
        sent = time.monotonic()
        p.send_signal(sig)
        got_off = drv.wait_for(lambda line: line == "off", timeout=5)
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
        drv.close()
    assert got_off - sent < 0.2, got_off - sent
    rows = parsed(drv.rows())
    last = {m: d for _, m, d in rows}
    assert last and all(d == 0.0 for d in last.values())  # every motor's last duty is off
    assert any(d > 0 for _, _, d in rows)
    assert p.returncode == code, err
    assert drv.rows() == csv_rows(tmp_path / "sent.csv")  # the record is written after a signal too


@pytest.mark.live
def test_motors_go_off_at_the_end_of_the_duration(tmp_path, jack_server):
    """--duration 1.5: the driver gets every motor off and ``off`` within 0.2 s of the stop (1.5 s
    after the first row, which came with the first frame, after the audio started)."""
    scene = wall_scene(tmp_path / "near.toml", duration=30.0, y=1.4, v=0.0)
    drv = Driver()
    try:
        r = subprocess.run(sonify("live", "--source", f"scene:{scene}", "--preset", "varde-belt", "--device", "JACK",
                                  "--duration", 1.5, "--belt-out", f"serial:{drv.port}",
                                  "--belt-record", tmp_path / "sent.csv"),
                           env=env_for(), capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        got_off = drv.wait_for(lambda line: line == "off", timeout=5)
    finally:
        drv.close()
    first_row = drv.wait_for(lambda line: line[:1].isdigit())
    assert got_off - first_row <= 1.5 + 0.2, got_off - first_row
    rows = parsed(csv_rows(tmp_path / "sent.csv"))
    assert drv.rows() == csv_rows(tmp_path / "sent.csv")
    last = {m: (t, d) for t, m, d in rows}
    on = {m for _, m, d in rows if d > 0}
    assert on and all(d == 0.0 for t, d in last.values()), last
    assert all(1.3 <= last[m][0] <= 1.5 + 0.2 for m in on), last  # off at the stop (belt time 0 = first frame)


def test_a_serial_port_that_cannot_open_is_one_line_and_nothing_is_written(tmp_path):
    pytest.importorskip("serial", reason="pyserial is the belt-serial extra (pip install 'sonify[belt-serial]')")
    alsa_null_home(tmp_path)  # skips without PortAudio
    scene = write_scene(tmp_path / "s.toml", 1.0)
    r = subprocess.run(sonify("live", "--source", f"scene:{scene}", "--belt-out", "serial:/no/such/tty",
                              "--belt-record", tmp_path / "b.csv", "--record", tmp_path / "r.wav"),
                       env=env_for(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.splitlines() == [
        "sonify: error: --belt-out serial:/no/such/tty: cannot open the port "
        + r.stderr.split("cannot open the port ", 1)[1].strip()]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["home", "s.toml"]


def run_null(tmp_path, *extra, duration=1.5):
    home = alsa_null_home(tmp_path)  # skips without PortAudio
    scene = write_scene(tmp_path / "scene.toml", duration=30.0)
    t0 = time.monotonic()
    r = subprocess.run(sonify("live", "--source", f"scene:{scene}", "--device", "default", "--duration", duration,
                              "--record", tmp_path / "rec.wav", "--stats", tmp_path / "st.json", *extra),
                       env=env_for(HOME=str(home), JACK_NO_START_SERVER="1"), capture_output=True, text=True,
                       timeout=120)
    return r, time.monotonic() - t0


def test_an_unpaced_device_is_refused_in_one_line_and_nothing_is_written(tmp_path):
    r, _ = run_null(tmp_path)
    if r.returncode == 2 and "audio device default" in r.stderr:
        pytest.skip(f"no ALSA null device here: {r.stderr.strip()}")
    assert r.returncode == 2, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("sonify: error: the audio device ") and "is not paced" in lines[0]
    assert "--device" in lines[0] and "sonify render" in lines[0] and "--allow-unpaced" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["home", "scene.toml"]  # no long file, no temporary


def test_with_allow_unpaced_the_recording_is_cut_to_the_wall_clock(tmp_path):
    r, _ = run_null(tmp_path, "--allow-unpaced", duration=2.0)
    if r.returncode == 2 and "audio device default" in r.stderr:
        pytest.skip(f"no ALSA null device here: {r.stderr.strip()}")
    assert r.returncode == 0, r.stderr
    stats = json.loads((tmp_path / "st.json").read_text())
    if stats["audio_s"] < 3 * stats["wall_s"]:
        pytest.skip(f"this null device ran near real time ({stats['audio_s']} s in {stats['wall_s']} s)")
    info = sf.info(str(tmp_path / "rec.wav"))
    assert abs(info.duration - stats["wall_s"]) < 0.5, (info.duration, stats["wall_s"], stats["audio_s"])
    assert any("not paced" in line for line in r.stderr.splitlines())  # still said


def test_no_audio_output_device_is_one_plain_line(tmp_path):
    alsa_null_home(tmp_path)  # skips without PortAudio
    home = tmp_path / "none"
    home.mkdir()
    (home / ".asoundrc").write_text('pcm.!default {\n  type plug\n  slave.pcm "nosuchpcm"\n}\n')
    scene = write_scene(tmp_path / "scene.toml", duration=1.0)
    r = subprocess.run(sonify("live", "--source", f"scene:{scene}", "--duration", 0.5),
                       env=env_for(HOME=str(home), JACK_NO_START_SERVER="1", JACK_DEFAULT_SERVER="sonify-none"),
                       capture_output=True, text=True, timeout=60)
    if r.returncode == 0:
        pytest.skip("this machine has an audio output device besides ALSA's default")
    assert r.returncode == 2 and r.stderr.splitlines() == [
        "sonify: error: no audio output device found: connect earphones or a sound card (or start the sound "
        "server), choose one with --device (see sonify live --list-devices), or render offline with sonify render"]
    assert "-1" not in r.stderr


@pytest.mark.live
def test_record_grids_replays_offline_as_it_sounded_live(tmp_path, jack_server):
    """The grids as perceived, rendered offline: every 0.5 s window within 0.5 dB of the live
    recording (from the first frame, at t[0] of the live WAV; the render's closing fade left out)."""
    scene = wall_scene(tmp_path / "wall.toml")
    r = subprocess.run(sonify("live", "--source", f"scene:{scene}", "--device", "JACK", "--fps", 15,
                              "--record", tmp_path / "live.wav", "--record-grids", tmp_path / "grids.npz"),
                       env=env_for(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    with np.load(tmp_path / "grids.npz", allow_pickle=False) as z:
        t = z["t"]
        assert z["distance"].shape[0] == len(t) >= 50 and np.all(np.diff(t) > 0)
    assert f"wrote {tmp_path / 'grids.npz'} ({len(t)} grids)" in r.stdout
    off = subprocess.run(sonify("render", tmp_path / "grids.npz", "-o", tmp_path / "replay.wav"), env=env_for(),
                         capture_output=True, text=True)
    assert off.returncode == 0, off.stderr
    live, sr = sf.read(str(tmp_path / "live.wav"), dtype="float64")
    replay, _ = sf.read(str(tmp_path / "replay.wav"), dtype="float64")
    live = live[int(round(max(t[0], 0.0) * sr)):]
    w = sr // 2
    n = (len(replay) - int(0.1 * sr)) // w  # windows before the render's closing fade
    checked = 0
    for i in range(n):
        a, b = live[i * w:(i + 1) * w], replay[i * w:(i + 1) * w]
        la, lb = 10 * np.log10(np.mean(a ** 2, axis=0) + 1e-20), 10 * np.log10(np.mean(b ** 2, axis=0) + 1e-20)
        if lb.max() < -80:  # silence (the wall beyond the tonal range): both silent
            assert la.max() < -60, (i, la)
            continue
        checked += 1
        assert np.all(np.abs(la - lb) <= 0.5), (i, la, lb)
    assert checked >= 4


def test_record_grids_is_declared_with_the_other_outputs(tmp_path, run_cli):
    grids = tmp_path / "g.npz"
    code, _, err = run_cli("render", wall_scene(tmp_path / "w.toml", 0.5), "-o", tmp_path / "o.wav")
    assert code == 0, err
    from sonify.grid import save_grids
    from sonify.scene import Scene

    save_grids(grids, [Scene.load(tmp_path / "w.toml").grid(4, 4, t) for t in (0.0, 0.1)])
    before = grids.read_bytes()
    code, _, err = run_cli("live", "--source", f"recording:{grids}", "--record-grids", grids)
    assert code == 2 and err.count("\n") == 1 and "g.npz" in err
    code, _, err = run_cli("live", "--source", f"recording:{grids}", "--record-grids", tmp_path / "g.txt")
    assert code == 2 and "--record-grids must end in .npz" in err
    assert grids.read_bytes() == before
