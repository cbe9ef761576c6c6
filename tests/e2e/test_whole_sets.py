"""Whole sets on a full disk, only our own temporaries removed, and --prune confirmed by its count
(issue 25, items 1 and 6; docs/reliability.md): each stimulus trial's files are published as one
set, so a disk that fills mid-batch leaves each trial whole or absent and the message says what
is there; a batch never removes a temporary of a live process or one not named as sonify names
them; ``live --record`` on a full disk ends in one line naming the file."""

import errno
import json
import os
import pty
import subprocess
import sys
from pathlib import Path

import pytest

from sonify.experiments.manifest import _files_match

ROOT = Path(__file__).resolve().parents[2]
HEAD = "trial_id,preset,azimuth_deg,elevation_deg,distance_m,duration_s\n"


def belt_table(d: Path, n: int) -> Path:
    t = d / "t.csv"
    t.write_text(HEAD + "".join(f"t{i},varde-belt,0,0,{2 + 0.1 * i:.1f},0.5\n" for i in range(n)))
    return t


def test_a_disk_filling_mid_batch_leaves_each_trial_whole_or_absent(tmp_path, run_cli, monkeypatch):
    """ENOSPC injected into the third trial's stimulus WAV after part of it was written (the
    belt CSV, belt WAV and JSON of that trial come later in the set, the earlier trials are done)."""
    import sonify.experiments.rendering as rendering

    real, calls = rendering.write_wav_file, []

    def filling(path, audio, sr, subtype):
        calls.append(path)
        if len(calls) >= 3:  # the disk is full from the third trial on
            Path(path).write_bytes(b"RIFF" + bytes(1000))
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        real(path, audio, sr, subtype)

    monkeypatch.setattr(rendering, "write_wav_file", filling)
    out = tmp_path / "out"
    code, stdout, err = run_cli("stimuli", belt_table(tmp_path, 5), "-o", out, "--progress", "none")
    assert code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith("sonify: error: 3 of 5 trials failed, nothing of them written (the other trials and the "
                          f"manifest are in {out}); first: {out / 't2.wav'}: cannot write (No space left on device)")
    names = sorted(os.listdir(out))
    for i in range(5):
        mine = [n for n in names if n.startswith(f"t{i}.")]
        if i < 2:  # whole: every file, each as its sidecar recorded it
            assert mine == [f"t{i}.{s}" for s in ("belt.csv", "belt.json", "belt.wav", "json", "wav")]
            side = json.loads((out / f"t{i}.json").read_text())
            assert set(side["files"]) == {f"t{i}.wav", f"t{i}.belt.csv", f"t{i}.belt.wav", f"t{i}.belt.json"}
            assert _files_match(out, side["files"])
        else:  # absent: not even the belt CSV
            assert mine == []
    assert not [n for n in names if n.endswith(".tmp")]
    manifest = (out / "manifest.csv").read_text().splitlines()
    assert [row.split(",")[0] for row in manifest[1:]] == ["t0", "t1"]


def test_a_batch_leaves_a_concurrent_renders_temporary_and_the_users_files(tmp_path, run_cli):
    """A render writing into the batch's folder (a live process: this test's parent stands in) and a
    user's file named like a temporary: the batch's stale cleanup removes neither."""
    out = tmp_path / "out"
    out.mkdir()
    render_tmp = out / f".t0.wav.~{os.getppid()}.abcd1234.tmp"
    user = out / ".t0.notes.tmp"
    for p in (render_tmp, user):
        p.write_bytes(b"not the batch's")
    code, _, err = run_cli("stimuli", belt_table(tmp_path, 1), "-o", out, "--progress", "none")
    assert code == 0, err
    assert render_tmp.read_bytes() == user.read_bytes() == b"not the batch's"


def two_then_one(tmp_path, run_cli) -> tuple[Path, Path]:
    out = tmp_path / "out"
    assert run_cli("stimuli", belt_table(tmp_path, 2), "-o", out, "--progress", "none")[0] == 0
    t = tmp_path / "one.csv"
    t.write_text(HEAD + belt_table(tmp_path, 2).read_text().splitlines()[1] + "\n")
    return t, out


ORPHAN = ["t1.wav", "t1.json", "t1.belt.csv", "t1.belt.wav", "t1.belt.json"]


def test_prune_without_a_terminal_lists_the_files_and_needs_yes(tmp_path, run_cli):
    table, out = two_then_one(tmp_path, run_cli)
    before = {n: (out / n).read_bytes() for n in os.listdir(out)}
    code, stdout, err = run_cli("stimuli", table, "-o", out, "--progress", "none", "--prune")
    assert code == 2 and len(err.splitlines()) == 1, err
    assert err == (f"sonify: error: {out}: --prune would remove the 5 files of 1 trial no longer in the table "
                   "(listed above); add --yes to remove them (nothing was removed or rendered)\n")
    assert sorted(stdout.splitlines()) == sorted(f"would remove {out / n}" for n in ORPHAN)
    assert {n: (out / n).read_bytes() for n in os.listdir(out)} == before  # the manifest too
    code, stdout, err = run_cli("stimuli", table, "-o", out, "--progress", "none", "--prune", "--yes")
    assert code == 0, err
    assert err.splitlines() == [f"removed trial t1, no longer in the table: {', '.join(ORPHAN)}"]
    assert not any((out / n).exists() for n in ORPHAN) and (out / "t0.wav").is_file()


def test_yes_without_prune_is_refused(tmp_path, run_cli):
    code, _, err = run_cli("stimuli", belt_table(tmp_path, 1), "-o", tmp_path / "out", "--yes")
    assert code == 2 and err == "sonify: error: --yes confirms --prune: give both, or neither\n"


def _prune_at_a_terminal(table: Path, out: Path, answer: bytes):
    """``sonify stimuli --prune`` with its stdin and stderr on a pseudo-terminal; ``answer`` typed
    once the prompt is shown. Returns (exit status, what the terminal showed)."""
    master, slave = pty.openpty()
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "sonify", "stimuli", str(table), "-o", str(out), "--prune",
                             "--progress", "none"], stdin=slave, stderr=slave, stdout=subprocess.DEVNULL, env=env)
    os.close(slave)
    shown = b""
    try:
        while b"to stop: " not in shown:
            chunk = os.read(master, 4096)
            if not chunk:
                break
            shown += chunk
        os.write(master, answer)
        while True:
            try:
                chunk = os.read(master, 4096)
            except OSError:  # EIO: the child closed the terminal
                break
            if not chunk:
                break
            shown += chunk
    finally:
        code = proc.wait(timeout=120)
        os.close(master)
    return code, shown.decode(errors="replace")


def test_prune_at_a_terminal_asks_for_the_count(tmp_path, run_cli):
    table, out = two_then_one(tmp_path, run_cli)
    code, shown = _prune_at_a_terminal(table, out, b"yes\n")  # not the count: nothing removed
    assert code == 2 and "--prune would remove 5 files of 1 trial no longer in the table" in shown, shown
    assert "--prune not confirmed ('yes' is not 5); nothing was removed or rendered" in shown
    assert all((out / n).exists() for n in ORPHAN)
    code, shown = _prune_at_a_terminal(table, out, b"5\n")
    assert code == 0, shown
    assert "removed trial t1" in shown and not any((out / n).exists() for n in ORPHAN)


def _tmpfs(path: Path, size: str) -> bool:
    path.mkdir()
    if os.geteuid() != 0:
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True).returncode == 0


def test_live_record_on_a_full_disk_is_one_line_naming_the_file(tmp_path):
    from livetools import alsa_null_home, write_scene

    home = alsa_null_home(tmp_path)  # skips without PortAudio
    scene = write_scene(tmp_path / "scene.toml", duration=12.0)  # 12 s float stereo: 4.6 MB
    full = tmp_path / "full"
    env = dict(os.environ, HOME=str(home), JACK_NO_START_SERVER="1",
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    argv = [sys.executable, "-m", "sonify", "live", "--source", f"scene:{scene}", "--device", "default", "--allow-unpaced",
            "--record", str(full / "rec.wav"), "--stats", str(tmp_path / "st.json")]
    if _tmpfs(full, "1m"):
        try:
            r = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=120)
            left = os.listdir(full)
        finally:
            subprocess.run(["umount", str(full)])
    else:  # pragma: no cover - mount refused: libsndfile's own word for a full disk, injected
        argv[1:3] = ["-c", "import sys, soundfile\n"
                           "def full(*a, **k): raise soundfile.LibsndfileError(2, 'System error.')\n"
                           "soundfile.SoundFile.write = full\n"
                           "from sonify.cli.main import main; sys.exit(main(sys.argv[1:]))"]
        r = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=120)
        left = os.listdir(full)
    errors = [line for line in r.stderr.splitlines() if not line.startswith("sonify: warning: ")]  # (unpaced)
    if r.returncode == 2 and "audio device" in "".join(errors):
        pytest.skip(f"no ALSA null device here: {r.stderr.strip()}")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert errors == [f"sonify: error: {full / 'rec.wav'}: cannot write (No space left on device); nothing was written"]
    assert left == []  # no partial recording, no temporary
    assert json.loads((tmp_path / "st.json").read_text())["frames"]  # the stats are still written
