"""Every file sonify writes, and every regular file it reads, goes through this module.

The promise (docs/reliability.md): a command declares *all* its outputs before doing any work;
the set is checked against the inputs and against itself (paths resolved, symlinks followed, hard
links compared by inode) so nothing the user gave as an input is ever replaced; each output is
written under a unique temporary name in its own folder; at the end the whole set is renamed into
place together (or, on any error or signal, nothing is, and the temporaries are removed).

How a command (or a writer inside it, e.g. the streaming renderer) uses it::

    outs = OutputSet()
    outs.input(args.calib, "--calib")                  # every file or folder the command reads
    wav = outs.output(args.out, "the output", suffix=".wav")
    side = outs.output(sidecar_path(wav), "the sidecar of " + str(wav))
    with outs:                                         # stale temporaries cleaned, temps created,
        write_wav_to(outs.temp(wav), ...)              #   SIGTERM/INT/HUP/QUIT -> Interrupted
        outs.write_json(side, sidecar)                 # write into the temporaries, any way you like
    # leaving the block normally publishes every declared output at once (outs.published lists
    # them, for the "wrote ..." lines); an exception (or a signal) removes every temporary instead.

Guarantees and their mechanisms:

- **Clashes** (:meth:`OutputSet.output`, :meth:`OutputSet.input`): an output equal to an input or
  to another output (``Path.resolve``, then ``os.path.samefile`` for hard links), an output that
  is an existing folder, or an output whose folder is missing: one-line :class:`OutputError`
  before any work. Declare inputs and outputs in any order; each new one is checked against all.
- **Unique temporaries** (:meth:`OutputSet.temp`): ``tempfile.mkstemp`` in the destination
  folder (same file system, so the final rename is atomic), named ``.NAME.~PID.XXXXXXXX.tmp``;
  two processes writing the same ``-o`` never share a temporary.
- **One set, published together** (:meth:`OutputSet.publish`): the destination folders are locked
  (``flock`` on the folders themselves: no lock files left around) so two concurrent publishes of
  the same outputs never interleave; signals are held off during the renames; if a rename fails
  the outputs already renamed are rolled back to their previous contents (each earlier file is
  kept, as a hard link or where links are refused as a copy, before the first rename; if one
  cannot be kept nothing is renamed) and the outputs that had no earlier file are removed.
- **Temporaries removed** on any exception, on SIGTERM/SIGINT/SIGHUP/SIGQUIT (turned into
  :class:`Interrupted`, a ``KeyboardInterrupt``, so the stack unwinds through the ``with``; a
  handler someone installed before, e.g. live's SIGTERM-as-Ctrl-C, is called instead), and, when a
  process was killed outright (SIGKILL, power loss), on the next run: entering an OutputSet
  removes ``.*.~PID.*.tmp`` files in its folders whose PID is no longer alive
  (``os.kill(pid, 0)``), see :func:`clean_stale`.
- **Errors while writing** (a full disk, a read-only folder, libsndfile's "System error.") come
  out as one :class:`OutputError` line naming the final path, never the temporary.

Reading: :func:`regular_file` refuses (one line) what is missing, a folder where a file is
expected, or a FIFO/device (which would block ``open`` forever), using ``os.stat`` before any
``open``. :func:`read_json` reads a JSON input with those checks and turns malformed, non-UTF-8
or too-deeply-nested text into an :class:`sonify.errors.InputError`.

A leaf: imports only :mod:`sonify.errors` and the standard library.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import signal
import tempfile
import threading
from pathlib import Path
from typing import Any, Iterator

from sonify.errors import InputError, SonifyError  # noqa: F401 (InputError: OutputError's base)
from sonify.outnames import (OutputError, check_name, clean_stale, pid_alive,  # noqa: F401 (re-exported)
                             temp_prefix)
from sonify.reading import (folder_files, open_regular, read_bytes, read_image_bytes, read_json, read_text,  # noqa: F401
                            read_toml, regular_file, sha256_file)  # (re-exported)


class Interrupted(KeyboardInterrupt):
    """SIGTERM/SIGINT/SIGHUP/SIGQUIT arrived (``signum`` says which): while outputs were being
    written, or anywhere in a command (:mod:`sonify.interrupts`)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


#: Signals that remove the temporaries of an open OutputSet (then end the command).
CLEANUP_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGINT", "SIGHUP", "SIGQUIT") if hasattr(signal, n))

def _key(path: Path) -> Path:
    """The path compared for clashes: absolute, symlinks followed (also for missing files); a
    symlink loop is a one-line error (Python 3.11 raises RuntimeError for it, later ones ELOOP)."""
    try:
        return Path(os.path.abspath(path)).resolve()
    except (RuntimeError, OSError) as e:
        if isinstance(e, OSError) and e.errno != errno.ELOOP:
            raise
        raise OutputError(f"{path}: a symlink loop (its links lead back to themselves)") from None


def _inode(path: Path) -> tuple[int, int] | None:
    """(device, inode) of the file ``path`` names (symlinks followed), None if there is none:
    what os.path.samefile compares (hard links, bind mounts)."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino


def _same(a: Path, b: Path) -> bool:
    if _key(a) == _key(b):
        return True
    with contextlib.suppress(OSError):
        return os.path.samefile(a, b)  # hard links, bind mounts
    return False


class OutputSet:
    """The files one command writes, declared up front, published together (see the module text).

    ``output()`` / ``input()`` declare and check; ``with outs:`` opens (cleans stale temporaries,
    creates one temporary per output, turns the cleanup signals into :class:`Interrupted`);
    ``temp(path)`` is where to write each output; a normal exit from the block publishes
    (:meth:`publish` may also be called inside it, e.g. before printing); an exception removes
    every temporary and is re-raised (an ``OSError``/libsndfile error as :class:`OutputError`).
    """

    def __init__(self) -> None:
        self.outputs: dict[Path, str] = {}  # final path -> role ("the output", "--png", ...)
        self.inputs: list[tuple[Path, str]] = []
        self._folders: list[tuple[Path, str, dict[tuple[int, int], Path]]] = []  # folder inputs' files
        self._temps: dict[Path, Path] = {}
        self._dropped: set[Path] = set()
        self._last: Path | None = None
        self._open = False
        # the outputs indexed as _same compares them (resolved path; existing file's device and
        # inode), so declaring n outputs costs n look-ups, not n^2 / 2 path resolutions
        self._by_key: dict[Path, Path] = {}
        self._by_inode: dict[tuple[int, int], Path] = {}
        self.published: list[Path] = []

    # --- declaring ------------------------------------------------------------------------------
    def input(self, path: str | os.PathLike | None, role: str) -> Path | None:
        """Declare something the command reads (a file or a folder; None is skipped): no output
        may be it (a folder input may still receive new files)."""
        if path is None:
            return None
        p = Path(path)
        for out, orole in self.outputs.items():
            self._check_pair(out, orole, p, role)
        self.inputs.append((p, role))
        if p.is_dir():  # a folder of frames: every file in it (at any depth) is read, so is an input
            files = folder_files(p)
            self._folders.append((p, role, files))
            for out, orole in self.outputs.items():
                self._check_folder(out, orole, p, role, files)
        return p

    def output(self, path: str | os.PathLike, role: str, *, suffix: str | None = None) -> Path:
        """Declare an output; ``suffix`` (any case) is required when given. Raises OutputError at
        once for a wrong suffix, a missing folder, an existing folder in its place, or a clash."""
        if self._open:
            raise RuntimeError("OutputSet.output() after the set was opened: declare every output up front")
        p = Path(path)
        check_name(p, role)
        if suffix is not None and p.suffix.lower() != suffix:
            raise OutputError(f"{p}: {role} must end in {suffix}")
        if not p.parent.is_dir():
            raise OutputError(f"{p}: output folder {p.parent} does not exist")
        if p.is_dir():
            raise OutputError(f"{p}: {role} is a folder, not a file")
        key, inode = _key(p), _inode(p)
        other = self._by_key.get(key) or (self._by_inode.get(inode) if inode else None)
        if other is not None:
            raise OutputError(f"{p}: {role} would be the same file as {self.outputs[other]} ({other})")
        for inp, irole in self.inputs:
            self._check_pair(p, role, inp, irole)
        for folder, irole, files in self._folders:
            self._check_folder(p, role, folder, irole, files)
        self.outputs[p] = role
        self._by_key.setdefault(key, p)
        if inode:
            self._by_inode.setdefault(inode, p)
        return p

    @staticmethod
    def _check_pair(out: Path, orole: str, inp: Path, irole: str) -> None:
        if _same(out, inp):
            raise OutputError(f"{out}: {orole} would overwrite the input {irole} ({inp})")

    @staticmethod
    def _check_folder(out: Path, orole: str, folder: Path, irole: str, files: dict[tuple[int, int], Path]) -> None:
        """An output that is (by inode: names, symlinks and hard links alike) a file the folder
        input holds; a new name in the folder is allowed."""
        try:
            st = os.stat(out)
        except OSError:
            return
        hit = files.get((st.st_dev, st.st_ino))
        if hit is not None:
            raise OutputError(f"{out}: {orole} would overwrite {hit}, a file of the input {irole} ({folder}); "
                              "choose a name outside its files")

    def discard(self, path: str | os.PathLike) -> None:
        """An output that turned out not to be needed (e.g. no picture for an empty render): it
        is neither published nor left behind."""
        p = Path(path)
        if p not in self.outputs:
            raise KeyError(f"{p} is not an output of this set")
        self._dropped.add(p)
        tmp = self._temps.pop(p, None)
        if tmp is not None:
            tmp.unlink(missing_ok=True)

    # --- writing --------------------------------------------------------------------------------
    def __enter__(self) -> "OutputSet":
        _push_signals()
        self._open = True
        try:
            for folder in {p.parent for p in self.outputs}:
                clean_stale(folder)
            for p in self.outputs:
                self.temp(p)
        except BaseException as e:
            self._remove_temps()
            self._open = False
            _pop_signals()
            if _is_env_error(e) and not isinstance(e, SonifyError):
                raise self._as_output_error(e) from None
            raise
        return self

    def temp(self, path: str | os.PathLike) -> Path:
        """The temporary to write output ``path`` into (made on first request; 0600 until published)."""
        p = Path(path)
        if p not in self.outputs or p in self._dropped:
            raise KeyError(f"{p} is not an output of this set")
        if p not in self._temps:
            if not self._open:
                raise RuntimeError("OutputSet.temp() outside `with outs:`")
            try:
                fd, name = tempfile.mkstemp(prefix=temp_prefix(p.name), suffix=".tmp", dir=p.parent)
            except OSError as e:
                raise OutputError(f"{p}: cannot write in {p.parent} ({e.strerror or e})") from None
            os.close(fd)
            self._temps[p] = Path(name)
        self._last = p
        return self._temps[p]

    def write_text(self, path: str | os.PathLike, text: str) -> None:
        """UTF-8 text (lone surrogates from undecodable file names are escaped, not fatal)."""
        self.temp(path).write_bytes(text.encode("utf-8", "backslashreplace"))

    def write_json(self, path: str | os.PathLike, data: Any, *, indent: int = 2, default=None) -> None:
        """Indented JSON, keys in insertion order, no NaN/Infinity (they are not JSON)."""
        self.write_text(path, json.dumps(data, indent=indent, allow_nan=False, default=default) + "\n")

    def publish(self) -> list[Path]:
        """Rename every temporary into place, together (see the module text); returns the finals."""
        if self.published:
            return self.published
        finals = [p for p in self.outputs if p not in self._dropped]
        missing = [p for p in finals if p not in self._temps]
        if missing:
            raise RuntimeError(f"publish: {missing[0]} was never written")
        mode = new_file_mode()
        with _signals_held(), _locked({p.parent for p in finals}):
            # Every earlier file is kept (hard link, else a copy) *before* anything is renamed, so a
            # rollback can always restore it; if one cannot be kept, nothing is renamed at all.
            backups: dict[Path, Path] = {}
            try:
                for p in finals:
                    if os.path.lexists(p):
                        backups[p] = _backup(p)
            except OSError as e:
                for b in backups.values():
                    with contextlib.suppress(OSError):
                        b.unlink()
                self._remove_temps()
                raise OutputError(f"{p}: cannot publish (cannot keep the existing file to roll back to: "
                                  f"{e.strerror or e}); nothing was replaced") from None
            done: list[Path] = []
            try:
                for p in finals:
                    tmp = self._temps[p]
                    os.chmod(tmp, mode)  # mkstemp makes 0600 files; give them the usual permissions
                    os.replace(tmp, p)
                    done.append(p)
            except OSError as e:
                failed, lost = p, []
                for q in reversed(done):  # roll back: the set appears whole or not at all
                    try:
                        if q in backups:
                            os.replace(backups.pop(q), q)  # the user's earlier file, as it was
                        else:
                            os.unlink(q)  # ours alone: there was no file here before this publish
                    except OSError:
                        lost.append(q)
                self._remove_temps()
                if lost:
                    raise OutputError(f"{failed}: cannot publish ({e.strerror or e}); could not restore "
                                      f"{', '.join(map(str, lost))}") from None
                raise OutputError(f"{failed}: cannot publish ({e.strerror or e}); nothing was replaced") from None
            finally:
                for b in backups.values():
                    with contextlib.suppress(OSError):
                        b.unlink()
        self._temps.clear()
        self.published = finals
        return finals

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc is None:
                self.publish()
                return
            err = self._as_output_error(exc) if _is_env_error(exc) and not isinstance(exc, SonifyError) else None
            self._remove_temps()  # (after: the free space it would release tells a full disk apart)
            if err is not None:
                raise err from None
        except BaseException:
            self._remove_temps()
            raise
        finally:
            self._open = False
            _pop_signals()

    def _remove_temps(self) -> None:
        with _signals_held():
            for tmp in self._temps.values():
                with contextlib.suppress(OSError):
                    tmp.unlink()
            self._temps.clear()

    def _as_output_error(self, e: BaseException) -> OutputError:
        """An OSError/libsndfile error while writing, as one line naming the final output."""
        final = self._last
        name = getattr(e, "filename", None)
        for p, tmp in list(self._temps.items()):
            if name is not None and os.fspath(name) == str(tmp):
                final = p
        if final is None and self.outputs:
            final = next(iter(self.outputs))
        return write_error(final, e)


def write_error(final: Path | None, e: BaseException) -> OutputError:
    """An OSError/MemoryError/libsndfile error met while writing ``final``, as one line naming
    it: libsndfile says "System error." for a full disk, so little free space says so instead."""
    if isinstance(e, OSError):
        reason = e.strerror or str(e)
    elif isinstance(e, MemoryError):
        reason = "out of memory"
    else:
        reason = str(e).strip() or type(e).__name__
        with contextlib.suppress(OSError, TypeError):
            if final is not None and _free_bytes(Path(final).parent) < 65536:
                reason = "No space left on device"
    return OutputError(f"{final}: cannot write ({reason}); nothing was written")


@contextlib.contextmanager
def atomic_paths(*paths: str | os.PathLike) -> Iterator[list[Path]]:
    """Temporaries for ``paths``, all renamed into place together if the block succeeds, removed
    otherwise (a one-shot :class:`OutputSet` without inputs; prefer declaring an OutputSet)."""
    outs = OutputSet()
    finals = [outs.output(p, "the output") for p in paths]
    with outs:
        yield [outs.temp(p) for p in finals]


def _is_env_error(e: BaseException) -> bool:
    return isinstance(e, (OSError, MemoryError)) or type(e).__name__ == "LibsndfileError"


def new_file_mode() -> int:
    """The permissions an ordinary new file gets under the current umask (0o666 & ~umask)."""
    old = os.umask(0o022)
    os.umask(old)
    return 0o666 & ~old


def write_json(path: str | os.PathLike, data: Any) -> None:
    """Write JSON atomically (indented, UTF-8, keys in insertion order)."""
    with atomic_paths(path) as (tmp,):
        tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")


def sidecar_path(wav_path: str | os.PathLike) -> Path:
    """``OUT.wav`` -> ``OUT.json``."""
    return Path(wav_path).with_suffix(".json")


# --- internals: signals, locks, backups --------------------------------------------------------
_depth = 0
_saved: dict[int, Any] = {}


def _on_signal(signum, frame):
    old = _saved.get(signum)
    if callable(old) and old not in (_on_signal, signal.default_int_handler):
        return old(signum, frame)  # e.g. live's SIGTERM-as-Ctrl-C: it writes its files itself
    if old == signal.SIG_IGN:
        return None
    raise Interrupted(signum)


def _push_signals() -> None:
    global _depth
    if threading.current_thread() is not threading.main_thread():
        return
    if _depth == 0:
        for s in CLEANUP_SIGNALS:
            _saved[s] = signal.signal(s, _on_signal)
    _depth += 1


def _pop_signals() -> None:
    global _depth
    if threading.current_thread() is not threading.main_thread() or _depth == 0:
        return
    _depth -= 1
    if _depth == 0:
        for s, old in _saved.items():
            signal.signal(s, old if old is not None else signal.SIG_DFL)
        _saved.clear()


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Hold the cleanup signals (delivered right after) so renames or removals are not cut short."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, CLEANUP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextlib.contextmanager
def _locked(folders: set[Path]) -> Iterator[None]:
    """An exclusive flock on each folder (sorted, so two sets never deadlock)."""
    import fcntl

    fds = []
    try:
        for folder in sorted({_key(f) for f in folders}):
            fd = os.open(folder, os.O_RDONLY)
            fds.append(fd)
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        for fd in fds:
            os.close(fd)  # closing releases the lock


def _backup(final: Path) -> Path:
    """A second name for the existing ``final`` in its folder, to roll back to: a hard link, or,
    where the file system refuses links (EPERM on FAT, some FUSE/network mounts), a copy made
    under an exclusive new name (a symlink is copied as a symlink, never followed). Raises OSError
    when neither can be made (e.g. a full disk): the caller then replaces nothing."""
    for _ in range(100):
        name = final.parent / f".{final.name[:60]}.~{os.getpid()}.{os.urandom(6).hex()[:8]}.tmp"
        try:
            os.link(final, name, follow_symlinks=False)
            return name
        except FileExistsError:
            continue
        except OSError:
            break  # no hard links here: keep a copy instead
    else:
        raise OSError(errno.EEXIST, "no free temporary name")
    while True:
        name = final.parent / f".{final.name[:60]}.~{os.getpid()}.{os.urandom(6).hex()[:8]}.tmp"
        if os.path.islink(final):
            try:
                os.symlink(os.readlink(final), name)
            except FileExistsError:
                continue
            return name
        flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
        try:
            fd = os.open(name, flags, 0o600)
        except FileExistsError:
            continue
        try:
            with open(final, "rb") as src, os.fdopen(fd, "wb") as dst:
                shutil.copyfileobj(src, dst, 1 << 20)
            shutil.copystat(final, name)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(name)
            raise
        return name


def _free_bytes(folder: Path) -> int:
    st = os.statvfs(folder)
    return st.f_bavail * st.f_frsize
