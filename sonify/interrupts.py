"""The terminating signals (SIGTERM, SIGINT, SIGHUP, SIGQUIT), the same way in every command.

Each one ends a command the same way: the stack unwinds as a :class:`sonify.files.Interrupted`
(a ``KeyboardInterrupt`` carrying ``signum``), so every open :class:`sonify.files.OutputSet`
removes its temporaries, a stimulus batch stops its workers, and the command line says
``sonify: interrupted`` and exits with 128 + N (130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP,
131 for SIGQUIT). Without this only an open OutputSet caught them, and only three of the four: a
signal anywhere else (a batch between two trials) or a SIGQUIT killed the process with no word.

- :func:`raising` — installed by ``sonify.cli.main`` for the whole command (main thread only).
- :func:`held` — the signals blocked (delivered, in order, when the block ends) for a stretch
  that must not be cut short: ``live`` publishing its recording and stats after a first stop.
- :func:`take_pending` — inside :func:`held`, the signals that arrived meanwhile, consumed.

A leaf: the standard library and :mod:`sonify.files` (for :class:`Interrupted`).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Iterator

from sonify.files import CLEANUP_SIGNALS, Interrupted

#: Every signal that ends a command cleanly (those the platform has).
TERMINATING = CLEANUP_SIGNALS


def _raise(signum, frame):
    raise Interrupted(signum)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def raising(signals: tuple[int, ...] = TERMINATING) -> Iterator[None]:
    """Inside the block each of ``signals`` raises :class:`Interrupted` (an ignored one stays
    ignored: ``nohup`` keeps working); the earlier handlers come back after. A no-op off the main
    thread, where Python cannot set handlers."""
    if not _main_thread():
        yield
        return
    saved = {}
    for s in signals:
        if signal.getsignal(s) != signal.SIG_IGN:
            saved[s] = signal.signal(s, _raise)
    try:
        yield
    finally:
        for s, old in saved.items():
            signal.signal(s, old if old is not None else signal.SIG_DFL)


@contextlib.contextmanager
def held(signals: tuple[int, ...] = TERMINATING) -> Iterator[None]:
    """Block ``signals`` for the block (a no-op off the main thread); what arrived meanwhile is
    delivered when it ends, unless :func:`take_pending` consumed it."""
    if not _main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def take_pending(signals: tuple[int, ...] = TERMINATING) -> list[int]:
    """The signals of ``signals`` pending now (blocked by :func:`held`), consumed so they are not
    delivered again; each at most once (the kernel keeps one of each)."""
    if not (_main_thread() and hasattr(signal, "sigtimedwait")):
        return []
    got = []
    for s in sorted(set(signals) & set(signal.sigpending())):
        if signal.sigtimedwait([s], 0) is not None:
            got.append(s)
    return got


def name(signum: int) -> str:
    """``SIGTERM`` for 15."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"
