"""sonify.walkable.alerts: held, repeated while the condition lasts, re-armed after a clear spell."""

import pytest

from sonify.errors import ParameterError
from sonify.walkable import Alert


def run(conditions, fps=10.0, **kw):
    a, events = Alert("x", **kw), []
    for k, on in enumerate(conditions):
        a.update(on, k / fps, {}, events)
    return [round(e.t, 3) for e in events]


def test_fires_at_once_on_the_first_frame_then_repeats_while_it_lasts():
    assert run([True] * 45, repeat_s=2.0) == [0.0, 2.0, 4.0]


def test_mid_stream_a_single_stray_frame_does_not_fire_but_two_do():
    base = [False] * 5
    assert run(base + [True] + base, repeat_s=2.0) == []
    assert run(base + [True, True] + base, repeat_s=2.0) == [0.6]  # held 0.1 s


def test_a_short_drop_out_is_the_same_episode_a_long_clear_rearms():
    on, off = [True] * 5, [False]
    # 0.0 fires; a 0.2 s drop-out (< rearm 0.5 s): no new alert, the 2 s schedule goes on
    assert run(on + off * 2 + [True] * 20, repeat_s=2.0) == [0.0, 2.0]
    # 0.6 s clear (>= rearm): re-armed, the next episode fires after its hold
    assert run(on + off * 6 + [True] * 3, repeat_s=2.0) == [0.0, 1.2]


def test_repeat_zero_fires_once_per_episode_and_bad_values_are_refused():
    assert run([True] * 30, repeat_s=0.0) == [0.0]
    with pytest.raises(ParameterError, match="hold_s"):
        Alert("x", 1.0, hold_s=-1.0)
