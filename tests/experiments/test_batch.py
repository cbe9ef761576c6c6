"""The batch: resuming, re-rendering what changed, identical files with any number of jobs, the
folder lock and a killed run's temporary files, option checks."""

import fcntl
import signal
import sys
import os

import pytest

from sonify.errors import InputError, SonifyError
from sonify.experiments.batch import LOCK_NAME, load_trials, run_batch
from sonify.experiments.prepare import Options

from experiments.stimtools import manifest, table


def test_rerunning_a_finished_batch_renders_nothing(tmp_path):
    trials, _ = load_trials(None, "visual-system-distance", 4)
    opts = Options(out_dir=tmp_path / "o")
    first = run_batch(trials, opts, progress="none")
    assert (first.rendered, first.unchanged) == (4, 0)
    before = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in (tmp_path / "o").iterdir()}
    first_manifest = (tmp_path / "o" / "manifest.csv").read_text()
    again = run_batch(trials, opts, progress="none")
    assert (again.rendered, again.unchanged) == (0, 4)
    after = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in (tmp_path / "o").iterdir() if p.name != "manifest.csv"}
    # every stimulus file untouched (the lock file names the running process, then is emptied again)
    assert set(after) == set(before) - {"manifest.csv"}
    assert all(before[k] == v for k, v in after.items() if k != LOCK_NAME) and after[LOCK_NAME][1] == b""
    # the re-run's manifest is rebuilt from the sidecars and files on disk: the same text as the
    # one written while rendering, the same four trials in table order
    assert (tmp_path / "o" / "manifest.csv").read_text() == first_manifest
    assert [r["trial_id"] for r in manifest(tmp_path / "o")] == [t.trial_id for t in trials] == \
        ["dist-001", "dist-002", "dist-003", "dist-004"]


def test_a_changed_row_or_a_missing_file_renders_again(tmp_path):
    text = "trial_id,preset,azimuth_deg,elevation_deg,distance_m\na,visual-system,2,0,1\nb,visual-system,2,0,2\n"
    opts = Options(out_dir=tmp_path / "o")
    run_batch(table(tmp_path, text), opts, progress="none")
    res = run_batch(table(tmp_path, text.replace(",2,0,2", ",2,0,2.5")), opts, progress="none")
    assert (res.rendered, res.unchanged) == (1, 1)
    (tmp_path / "o" / "a.wav").unlink()
    res = run_batch(table(tmp_path, text.replace(",2,0,2", ",2,0,2.5")), opts, progress="none")
    assert (res.rendered, res.unchanged) == (1, 1)
    res = run_batch(table(tmp_path, text.replace(",2,0,2", ",2,0,2.5")), Options(out_dir=tmp_path / "o", force=True),
                    progress="none")
    assert res.rendered == 2


def test_same_table_gives_byte_identical_files_with_any_number_of_jobs(tmp_path):
    trials, _ = load_trials(None, "visual-system-combined", 6)
    run_batch(trials, Options(out_dir=tmp_path / "a"), progress="none", jobs=1)
    run_batch(trials, Options(out_dir=tmp_path / "b"), progress="none", jobs=2)
    names = sorted(p.name for p in (tmp_path / "a").iterdir() if not p.name.startswith("."))
    assert names == sorted(p.name for p in (tmp_path / "b").iterdir() if not p.name.startswith("."))
    assert len(names) == 15  # 6 WAVs, 6 sidecars, the manifest, methods.json and methods.md
    for n in names:
        assert (tmp_path / "a" / n).read_bytes() == (tmp_path / "b" / n).read_bytes(), n


def test_bad_options():
    with pytest.raises(SonifyError):
        run_batch([], Options(out_dir=None, subtype="PCM_16"), progress="none")
    with pytest.raises(SonifyError):
        run_batch([], Options(out_dir=None), progress="none", jobs=0)


def test_a_killed_runs_temporary_files_are_removed_and_one_batch_writes_a_folder(tmp_path):
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m\na,visual-system,2,0,1\n")
    out = tmp_path / "o"
    out.mkdir()
    import subprocess

    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()  # a process that no longer runs (its pid is dead)
    killed = out / f".a.wav.~{gone.pid}.k3j2h1ab.tmp"          # what a killed sonify left
    killed.write_bytes(b"half a wav")
    live = out / f".a.json.~{os.getppid()}.zz9y8x7w.tmp"       # a running process's (say, a render)
    live.write_bytes(b"being written")
    users = [out / ".someone-else.tmp", out / ".a.wav.k3j2h1.tmp", out / f".a.wav.~{gone.pid}.short.tmp",
             out / f".a.notes.~{gone.pid}.k3j2h1ab.tmp.bak",
             out / f".a.wav.~{gone.pid}.ABCDEFGH.tmp"]  # the user's: not named as sonify names them
    for p in users:
        p.write_bytes(b"not ours")
    run_batch(trials, Options(out_dir=out), progress="none")
    assert not killed.exists()
    assert live.read_bytes() == b"being written" and all(p.read_bytes() == b"not ours" for p in users)
    with open(out / LOCK_NAME, "a+") as f:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(InputError, match="another sonify stimuli run is writing to this folder"):
            run_batch(trials, Options(out_dir=out), progress="none")


def test_moving_rows_renders_nothing_and_the_manifest_follows_the_table(tmp_path):
    a = "a,visual-system,2,0,1\n"
    b = "b,visual-system,2,0,2\n"
    head = "trial_id,preset,azimuth_deg,elevation_deg,distance_m\n"
    opts = Options(out_dir=tmp_path / "o")
    run_batch(table(tmp_path, head + a + b), opts, progress="none")
    res = run_batch(table(tmp_path, head + b + a), opts, progress="none")
    assert res.rendered == 0
    assert [(r["trial_id"], r["row"]) for r in manifest(tmp_path / "o")] == [("b", "1"), ("a", "2")]


def test_a_stale_lock_of_a_dead_process_is_taken_over(tmp_path):
    import io
    import subprocess
    import sys

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()  # its pid now names no process
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m\na,visual-system,2,0,1\n")
    out = tmp_path / "o"
    out.mkdir()
    (out / LOCK_NAME).write_text(f"{dead.pid}\n")
    err = io.StringIO()
    res = run_batch(trials, Options(out_dir=out), progress="none", stream=err)
    assert res.rendered == 1
    assert err.getvalue().splitlines() == [f"{out}: took over the stale lock of process {dead.pid}, which no longer "
                                           "runs (an interrupted batch; its temporary files are removed)"]
    assert (out / LOCK_NAME).read_text() == ""  # released: no process named any more
    err = io.StringIO()
    run_batch(trials, Options(out_dir=out), progress="none", stream=err)
    assert err.getvalue() == ""


def test_a_live_lock_names_its_process(tmp_path):
    import os

    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m\na,visual-system,2,0,1\n")
    out = tmp_path / "o"
    out.mkdir()
    with open(out / LOCK_NAME, "a+") as f:
        f.write(f"{os.getpid()}\n")
        f.flush()
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(InputError, match=f"another sonify stimuli run \\(process {os.getpid()}\\) is writing"):
            run_batch(trials, Options(out_dir=out), progress="none")


def test_rows_removed_from_the_table_have_their_files_listed_or_pruned(tmp_path):
    import io

    head = "trial_id,preset,azimuth_deg,elevation_deg,distance_m\n"
    a, b = "a,visual-system,2,0,1\n", "b,visual-system,2,0,2\n"
    out = tmp_path / "o"
    run_batch(table(tmp_path, head + a + b), Options(out_dir=out, png=True), progress="none")
    err = io.StringIO()
    res = run_batch(table(tmp_path, head + a), Options(out_dir=out, png=True), progress="none", stream=err)
    want = "warning: trial b is no longer in the table; its files are left: b.wav, b.json, b.png (--prune removes them)"
    assert err.getvalue().splitlines() == [want] and res.warnings == [want]
    assert (out / "b.wav").exists() and [r["trial_id"] for r in manifest(out)] == ["a"]
    err = io.StringIO()
    run_batch(table(tmp_path, head + a), Options(out_dir=out, png=True, prune=True, yes=True), progress="none", stream=err)
    assert err.getvalue().splitlines() == ["removed trial b, no longer in the table: b.wav, b.json, b.png"]
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["a.json", "a.png", "a.wav", "manifest.csv",
                                                                                 "methods.json", "methods.md"]


def _orphan_sidecar(out, stem, outputs, files=None):
    """A stimulus sidecar (as a batch would have written one) for a trial not in the table."""
    import json

    side = {"trial": {"trial_id": stem}, "spec_sha256": "0" * 64, "outputs": outputs}
    if files is not None:
        side["files"] = files
    (out / f"{stem}.json").write_text(json.dumps(side))


def test_prune_removes_nothing_a_crafted_sidecar_names_outside_its_own_files(tmp_path):
    import io

    head = "trial_id,preset,azimuth_deg,elevation_deg,distance_m\n"
    out = tmp_path / "o"
    trial_table = table(tmp_path, head + "a,visual-system,2,0,1\n")
    run_batch(trial_table, Options(out_dir=out), progress="none")
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    csv_path = tmp_path / "trials.csv"
    csv_path.write_text(head)
    (out / "zz.notes.txt").write_text("the user's own notes")  # named like the trial, but not recorded
    os.symlink(victim, out / "zz.png")  # a symlink inside the folder, pointing out of it
    _orphan_sidecar(out, "zz", {"a": "../victim.txt", "b": str(csv_path), "c": "zz.notes.txt", "d": "zz.png",
                                "e": "a.wav", "f": ".", "g": ""})
    err = io.StringIO()
    res = run_batch(trial_table, Options(out_dir=out, prune=True, yes=True), progress="none", stream=err)
    assert victim.read_text() == "precious" and csv_path.read_text() == head
    assert (out / "zz.notes.txt").read_text() == "the user's own notes" and os.path.islink(out / "zz.png")
    assert (out / "a.wav").is_file()  # another trial's file is not this orphan's to remove
    assert not (out / "zz.json").exists()  # its own sidecar goes
    lines = err.getvalue().splitlines()
    assert lines[0] == "removed trial zz, no longer in the table: zz.json" and res.warnings == lines
    assert "left alone" in lines[1] and "'../victim.txt'" in lines[1] and repr(str(csv_path)) in lines[1]


def test_prune_removes_a_recorded_file_only_while_it_is_as_the_batch_wrote_it(tmp_path):
    head = "trial_id,preset,azimuth_deg,elevation_deg,distance_m\n"
    out = tmp_path / "o"
    run_batch(table(tmp_path, head + "a,visual-system,2,0,1\nb,visual-system,2,0,2\n"), Options(out_dir=out, png=True),
              progress="none")
    (out / "b.png").write_bytes(b"edited by the user")
    res = run_batch(table(tmp_path, head + "a,visual-system,2,0,1\n"), Options(out_dir=out, png=True, prune=True, yes=True),
                    progress="none")
    assert not (out / "b.wav").exists() and (out / "b.png").read_bytes() == b"edited by the user"
    assert res.warnings[0] == "removed trial b, no longer in the table: b.wav, b.json"
    assert "'b.png'" in res.warnings[1]


@pytest.mark.parametrize("kind", ["symlink", "hardlink"])
def test_the_lock_is_never_written_through_a_link(tmp_path, kind):
    trials, _ = load_trials(None, "visual-system-distance", 1)
    out = tmp_path / "o"
    out.mkdir()
    target = tmp_path / "trials.csv"
    target.write_text("trial_id,preset\nx,visual-system\n")
    (os.symlink if kind == "symlink" else os.link)(target, out / LOCK_NAME)
    with pytest.raises(InputError, match=f"{LOCK_NAME}: (is a symbolic link|has another name).*remove it"):
        run_batch(trials, Options(out_dir=out), progress="none")
    assert target.read_text() == "trial_id,preset\nx,visual-system\n"
    assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]  # nothing rendered


def test_a_condition_beyond_the_presets_range_is_an_error_not_silence(tmp_path):
    """visual-system sounds to 5 m: a 1-6 m design loses its 6 m condition to silence; the batch
    names that row instead of writing a silent file, unless the table asks for silence."""
    head = "trial_id,preset,azimuth_deg,elevation_deg,distance_m\n"
    rows = "".join(f"d{d},visual-system,0,0,{d}\n" for d in (1, 3, 6))
    res = run_batch(table(tmp_path, head + rows), Options(out_dir=tmp_path / "o"), progress="none")
    assert res.rendered == 2 and len(res.failures) == 1
    assert "row 3 (trial d6)" in res.failures[0] and "digital silence" in res.failures[0]
    assert not (tmp_path / "o" / "d6.wav").exists()
    head2 = head.rstrip("\n") + ",expect_silence\n"
    rows2 = "".join(f"d{d},visual-system,0,0,{d},{'true' if d == 6 else 'false'}\n" for d in (1, 3, 6))
    res = run_batch(table(tmp_path, head2 + rows2, name="t2.csv"), Options(out_dir=tmp_path / "o2"), progress="none")
    assert not res.failures and (tmp_path / "o2" / "d6.wav").exists()


def test_an_edited_preset_file_is_read_again_in_the_same_process(tmp_path):
    import os

    from sonify.presets import path as preset_path

    pre = tmp_path / "mine.toml"
    text = preset_path("visual-system").read_text().replace('name = "visual-system"', 'name = "mine"', 1)
    pre.write_text(text)
    head = "trial_id,preset,azimuth_deg,elevation_deg,distance_m\n"
    rows = f"a,{pre},0,0,4\n"
    first = run_batch(table(tmp_path, head + rows), Options(out_dir=tmp_path / "o1"), progress="none")
    assert not first.failures
    pre.write_text(text.replace("max_distance_m = 5.0", "max_distance_m = 3.0"))
    st = os.stat(pre)
    os.utime(pre, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))   # a new modification time, surely
    again = run_batch(table(tmp_path, head + rows), Options(out_dir=tmp_path / "o2"), progress="none")
    assert again.failures and "digital silence" in again.failures[0]   # 4 m is now beyond its 3 m range


def _pdeathsig() -> int:
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    out = ctypes.c_int(0)
    libc.prctl(2, ctypes.byref(out), 0, 0, 0)              # PR_GET_PDEATHSIG
    return out.value


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl is Linux's")
def test_workers_ask_to_die_with_their_parent():
    """A killed batch must not leave workers holding its lock: each worker sets PR_SET_PDEATHSIG."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from sonify.experiments.batch import die_with_parent

    with ProcessPoolExecutor(1, mp_context=mp.get_context("fork"), initializer=die_with_parent) as pool:
        assert pool.submit(_pdeathsig).result() == signal.SIGKILL
    with ProcessPoolExecutor(1, mp_context=mp.get_context("fork")) as pool:
        assert pool.submit(_pdeathsig).result() == 0       # (without it: none)


def test_the_pool_gives_out_every_group_once_in_balanced_contiguous_chunks():
    from sonify.experiments.pool import CHUNK_MAX, chunks

    for n, workers in ((1, 2), (7, 2), (200, 2), (201, 3), (5, 8)):
        cs = chunks(n, workers)
        assert [g for c in cs for g in c] == list(range(n))
        sizes = {len(c) for c in cs[:-1]}
        assert len(sizes) <= 1 and max(map(len, cs)) <= CHUNK_MAX and len(cs[-1]) >= 1
        assert len(cs) >= min(n, 2 * workers)  # enough chunks for each worker to take the next when free
