"""While live audio plays: SIGTERM ends the run like Ctrl-C, the GIL switch interval is short;
both are put back afterwards, however the block ends."""

import os
import signal
import sys
import threading
import time

import pytest

from sonify.live.realtime import SWITCH_INTERVAL_S, realtime_main_thread, sigterm_as_interrupt


def test_sigterm_is_a_keyboard_interrupt_inside_and_the_old_handler_returns():
    old_handler, old_switch = signal.getsignal(signal.SIGTERM), sys.getswitchinterval()
    with pytest.raises(KeyboardInterrupt):
        with realtime_main_thread():
            assert sys.getswitchinterval() == pytest.approx(SWITCH_INTERVAL_S)
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)  # the handler raises before this ends
            pytest.fail("SIGTERM did not interrupt")
    assert signal.getsignal(signal.SIGTERM) is old_handler
    assert sys.getswitchinterval() == pytest.approx(old_switch)


def test_restored_after_a_normal_end_too():
    old_handler, old_switch = signal.getsignal(signal.SIGTERM), sys.getswitchinterval()
    with realtime_main_thread():
        assert signal.getsignal(signal.SIGTERM) is not old_handler
    assert signal.getsignal(signal.SIGTERM) is old_handler
    assert sys.getswitchinterval() == pytest.approx(old_switch)


def test_off_the_main_thread_the_handler_is_left_alone():
    old = signal.getsignal(signal.SIGTERM)
    seen = {}

    def run():
        restore = sigterm_as_interrupt()  # Python sets handlers only on the main thread
        seen["during"] = signal.getsignal(signal.SIGTERM)
        restore()

    th = threading.Thread(target=run)
    th.start()
    th.join()
    assert seen["during"] is old and signal.getsignal(signal.SIGTERM) is old


# --- the threads that feed the audio: real-time just below the audio thread, when it is real-time


def _fake_sched(monkeypatch, allowed=True):
    """os.sched_* on the calling thread, recorded instead of done (tests must not change policies)."""
    import sonify.live.realtime as rt

    state = {"policy": (os.SCHED_OTHER, 0), "calls": []}

    def setsched(pid, policy, param):
        assert pid == 0  # the calling thread only
        if not allowed and policy != os.SCHED_OTHER:
            raise PermissionError(1, "Operation not permitted")
        state["calls"].append((policy, param.sched_priority))
        state["policy"] = (policy, param.sched_priority)

    monkeypatch.setattr(rt.os, "sched_setscheduler", setsched)
    monkeypatch.setattr(rt.os, "sched_getscheduler", lambda pid: state["policy"][0])
    monkeypatch.setattr(rt.os, "sched_getparam", lambda pid: os.sched_param(state["policy"][1]))
    return state


def test_a_worker_goes_just_below_a_realtime_audio_thread_and_never_above_it(monkeypatch):
    from sonify.live.realtime import WORKER_PRIORITY, worker_realtime

    state = _fake_sched(monkeypatch)
    assert worker_realtime((os.SCHED_FIFO, 5)) is True
    assert state["calls"] == [(os.SCHED_FIFO, WORKER_PRIORITY)]
    state["calls"].clear()
    # an audio thread that is not real-time, or not above the workers' priority: nothing changes
    assert worker_realtime((os.SCHED_OTHER, 0)) is False
    assert worker_realtime((os.SCHED_FIFO, WORKER_PRIORITY)) is False
    assert worker_realtime((-1, 0)) is False
    assert state["calls"] == []


def test_without_the_right_to_it_a_worker_stays_as_it_was(monkeypatch):
    from sonify.live.realtime import worker_realtime

    state = _fake_sched(monkeypatch, allowed=False)
    assert worker_realtime((os.SCHED_FIFO, 5)) is False
    assert state["policy"] == (os.SCHED_OTHER, 0)


def test_fed_threads_wait_for_the_audio_policy_and_say_whether_they_went_realtime(monkeypatch):
    from sonify.live.realtime import fed

    _fake_sched(monkeypatch)
    policy = {"p": None}
    flags, ran = {}, []
    run = fed(lambda x: ran.append(x), lambda: policy["p"], threading.Event(), "source", flags)
    th = threading.Thread(target=run, args=(7,))
    th.start()
    time.sleep(0.05)
    assert not ran  # still waiting for the first callback to tell the audio thread's policy
    policy["p"] = (os.SCHED_FIFO, 5)
    th.join(2.0)
    assert ran == [7] and flags == {"source": True}
    # no callback within the wait, or a stop: the thread runs as it is
    flags.clear()
    fed(lambda: ran.append("late"), lambda: None, threading.Event(), "pipeline", flags)
    stop = threading.Event()
    stop.set()
    fed(lambda: ran.append("stopped"), lambda: None, stop, "belt", flags)()
    assert flags == {"belt": False} and ran[-1] == "stopped"


def test_the_main_thread_gets_its_own_policy_back(monkeypatch):
    from sonify.live.realtime import WORKER_PRIORITY, main_below_audio

    state = _fake_sched(monkeypatch)
    flags = {}
    with pytest.raises(KeyboardInterrupt):
        with main_below_audio((os.SCHED_FIFO, 5), flags):
            assert state["policy"] == (os.SCHED_FIFO, WORKER_PRIORITY)
            raise KeyboardInterrupt
    assert flags == {"main": True} and state["policy"] == (os.SCHED_OTHER, 0)
    with main_below_audio(None, flags):  # the audio thread's policy unknown: left alone
        pass
    assert flags == {"main": False} and state["calls"][-1] == (os.SCHED_OTHER, 0)
