"""What the main thread changes while live audio plays, and puts back after: SIGTERM ends the
session like Ctrl-C, and the GIL is handed over often enough for the audio callback."""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from typing import Callable, Iterator

#: Seconds a busy Python thread may keep the GIL while audio plays. The default (5 ms) is about a
#: whole 256-sample block at 48 kHz (5.3 ms); the callback needs the GIL within a fraction of one.
SWITCH_INTERVAL_S = 0.0005


def sigterm_as_interrupt() -> Callable[[], None]:
    """While live audio plays, SIGTERM (a service manager stopping us) ends it like Ctrl-C:
    faded out, files written. Returns the function that restores the old handler (a no-op off
    the main thread, where Python cannot set handlers)."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def handler(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    return lambda: signal.signal(signal.SIGTERM, old)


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
