"""sonify.files: the output layer (clashes, unique temporaries, sets published together or not at
all, cleanup on errors, signals and after a killed process) and the regular-file input checks."""

import errno
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from sonify import files
from sonify.errors import InputError
from sonify.files import Interrupted, OutputError, OutputSet, clean_stale, read_json, regular_file


def names(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir())


def test_output_equal_to_an_input_is_refused_through_symlinks_and_hard_links(tmp_path):
    calib = tmp_path / "street_calib.json"
    calib.write_text("{}")
    os.symlink(calib, tmp_path / "alias.json")
    os.link(calib, tmp_path / "hard.json")
    (tmp_path / "sub").mkdir()
    for out in (calib, tmp_path / "alias.json", tmp_path / "hard.json", tmp_path / "sub" / ".." / "street_calib.json"):
        outs = OutputSet()
        outs.input(calib, "--calib")
        with pytest.raises(OutputError, match="would overwrite the input --calib"):
            outs.output(out, "the sidecar")
    outs = OutputSet()  # the other order: output first, then the input
    outs.output(tmp_path / "alias.json", "the sidecar")
    with pytest.raises(OutputError, match="the sidecar would overwrite the input --calib"):
        outs.input(calib, "--calib")
    assert calib.read_text() == "{}"


def test_outputs_clash_with_each_other_and_folders(tmp_path):
    outs = OutputSet()
    outs.output(tmp_path / "a.json", "the sidecar of a.wav")
    with pytest.raises(OutputError, match="the JSON of --belt a.csv would be the same file as the sidecar"):
        outs.output(tmp_path / "a.json", "the JSON of --belt a.csv")
    with pytest.raises(OutputError, match="is a folder"):
        outs.output(tmp_path, "the output")
    with pytest.raises(OutputError, match="output folder .* does not exist"):
        outs.output(tmp_path / "no" / "x.wav", "the output")
    with pytest.raises(OutputError, match=r"must end in \.wav"):
        outs.output(tmp_path / "x.mp3", "the output", suffix=".wav")



def test_outputs_that_are_one_file_through_a_symlink_or_a_hard_link_clash(tmp_path):
    (tmp_path / "x.wav").write_bytes(b"")
    os.symlink(tmp_path / "x.wav", tmp_path / "alias.wav")
    os.link(tmp_path / "x.wav", tmp_path / "hard.wav")
    for other in ("alias.wav", "hard.wav"):
        outs = OutputSet()
        outs.output(tmp_path / "x.wav", "the stimulus of row 1")
        outs.output(tmp_path / "y.wav", "the stimulus of row 2")
        with pytest.raises(OutputError, match=f"{other}: the stimulus of row 3 would be the same file as the "
                                              "stimulus of row 1"):
            outs.output(tmp_path / other, "the stimulus of row 3")


def test_declaring_n_outputs_resolves_each_path_once(tmp_path, monkeypatch):
    # a stimulus batch into an existing folder declares 7 files a trial up front: comparing every
    # pair took 1.5 minutes for 200 trials here; the set keeps each declared path's key instead
    for i in range(300):
        (tmp_path / f"t{i}.wav").write_bytes(b"")  # existing files: their inodes are compared too
    calls = []
    key = files._key
    monkeypatch.setattr(files, "_key", lambda p: calls.append(p) or key(p))
    outs = OutputSet()
    for i in range(600):
        outs.output(tmp_path / f"t{i}.wav", f"output {i}")
    assert len(calls) == 600 and len(outs.outputs) == 600


def test_temporaries_are_unique_in_the_destination_and_carry_the_pid(tmp_path):
    a, b = OutputSet(), OutputSet()
    pa, pb = a.output(tmp_path / "o.wav", "x"), b.output(tmp_path / "o.wav", "x")
    with a, b:
        ta, tb = a.temp(pa), b.temp(pb)
        assert ta != tb and ta.parent == tb.parent == tmp_path
        assert f".~{os.getpid()}." in ta.name and ta.name.startswith(".o.wav.") and ta.name.endswith(".tmp")
        ta.write_text("a")
        tb.write_text("b")
        a.publish()
        assert (tmp_path / "o.wav").read_text() == "a"
    assert (tmp_path / "o.wav").read_text() == "b" and names(tmp_path) == ["o.wav"]
    assert oct((tmp_path / "o.wav").stat().st_mode & 0o777) == oct(files.new_file_mode())


def test_an_error_publishes_nothing_and_removes_every_temporary(tmp_path):
    (tmp_path / "o.wav").write_text("old")
    outs = OutputSet()
    wav, side = outs.output(tmp_path / "o.wav", "the output"), outs.output(tmp_path / "o.json", "the sidecar")
    with pytest.raises(ValueError), outs:
        outs.write_text(wav, "new")
        raise ValueError("the sidecar could not be made")
    assert names(tmp_path) == ["o.wav"] and (tmp_path / "o.wav").read_text() == "old"
    assert outs.published == [] and side not in outs.published


def test_a_failed_rename_rolls_back_the_renames_already_done(tmp_path, monkeypatch):
    (tmp_path / "o.wav").write_text("old wav")
    (tmp_path / "o.json").write_text("old json")
    outs = OutputSet()
    wav, side = outs.output(tmp_path / "o.wav", "the output"), outs.output(tmp_path / "o.json", "the sidecar")
    real = os.replace

    def replace(src, dst):
        if Path(dst) == side:
            raise OSError(errno.EIO, "Input/output error", str(dst))
        return real(src, dst)

    monkeypatch.setattr(files.os, "replace", replace)
    with pytest.raises(OutputError, match=r"o\.json: cannot publish \(Input/output error\); nothing was replaced"):
        with outs:
            outs.write_text(wav, "new wav")
            outs.write_text(side, "new json")
    monkeypatch.undo()
    assert (tmp_path / "o.wav").read_text() == "old wav" and (tmp_path / "o.json").read_text() == "old json"
    assert names(tmp_path) == ["o.json", "o.wav"]


def _fail_replace_into(monkeypatch, target: Path):
    """os.replace fails with EIO when it would rename a temporary onto ``target``."""
    real = os.replace

    def replace(src, dst):
        if Path(dst) == target and ".tmp" not in Path(dst).name:
            raise OSError(errno.EIO, "Input/output error", str(dst))
        return real(src, dst)

    monkeypatch.setattr(files.os, "replace", replace)


def _refuse_links(monkeypatch):
    def link(*a, **k):
        raise PermissionError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(files.os, "link", link)


def test_without_hard_links_a_failed_rename_still_restores_the_users_file(tmp_path, monkeypatch):
    # link refused (FAT, some network mounts) and the second rename failing: the earlier o.wav must
    # come back as it was (a copy is kept instead of a link), and the message must be true
    (tmp_path / "o.wav").write_bytes(b"old wav \x00\xff")
    outs = OutputSet()
    wav, side = outs.output(tmp_path / "o.wav", "the output"), outs.output(tmp_path / "o.json", "the sidecar")
    _refuse_links(monkeypatch)
    _fail_replace_into(monkeypatch, side)
    with pytest.raises(OutputError, match=r"o\.json: cannot publish \(Input/output error\); nothing was replaced"):
        with outs:
            outs.write_text(wav, "new wav")
            outs.write_text(side, "new json")
    monkeypatch.undo()
    assert (tmp_path / "o.wav").read_bytes() == b"old wav \x00\xff"
    assert names(tmp_path) == ["o.wav"]  # the new o.json never appeared; no temporary or copy left


def test_rollback_removes_an_output_that_had_no_earlier_file_and_only_that(tmp_path, monkeypatch):
    (tmp_path / "o.json").write_text("old json")
    outs = OutputSet()
    wav, side = outs.output(tmp_path / "o.wav", "the output"), outs.output(tmp_path / "o.json", "the sidecar")
    _fail_replace_into(monkeypatch, side)
    with pytest.raises(OutputError, match="nothing was replaced"):
        with outs:
            outs.write_text(wav, "new wav")
            outs.write_text(side, "new json")
    monkeypatch.undo()
    assert names(tmp_path) == ["o.json"] and (tmp_path / "o.json").read_text() == "old json"


def test_an_earlier_file_that_cannot_be_kept_stops_the_publish_before_any_rename(tmp_path, monkeypatch):
    (tmp_path / "o.wav").write_text("old wav")
    (tmp_path / "o.json").write_text("old json")
    outs = OutputSet()
    wav, side = outs.output(tmp_path / "o.wav", "the output"), outs.output(tmp_path / "o.json", "the sidecar")
    _refuse_links(monkeypatch)
    real_open = os.open

    def full_disk_for_copies(path, flags, *a, **k):
        if flags & os.O_EXCL and Path(path).name.startswith(".o.json."):
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real_open(path, flags, *a, **k)

    with pytest.raises(OutputError, match=r"o\.json: cannot publish \(cannot keep the existing file .*No space left on "
                                          r"device\); nothing was replaced"):
        with outs:
            outs.write_text(wav, "new wav")
            outs.write_text(side, "new json")
            monkeypatch.setattr(files.os, "open", full_disk_for_copies)  # the disk fills before publishing
    monkeypatch.undo()
    assert (tmp_path / "o.wav").read_text() == "old wav" and (tmp_path / "o.json").read_text() == "old json"
    assert names(tmp_path) == ["o.json", "o.wav"]


@pytest.mark.parametrize("step", [0, 1, 2])
def test_a_rename_failing_at_any_step_leaves_the_earlier_set_whole(tmp_path, monkeypatch, step):
    finals = [tmp_path / n for n in ("s.wav", "s.json", "s.belt.csv")]
    for f in finals[::2]:  # two of them existed before, one is new
        f.write_text("old " + f.name)
    before = {f.name: f.read_text() for f in finals if f.exists()}
    outs = OutputSet()
    for f in finals:
        outs.output(f, "output " + f.name)
    _fail_replace_into(monkeypatch, finals[step])
    with pytest.raises(OutputError, match=f"{finals[step].name}: cannot publish.*nothing was replaced"):
        with outs:
            for f in finals:
                outs.write_text(f, "new " + f.name)
    monkeypatch.undo()
    assert {f.name: f.read_text() for f in tmp_path.iterdir()} == before


def test_a_symlink_output_is_replaced_not_written_through_and_restored_on_rollback(tmp_path, monkeypatch):
    target = tmp_path / "elsewhere.txt"
    target.write_text("keep me")
    os.symlink(target, tmp_path / "o.wav")
    outs = OutputSet()
    wav, side = outs.output(tmp_path / "o.wav", "the output"), outs.output(tmp_path / "o.json", "the sidecar")
    _refuse_links(monkeypatch)
    _fail_replace_into(monkeypatch, side)
    with pytest.raises(OutputError, match="nothing was replaced"), outs:
        outs.write_text(wav, "new wav")
        outs.write_text(side, "new json")
    monkeypatch.undo()
    assert os.path.islink(tmp_path / "o.wav") and os.readlink(tmp_path / "o.wav") == str(target)
    assert target.read_text() == "keep me" and names(tmp_path) == ["elsewhere.txt", "o.wav"]


def test_disk_full_is_one_line_naming_the_final_path(tmp_path, monkeypatch):
    outs = OutputSet()
    wav = outs.output(tmp_path / "o.wav", "the output")
    with pytest.raises(OutputError) as e, outs:
        raise OSError(errno.ENOSPC, "No space left on device", str(outs.temp(wav)))
    assert str(e.value) == f"{wav}: cannot write (No space left on device); nothing was written"
    assert names(tmp_path) == []


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP, signal.SIGQUIT])
def test_a_signal_while_writing_removes_the_temporaries(tmp_path, sig):
    outs = OutputSet()
    wav = outs.output(tmp_path / "o.wav", "the output")
    before = signal.getsignal(sig)
    with pytest.raises(Interrupted) as e, outs:
        outs.write_text(wav, "half")
        os.kill(os.getpid(), sig)
    assert e.value.signum == sig and names(tmp_path) == []
    assert signal.getsignal(sig) == before  # handlers put back


def test_stale_temporaries_of_dead_processes_are_cleaned_live_ones_kept(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    stale = tmp_path / f".o.wav.~{dead}.abcd1234.tmp"
    alive = tmp_path / f".o.wav.~{os.getppid()}.abcd1234.tmp"
    other = tmp_path / ".notes.tmp"
    for p in (stale, alive, other):
        p.write_text("x")
    assert clean_stale(tmp_path) == [stale]
    assert names(tmp_path) == sorted([alive.name, other.name])
    outs = OutputSet()  # opening a set cleans its folders too
    outs.output(tmp_path / "b.wav", "x")
    stale.write_text("x")
    with outs:
        assert not stale.exists()
        outs.write_text(tmp_path / "b.wav", "b")


def test_regular_file_refuses_fifos_devices_and_folders_without_opening(tmp_path):
    fifo = tmp_path / "in.npz"
    os.mkfifo(fifo)  # an open() for reading would block until a writer came
    with pytest.raises(InputError, match="not a regular file"):
        regular_file(fifo, "grid file")
    with pytest.raises(InputError, match="not a regular file"):
        regular_file("/dev/zero")
    with pytest.raises(InputError, match="is a folder"):
        regular_file(tmp_path)
    with pytest.raises(InputError, match="no such"):
        regular_file(tmp_path / "missing")


def test_read_json_one_line_errors(tmp_path):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(InputError, match="nested too deeply"):
        read_json(deep)
    bad = tmp_path / "bad.json"
    bad.write_bytes(b'{"a": "\xff"}')
    with pytest.raises(InputError, match="not UTF-8"):
        read_json(bad)
    good = tmp_path / "g.json"
    good.write_text(json.dumps({"a": [1]}))
    assert read_json(good) == {"a": [1]}


def test_atomic_paths_still_works_for_single_files(tmp_path):
    with files.atomic_paths(tmp_path / "a.txt", tmp_path / "b.txt") as (ta, tb):
        ta.write_text("a")
        tb.write_text("b")
    assert names(tmp_path) == ["a.txt", "b.txt"]
