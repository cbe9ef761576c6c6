"""What live audio needs from the other threads, and puts back after: every terminating signal
(SIGTERM, SIGINT, SIGHUP, SIGQUIT) ends the session like Ctrl-C, as a
:class:`sonify.files.Interrupted` carrying its number (the session fades out, writes its files,
then the command exits 128 + N unless it was a single Ctrl-C), and the GIL is handed over often
enough for the audio callback.

Every thread of a live session that takes the GIL between two audio callbacks (the front end and
its capture, the pipeline, the recorder, the belt, the remote, the main thread while audio plays)
runs under a real-time policy just below the audio thread's, when the audio thread has one
(:func:`worker_realtime`): otherwise, with the cores busy, the scheduler preempts such a thread
*while it holds the GIL* and the audio thread, real-time itself, waits for the GIL behind a
thread that is not running (a priority inversion). Measured (``sonify live`` on a paced JACK
dummy server, stereo pairs 320x240 at 30 fps, 20 s, another program already using a core):
quiet 7 underruns, latency p50/p99 41/85 ms before, 1-3 and 31/37 ms after; with a CPU hog per
core as well 58-137 underruns, 91-101/137-180 ms before (15 s), 2-3 and 32-34/38 ms after."""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import time
from typing import Callable, Iterator

from sonify.interrupts import raising

#: Seconds a busy Python thread may keep the GIL while audio plays. The default (5 ms) is about a
#: whole 256-sample block at 48 kHz (5.3 ms); the callback needs the GIL within a fraction of one.
SWITCH_INTERVAL_S = 0.0005
#: The real-time priority (SCHED_FIFO) of the threads that feed the audio (front end, pipeline):
#: the lowest there is, below the audio thread's (JACK's clients run at the server's minus 5).
WORKER_PRIORITY = 1


def thread_policy() -> tuple[int, int]:
    """(policy, priority) of the calling thread (``os.SCHED_*``), (-1, 0) where it cannot be read."""
    try:
        return os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    except (AttributeError, OSError):
        return -1, 0


def is_realtime(policy: tuple[int, int]) -> bool:
    """Whether ``policy`` (:func:`thread_policy`) is a real-time one (FIFO or round robin)."""
    rt = {getattr(os, n) for n in ("SCHED_FIFO", "SCHED_RR") if hasattr(os, n)}
    return policy[0] in rt


def worker_realtime(audio: tuple[int, int]) -> bool:
    """Give the calling thread SCHED_FIFO at :data:`WORKER_PRIORITY` if the audio thread's policy
    ``audio`` (:func:`thread_policy`, read in the callback) is real-time at a higher priority;
    True if it did. Without the right (no root, no ``rtprio`` limit) or on a platform without
    it, nothing changes and False is returned. Threads it starts later inherit the policy (the
    capture thread, OpenCV's pool when first made here). A front end slower than the camera then
    keeps a core busy at this priority (the kernel's real-time throttling still leaves other
    programs 5 % of it); on time it sleeps between frames."""
    if not is_realtime(audio) or audio[1] <= WORKER_PRIORITY:
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(WORKER_PRIORITY))
    except (AttributeError, OSError):
        return False
    return True


def below_audio(audio: Callable[[], tuple[int, int] | None], stop: threading.Event, wait_s: float = 1.0) -> bool:
    """:func:`worker_realtime` for the calling thread once ``audio()`` tells the audio thread's
    policy (None until the first callback read it; waited for up to ``wait_s`` or ``stop``)."""
    deadline = time.perf_counter() + wait_s
    while audio() is None and not stop.is_set() and time.perf_counter() < deadline:
        time.sleep(0.002)
    policy = audio()
    return policy is not None and worker_realtime(policy)


def fed(target: Callable[..., None], audio: Callable[[], tuple[int, int] | None], stop: threading.Event,
        name: str, flags: dict[str, bool]) -> Callable[..., None]:
    """``target`` run by a thread that first goes just below the audio thread (:func:`below_audio`;
    ``flags[name]`` says whether it did)."""
    def run(*args) -> None:
        flags[name] = below_audio(audio, stop)
        target(*args)
    return run


@contextlib.contextmanager
def main_below_audio(audio: tuple[int, int] | None, flags: dict[str, bool]) -> Iterator[None]:
    """The main thread just below the audio thread for the block (it wakes every 10 ms while
    audio plays: preempted holding the GIL, it would hold up the callback like any other; the
    threads it starts meanwhile, the remote's, inherit it); its own policy back after."""
    old = thread_policy()
    flags["main"] = audio is not None and worker_realtime(audio)
    try:
        yield
    finally:
        if flags["main"]:
            with contextlib.suppress(OSError):
                os.sched_setscheduler(0, old[0], os.sched_param(old[1]))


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
