"""What the main thread changes while live audio plays, and puts back after: every terminating
signal (SIGTERM, SIGINT, SIGHUP, SIGQUIT) ends the session like Ctrl-C, as a
:class:`sonify.files.Interrupted` carrying its number (the session fades out, writes its files,
then the command exits 128 + N unless it was a single Ctrl-C), and the GIL is handed over often
enough for the audio callback."""

from __future__ import annotations

import contextlib
import sys
from typing import Callable, Iterator

from sonify.interrupts import raising

#: Seconds a busy Python thread may keep the GIL while audio plays. The default (5 ms) is about a
#: whole 256-sample block at 48 kHz (5.3 ms); the callback needs the GIL within a fraction of one.
SWITCH_INTERVAL_S = 0.0005


def sigterm_as_interrupt() -> Callable[[], None]:
    """While live audio plays, SIGTERM (a service manager stopping us), SIGHUP (the terminal
    closed) and SIGQUIT end it like Ctrl-C: faded out, files written. Returns the function that
    restores the old handlers (a no-op off the main thread, where Python cannot set handlers)."""
    stack = contextlib.ExitStack()
    stack.enter_context(raising())
    return stack.close


@contextlib.contextmanager
def realtime_main_thread() -> Iterator[None]:
    """SIGTERM as Ctrl-C and a :data:`SWITCH_INTERVAL_S` switch interval for the block inside;
    both restored on the way out, however it ends."""
    restore = sigterm_as_interrupt()
    switch = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    try:
        yield
    finally:
        sys.setswitchinterval(switch)
        restore()
