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
