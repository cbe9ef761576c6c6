"""A batch of trials: check them all, render what is missing or changed, write the manifest.

Every trial is checked first (sonify.experiments.prepare): one bad row and nothing is written. A
re-run skips every trial whose sidecar carries the same ``spec_sha256`` and whose files are all
there (sonify.experiments.manifest.done_row), so an interrupted batch resumes and a finished one
renders nothing. One batch at a time writes a folder (an advisory lock); the temporary files a
killed run left are removed (only sonify's own, of a process that is gone: sonify.files.clean_stale).
Each trial's files are published together (sonify.experiments.rendering.publish_trial): whole or absent.
Rendering is deterministic: the same table (and inputs, preset,
calibration) gives byte-identical files with any number of ``jobs`` (forked worker processes).
Rows with the same ``stimulus_sha256`` (sonify.experiments.prepare.stimulus_digest) are one job:
rendered once, then written as each row's own WAV and sidecar, across every table of the batch
(:func:`run_batches`: e.g. the participants' orders, each into its own folder).
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

from sonify.errors import InputError, ParameterError, SonifyError
from sonify.experiments.batteries import battery_table
from sonify.experiments.manifest import MANIFEST, done_row, write_manifest
from sonify.experiments.methods import write_methods
from sonify.experiments.pictures import SHEET_PAGE, write_sheet
from sonify.experiments.placement import moved_levels
from sonify.experiments.pool import chunks, stop_pool, warm_imports
from sonify.experiments.prepare import SUBTYPES, Options, Prepared, prepare
from sonify.experiments.rendering import render_group
from sonify.experiments.trials import Trial, parse_table

LOCK_NAME = ".sonify-stimuli.lock"


def _pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (signal 0 checks without sending anything)."""

    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, under another user
        return True
    return True


@contextlib.contextmanager
def folder_lock(out: Path, stream=None) -> Iterator[int | None]:
    """One batch at a time per output folder: an advisory flock on ``DIR/.sonify-stimuli.lock``
    (released by the kernel if the process dies), so a second run into the same folder is refused.
    The holder writes its process id into the file and empties it when done; a file that still
    names a process that no longer exists is a stale lock of a killed run: it is taken over, with
    one line on ``stream`` (stderr) saying so. Yields that dead process's id, or None. (The file
    itself is kept: removing it would let a run that opened it just before lock a deleted file.)
    The lock is never written through a symlink or into a file with another name (a hard link):
    such a lock file is refused with one line, so a crafted folder cannot make a batch truncate
    the trial table or any file outside the folder."""
    import fcntl

    f = _open_lock(out / LOCK_NAME)
    try:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            who = f.read().strip()
            raise InputError(f"{out}: another sonify stimuli run{' (process ' + who + ')' if who.isdigit() else ''} "
                             "is writing to this folder") from None
        f.seek(0)
        old = f.read().strip()
        stale = int(old) if old.isdigit() and int(old) != os.getpid() and not _pid_alive(int(old)) else None
        if stale is not None:
            print(f"{out}: took over the stale lock of process {stale}, which no longer runs "
                  "(an interrupted batch; its temporary files are removed)", file=stream or sys.stderr)
        f.seek(0)
        f.truncate()
        f.write(f"{os.getpid()}\n")
        f.flush()
        try:
            yield stale
        finally:
            f.seek(0)
            f.truncate()
            f.flush()
    finally:
        f.close()


def _open_lock(path: Path):
    """``path`` opened read-write for the lock, created if missing; never through a symlink
    (O_NOFOLLOW), and only a regular file with no other name, else one-line InputError."""
    import errno
    import stat

    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK, 0o644)
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise InputError(f"{path}: is a symbolic link, not sonify's lock file; remove it and run again") from None
        raise InputError(f"{path}: cannot open the batch lock ({e.strerror or e})") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or st.st_nlink != 1:
        os.close(fd)
        what = "is not a regular file" if not stat.S_ISREG(st.st_mode) else "has another name (a hard link)"
        raise InputError(f"{path}: {what}, not sonify's lock file; remove it and run again")
    return os.fdopen(fd, "r+", encoding="ascii", errors="replace")


def confirm_prune(out: Path, found, yes: bool, stream=None) -> set[str]:
    """The files ``--prune`` may remove (``found``: :func:`orphans`), confirmed by their count
    before the batch renders anything: with ``yes``; else, at a terminal (stdin and stderr), by
    typing the count at a prompt; else they are listed on stdout and a one-line InputError says to
    add --yes. Nothing is removed or rendered when it is not confirmed."""
    names = [n for _tid, mine, _foreign in found for n in mine]
    if not names or yes:
        return set(names)
    err = stream or sys.stderr
    listed = f"{len(names)} file{'s' * (len(names) != 1)} of {len(found)} trial{'s' * (len(found) != 1)} " \
             "no longer in the table"
    if sys.stdin.isatty() and getattr(err, "isatty", lambda: False)():
        err.write(f"--prune would remove {listed} from {out}: {', '.join(names)}\n"
                  f"type {len(names)} and Enter to remove them, anything else to stop: ")
        err.flush()
        answer = sys.stdin.readline().strip()
        if answer == str(len(names)):
            return set(names)
        raise InputError(f"{out}: --prune not confirmed ({answer!r} is not {len(names)}); nothing was removed "
                         "or rendered")
    for n in names:
        print(f"would remove {out / n}")
    raise InputError(f"{out}: --prune would remove the {listed} (listed above); add --yes to remove them "
                     "(nothing was removed or rendered)")


def orphans(out: Path, stems: set[str]) -> list[tuple[str, list[str], list[str]]]:
    """(trial id, its files, files left alone) of every trial rendered into ``out`` earlier whose
    row is no longer in the table: a stimulus sidecar (``ID.json``, a regular file, with ``trial``
    and ``spec_sha256``) whose stem is not one of ``stems``.

    Names read from a sidecar are not trusted: a file counts as the trial's only when it is a
    plain name inside ``out`` (no folder part, no ``..``, not absolute) starting with ``ID.``, is a
    regular file (not a symlink), and still has the length and sha256 its sidecar recorded when
    the batch wrote it (``files``, sonify.experiments.manifest.seal). Anything else it names is
    returned in the third list, never removed."""
    import json

    found = []
    for side in sorted(out.glob("*.json")):
        stem = side.name[: -len(".json")]
        if stem in stems or not _plain_regular(out, side.name):
            continue
        try:
            data = json.loads(side.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError, RecursionError):
            continue
        if not (isinstance(data, dict) and isinstance(data.get("trial"), dict) and "spec_sha256" in data):
            continue
        recorded = data.get("files") if isinstance(data.get("files"), dict) else {}
        outputs = data.get("outputs") if isinstance(data.get("outputs"), dict) else {}
        named = [f"{stem}.wav"] + [n for n in outputs.values() if isinstance(n, str)]
        mine, foreign = [], []
        for n in dict.fromkeys(named):
            if n.startswith(f"{stem}.") and _plain_regular(out, n) and _unchanged(out / n, recorded.get(n)):
                mine.append(n)
            elif not _plain(n) or os.path.lexists(out / n):
                foreign.append(n)
        tid = data["trial"].get("trial_id", stem)
        found.append((str(tid) if isinstance(tid, (str, int)) else stem, mine[:1] + [side.name] + mine[1:], foreign))
    return found


def _plain(name: str) -> bool:
    """A bare file name: no folder part, not ``.``/``..``, no NUL."""
    return bool(name) and name not in (".", "..") and "/" not in name and "\\" not in name and "\0" not in name


def _plain_regular(out: Path, name: str) -> bool:
    """``name`` is a bare name of a regular file (not a symlink, lstat) directly inside ``out``."""
    import stat

    if not _plain(name):
        return False
    try:
        return stat.S_ISREG(os.lstat(out / name).st_mode)
    except OSError:
        return False


def _unchanged(path: Path, rec: Any) -> bool:
    """``path`` still has the length and sha256 of its record (as the batch wrote it)."""
    from sonify.files import sha256_file

    if not isinstance(rec, dict):
        return False
    try:
        return path.stat().st_size == rec.get("bytes") and sha256_file(path) == rec.get("sha256")
    except OSError:
        return False


# --- progress ------------------------------------------------------------------------------------------

class Progress:
    """stderr progress. ``bar``: one self-rewriting line of text ``[####----] 3/16``; ``plain``: one
    line per trial (for screen readers and logs); ``none``. No meaning is carried by colour."""

    def __init__(self, mode: str, total: int, stream=None) -> None:
        self.stream = stream or sys.stderr
        if mode == "auto":
            mode = "bar" if getattr(self.stream, "isatty", lambda: False)() else "plain"
        self.mode, self.total, self.done = mode, total, 0
        self.counts = {"rendered": 0, "unchanged": 0, "failed": 0}

    def update(self, trial_id: str, status: str, detail: str = "") -> None:
        self.done += 1
        self.counts[status] = self.counts.get(status, 0) + 1
        if self.mode == "plain":
            self.stream.write(f"[{self.done}/{self.total}] {trial_id}: {status}{': ' + detail if detail else ''}\n")
        elif self.mode == "bar":
            width = 30
            fill = int(width * self.done / max(1, self.total))
            c = self.counts
            self.stream.write(f"\r[{'#' * fill}{'-' * (width - fill)}] {self.done}/{self.total} trials, "
                              f"{c['rendered']} rendered, {c['unchanged']} unchanged, {c['failed']} failed")
            if self.done == self.total:
                self.stream.write("\n")
        self.stream.flush()


# --- the batch ------------------------------------------------------------------------------------------

_JOBS: list[Prepared] = []
_OPTS: list[Options] = []
_GROUPS: list[list[int]] = []


_IN_WORKER = False  # set in a batch's worker processes (die_with_parent)


def _run_group(g: int) -> tuple[int, list[tuple[dict[str, Any] | None, str | None]], float]:
    """Render group ``g`` (rows sharing one stimulus digest) once and write each of its rows."""
    t0 = time.perf_counter()
    idx = _GROUPS[g]
    try:
        res = render_group([_JOBS[i] for i in idx], [_OPTS[i] for i in idx])
    except SonifyError as e:
        res = [(None, str(e))] * len(idx)
    except KeyboardInterrupt as e:  # a worker stopped by its parent: its temporaries are gone, go now
        if _IN_WORKER:
            os._exit(128 + getattr(e, "signum", 2))
        raise
    return g, res, time.perf_counter() - t0


def _run_groups(groups: range) -> list:
    """:func:`_run_group` for each group of one chunk (a worker's unit of work)."""
    return [_run_group(g) for g in groups]


@dataclass
class BatchResult:
    """What a batch did: trials in the table(s), written now, left as they were, the failures (one
    line each), the manifest rows in table order, the wall time (s) and the manifest's path;
    ``renders``: the distinct stimuli rendered (rows sharing a stimulus digest share one render);
    ``parts``: with several tables, one result per table (its folder, its manifest)."""

    total: int
    rendered: int
    unchanged: int
    failures: list[str]
    rows: list[dict[str, Any]]
    seconds: float
    manifest: Path
    warnings: list[str] = field(default_factory=list)
    renders: int = 0
    parts: list["BatchResult"] = field(default_factory=list)


def load_trials(table: str | Path | None, battery: str | None, limit: int | None) -> tuple[list[Trial], str]:
    """The trials of a table file or a shipped battery (the first ``limit``), and a name for messages."""
    if battery:
        text, name = battery_table(battery)
        trials = parse_table(Path(name), text=text, name=name)
    else:
        trials = parse_table(table)
        name = str(table)
    if limit is not None:
        if limit < 1:
            raise ParameterError(f"--limit {limit} is not allowed: must be >= 1")
        trials = trials[:limit]
    return trials, name


def run_batch(trials: Sequence[Trial], opts: Options, *, jobs: int = 1, progress: str = "auto",
              sheet: Path | None = None, title: str = "", stream=None) -> BatchResult:
    """Check every trial first (nothing is written if any row is bad), then render what is missing
    or changed, with ``jobs`` processes; write the manifest (and the sheet) at the end."""
    return run_batches([(trials, opts)], jobs=jobs, progress=progress, sheet=sheet, title=title, stream=stream)


def run_batches(parts: Sequence[tuple[Sequence[Trial], Options]], *, jobs: int = 1, progress: str = "auto",
                sheet: Path | None = None, title: str = "", stream=None) -> BatchResult:
    """One batch over several tables (e.g. the participants' orders), each into its own folder
    (``Options.out_dir``) with its own manifest: every distinct stimulus (``stimulus_sha256``) that
    is missing or changed anywhere is rendered once and written as each of its rows' own files."""
    if not 1 <= jobs <= 64:
        raise ParameterError(f"--jobs {jobs} is not allowed: must be within 1..64")
    for _, opts in parts:
        if opts.subtype not in SUBTYPES:
            raise ParameterError(f"--subtype {opts.subtype} is not allowed for stimuli: {', '.join(SUBTYPES)} "
                                 "(PCM_16 clips silently)")
    start = time.perf_counter()
    prepared = [([prepare(t, opts) for t in trials], opts) for trials, opts in parts]
    for _, opts in parts:
        out = opts.out_dir
        if out.exists() and not out.is_dir():
            raise InputError(f"{out}: exists and is not a folder")
    with contextlib.ExitStack() as locks:
        for _, opts in parts:
            opts.out_dir.mkdir(parents=True, exist_ok=True)
            locks.enter_context(folder_lock(opts.out_dir, stream))
        return _run_locked(prepared, jobs, progress, sheet, title, stream, start)


def _run_locked(prepared, jobs, progress, sheet, title, stream, start) -> BatchResult:
    global _JOBS, _OPTS, _GROUPS
    from sonify.files import clean_stale

    units = [(p, opts, k) for k, (preps, opts) in enumerate(prepared) for p in preps]
    confirmed: dict[int, set[str]] = {}
    for k, (preps, opts) in enumerate(prepared):
        clean_stale(opts.out_dir)  # only temporaries named as sonify names them whose process is gone
        confirmed[k] = (confirm_prune(opts.out_dir, orphans(opts.out_dir, {p.stem for p in preps}), opts.yes, stream)
                        if opts.prune else set())
    rows: dict[int, dict[str, Any]] = {}
    bar = Progress(progress, len(units), stream)
    groups: dict[str, list[int]] = {}
    for i, (p, opts, _) in enumerate(units):
        row = done_row(p, opts)
        if row is None:
            groups.setdefault(p.stimulus_sha256, []).append(i)
        else:
            rows[i] = row
            bar.update(p.trial.trial_id, "unchanged")
    failures: dict[int, str] = {}
    _JOBS, _OPTS, _GROUPS = [u[0] for u in units], [u[1] for u in units], list(groups.values())

    def record(g, results, secs):
        for n, (i, (row, err)) in enumerate(zip(_GROUPS[g], results)):
            tid = units[i][0].trial.trial_id
            if err is None:
                rows[i] = row
                how = f"{secs:.2f} s" if n == 0 else f"the render of {units[_GROUPS[g][0]][0].trial.trial_id}"
                bar.update(tid, "rendered", f"{how}, peak {_fmt(row['peak_dbfs'])} dBFS")
            else:
                failures[i] = err
                bar.update(tid, "failed", err)

    if jobs == 1 or len(_GROUPS) <= 1:
        for g in range(len(_GROUPS)):
            record(*_run_group(g))
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        ctx = mp.get_context("fork")
        workers = min(jobs, len(_GROUPS))
        warm_imports()  # once here, inherited by every worker, instead of imported in each
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=die_with_parent)
        try:
            futures = [pool.submit(_run_groups, c) for c in chunks(len(_GROUPS), workers)]
            for f in as_completed(futures):
                for done in f.result():
                    record(*done)
        except BaseException:  # a signal (Interrupted) or an error: the workers must not render on
            for _, opts in prepared:
                stop_pool(pool, opts.out_dir)
            raise
        pool.shutdown()
    results, todo = [], {i for g in _GROUPS for i in g}
    for k, (preps, opts) in enumerate(prepared):
        mine = [i for i, u in enumerate(units) if u[2] == k]
        results.append(_finish(preps, opts, [rows[i] for i in mine if i in rows],
                               [failures[i] for i in mine if i in failures],
                               sum(1 for i in mine if i in rows and i in todo),
                               sheet if len(prepared) == 1 else None, title, stream, start, confirmed[k]))
    renders = len(_GROUPS)
    for line in dict.fromkeys(w for r in results for w in r.warnings):  # a factor moved in every table: once
        print(line, file=stream or sys.stderr)
    if len(results) == 1:
        results[0].renders = renders
        return results[0]
    return BatchResult(total=sum(r.total for r in results), rendered=sum(r.rendered for r in results),
                       unchanged=sum(r.unchanged for r in results), failures=[f for r in results for f in r.failures],
                       rows=[row for r in results for row in r.rows], seconds=time.perf_counter() - start,
                       manifest=results[0].manifest, warnings=[w for r in results for w in r.warnings],
                       renders=renders, parts=results)


def _finish(preps, opts, ordered, failures, written, sheet, title, stream, start,
            confirmed: set[str]) -> BatchResult:
    """One folder's end of a batch: the orphans listed or pruned, its manifest, its sheet."""
    out = opts.out_dir
    warnings = moved_levels(ordered)
    for tid, names, foreign in orphans(out, {p.stem for p in preps}):
        if opts.prune and set(names) <= confirmed:
            for n in names:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(out / n)
            warnings.append(f"removed trial {tid}, no longer in the table: {', '.join(names)}")
        else:
            warnings.append(f"warning: trial {tid} is no longer in the table; its files are left: {', '.join(names)} "
                            "(--prune removes them)")
        if foreign:
            warnings.append(f"warning: trial {tid}'s sidecar also names {', '.join(map(repr, foreign))}: not files "
                            "this batch wrote in the folder (or changed since), left alone")
    manifest = out / MANIFEST
    try:
        write_manifest(manifest, ordered)
        write_methods(out, ordered, opts)
    except SonifyError as e:  # e.g. a full disk: say what is there (the trials before), not "nothing"
        reason = str(e).partition("cannot write (")[2].partition(")")[0] or str(e)
        raise type(e)(f"{manifest}: cannot write the manifest ({reason}); {written} trial{'s' * (written != 1)} "
                      f"rendered now are in {out}, each whole; {len(failures)} failed, nothing of them "
                      "written") from None
    if sheet is not None and ordered:
        done = {r["trial_id"] for r in ordered}
        pages = write_sheet([p for p in preps if p.trial.trial_id in done], sheet, title or f"{len(ordered)} stimuli")
        if len(pages) > 1:
            print(f"contact sheet: {len(pages)} pages {pages[0].name} .. {pages[-1].name} "
                  f"({SHEET_PAGE} trials a page)", file=stream or sys.stderr)
    unchanged = len(ordered) - written
    return BatchResult(total=len(preps), rendered=written, unchanged=unchanged,
                       failures=failures, rows=ordered, seconds=time.perf_counter() - start, manifest=manifest,
                       warnings=warnings)


def die_with_parent() -> None:
    """A worker's initializer: on Linux, ask the kernel to SIGKILL this worker when its parent dies
    (prctl PR_SET_PDEATHSIG), so a batch killed outright (SIGKILL) leaves no worker behind holding
    the folder's lock (a forked worker shares the lock's open file). Elsewhere a no-op. The
    terminating signals get their default action back (the parent's handlers were inherited by
    the fork) and Ctrl-C, which the terminal sends to the whole group, is left to the parent: a
    worker dies at once when its parent stops it, with no traceback, and the parent removes the
    temporaries it leaves (:func:`stop_pool`)."""
    import ctypes
    import signal

    from sonify.files import CLEANUP_SIGNALS

    global _IN_WORKER
    _IN_WORKER = True
    for s in CLEANUP_SIGNALS:
        signal.signal(s, signal.SIG_IGN if s == signal.SIGINT else signal.SIG_DFL)
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)   # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass
    if os.getppid() == 1:  # the parent died before the call: go now
        os._exit(1)


def _fmt(x) -> str:
    return "-inf" if x is None else f"{x:.1f}"
