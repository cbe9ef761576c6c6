"""A grid too old when ready is dropped and counted, never two in a row (sonify.live.frames)."""

import time

from sonify.live.frames import FrameLog


class Source:
    frame_interval_s = 1 / 30
    dropped_frames = 3


def test_stale_grids_are_dropped_and_counted_but_never_two_in_a_row():
    log = FrameLog(Source(), fps=15.0)
    assert log.interval() == 1 / 30  # the source's own spacing wins over --fps
    now = time.perf_counter()
    kept = [log.fresh(now - age) for age in (0.0, 1.0, 1.0, 1.0, 0.0, 1.0)]
    assert kept == [True, False, True, False, True, False]
    log.encoded(now - 0.02, now)
    st = log.stats(source_frames=3, applied=3, at_source=1, replaced=0)
    assert st["dropped_stale"] == 3 and st["dropped_at_capture"] == 3 and st["dropped"] == 7
    assert abs(st["age_at_encode_s"]["max"] - 0.02) < 1e-9


def test_without_its_own_spacing_the_limit_is_one_over_fps():
    assert FrameLog(object(), fps=15.0).interval() == 1 / 15


def test_the_stale_limit_is_one_frame_interval():
    """Half an interval old goes on; one and a half intervals old is dropped (0.2 s frames, so the
    microseconds between the two clock readings cannot cross the limit)."""
    class Slow:
        frame_interval_s = 0.2

    log = FrameLog(Slow(), fps=15.0)
    now = time.perf_counter()
    assert log.fresh(now - 0.1) is True
    assert log.fresh(now - 0.3) is False and log.stale == 1
