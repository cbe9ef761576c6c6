"""BeltRenderer: the schedule's rules for any stream of frames (properties) and actuator realism
(minimum on-time, ERM kick, update-rate limit, pulses, duty steps), live feeding."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sonify.cues import Cues, Event, HapticFrame
from sonify.errors import ParameterError
from sonify.haptics.params import BeltParams
from sonify.haptics.renderer import BeltRenderer, render_schedule
from sonify.haptics.schedule import BeltSchedule

EPS = 1e-9


def steady(duties, seconds=1.0, fps=10, params=None, pulse=None, layout="linear"):
    frames = [(k / fps, HapticFrame(tuple(duties), pulse, layout)) for k in range(int(round(seconds * fps)))]
    return BeltRenderer(params or BeltParams()).render(frames, seconds)


def on_segments(sched: BeltSchedule, m: int):
    t, d = sched.motor_rows(m)
    segs, start = [], None
    for ti, di in zip(t, d):
        if di > 0 and start is None:
            start = ti
        elif di == 0 and start is not None:
            segs.append((start, ti))
            start = None
    return segs, start


# --- the schedule's rules, for any stream of frames ------------------------------------------------

runs = st.lists(st.tuples(st.lists(st.sampled_from([0.0, 0.1, 0.25, 0.5, 0.75, 1.0]), min_size=4, max_size=4),
                          st.integers(1, 4)), min_size=1, max_size=12)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(runs=runs, min_on=st.sampled_from([0.0, 30.0, 80.0]), kick=st.sampled_from([0.0, 20.0]),
       rate=st.sampled_from([0.0, 20.0, 50.0]), fps=st.sampled_from([10, 25, 100]))
def test_schedule_rules_hold_for_any_stream(runs, min_on, kick, rate, fps):
    p = BeltParams(min_on_ms=min_on, kick_ms=kick, max_update_hz=rate)
    frames, holds, k = [], [], 0
    for duty, n in runs:
        t0 = k / fps
        for _ in range(n):
            frames.append((k / fps, HapticFrame(tuple(duty))))
            k += 1
        holds.append((t0, k / fps, duty))
    end = k / fps
    sched = BeltRenderer(p).render(frames, end)
    rows = sched.rows()
    # sorted, in range, one opening row per motor
    assert rows == sorted(rows, key=lambda r: (r[0], r[1]))
    assert all(0 <= d <= 1 for _, _, d in rows)
    assert [m for t, m, _ in rows if t == rows[0][0]][:4] == [0, 1, 2, 3]
    for m in range(4):
        t, d = sched.motor_rows(m)
        assert np.all(np.diff(d) != 0), "a row that changes nothing"
        segs, open_ = on_segments(sched, m)
        assert open_ is None, "off_at_end leaves every motor off"
        assert all(b - a >= min_on / 1000 - EPS for a, b in segs), f"shorter than {min_on} ms: {segs}"
    if rate:
        times = np.unique(sched.t_s)
        assert np.all(np.diff(times) >= 1 / rate - EPS)
    # a duty held long enough is what the motor does by the end of the hold
    settle = (min_on + kick) / 1000 + (2 / rate if rate else 0)
    for t0, t1, duty in holds:
        if t1 - t0 > settle + 1e-6:
            assert sched.duty_at(t1 - 1e-6).tolist() == pytest.approx(duty), (t0, t1)


def test_steady_scene_gives_no_rows_between_opening_and_end():
    sched = steady((0.25, 0.0, 1.0), seconds=5.0)
    assert sched.rows() == [(0.0, 0, 0.25), (0.0, 1, 0.0), (0.0, 2, 1.0), (5.0, 0, 0.0), (5.0, 2, 0.0)]


def test_minimum_on_time_extends_a_short_blip():
    frames = [(k / 100, HapticFrame((1.0 if k == 5 else 0.0,))) for k in range(20)]
    sched = BeltRenderer(BeltParams(min_on_ms=30)).render(frames, 0.2)
    assert sched.rows() == [(0.0, 0, 0.0), (0.05, 0, 1.0), (pytest.approx(0.08), 0, 0.0)]


def test_back_on_within_the_minimum_on_time_stays_on():
    duty = [0, 1, 0, 0.5, 0.5, 0]
    frames = [(k / 100, HapticFrame((d,))) for k, d in enumerate(duty)]
    sched = BeltRenderer(BeltParams(min_on_ms=30)).render(frames, 0.06)
    assert [(round(t, 3), d) for t, _, d in sched.rows()] == [(0.0, 0), (0.01, 1), (0.03, 0.5), (0.05, 0)]


def test_kick_pulse_starts_low_duties_only():
    frames = [(0.0, HapticFrame((0.25, 0.75))), (1.0, HapticFrame((0.25, 0.75)))]
    sched = BeltRenderer(BeltParams(kick_ms=20, kick_duty=1.0, kick_below=0.5)).render(frames, 2.0)
    assert [(round(t, 3), m, d) for t, m, d in sched.rows()] == [
        (0.0, 0, 1.0), (0.0, 1, 0.75), (0.02, 0, 0.25), (2.0, 0, 0.0), (2.0, 1, 0.0)]


def test_update_rate_limit_coalesces_changes():
    # 100 fps flicker on motor 0, a change on motor 1: at most 20 updates/s, latest values win
    frames = [(k / 100, HapticFrame((float(k % 2), 0.5 if k >= 3 else 0.0))) for k in range(10)]
    sched = BeltRenderer(BeltParams(max_update_hz=20, min_on_ms=0)).render(frames, 0.1)
    times = np.unique(sched.t_s)
    assert np.all(np.diff(times) >= 0.05 - EPS)
    assert sched.duty_at(0.06).tolist() == [1.0, 0.5]  # at 0.05 s: motor 0 on (k=5), motor 1 on


def test_pulses_realised_as_rows_with_continuous_phase():
    # 4 Hz pulses for 1 s, frames every 0.1 s (not a multiple of the period): toggles every 0.125 s
    sched = steady((0.8,), seconds=1.0, pulse=(4.0,))
    t, d = sched.motor_rows(0)
    assert t.tolist() == pytest.approx(np.arange(8) * 0.125)
    assert d.tolist() == [0.8, 0] * 4


def test_rate_change_keeps_phase():
    frames = [(0.0, HapticFrame((1.0,), (2.0,))), (0.1, HapticFrame((1.0,), (2.0,))),
              (0.2, HapticFrame((1.0,), (4.0,)))]
    sched = BeltRenderer(BeltParams()).render(frames, 0.6)
    t, d = sched.motor_rows(0)
    # phase 0.4 cycles at 0.2 s, then 4 Hz: off at 0.5 cycles (0.225 s), on at 1.0 (0.35 s), off 0.475
    assert t.tolist() == pytest.approx([0.0, 0.225, 0.35, 0.475])
    assert d.tolist() == [1, 0, 1, 0]


def test_duty_steps_quantise_without_losing_a_weak_cue():
    sched = steady((0.004, 0.333, 0.0), params=BeltParams(duty_steps=100))
    assert sched.duty_at(0.5).tolist() == [0.01, 0.33, 0.0]


def test_frames_without_haptics_and_motor_count_changes():
    r = BeltRenderer()
    assert r.feed(0.0, None) == []
    r.feed(0.1, HapticFrame((0.5, 0.5), None, "linear"))
    r.feed(0.2, None)                                       # an encoder with no haptics: motors off
    r.feed(0.3, HapticFrame((0.0,) * 7 + (1.0,), None, "ring"))  # a preset switch to an 8-motor ring
    sched = r.finish(0.4)
    assert sched.motors == 8 and sched.layout == "linear"
    assert sched.layout_changes == ((0.3, "ring", 8),)
    assert sched.duty_at(0.15).tolist()[:2] == [0.5, 0.5] and sched.duty_at(0.25).tolist()[:2] == [0, 0]
    assert sched.duty_at(0.35).tolist() == [0] * 7 + [1.0]


def test_feed_returns_the_rows_due_now_for_a_live_driver():
    r = BeltRenderer(BeltParams(kick_ms=20))
    assert r.feed(0.0, HapticFrame((0.25,))) == [(0.0, 0, 1.0)]
    assert r.advance(0.01) == []
    assert r.advance(0.03) == [(0.02, 0, 0.25)]
    assert r.feed(0.1, HapticFrame((0.25,))) == []


def test_bad_inputs():
    r = BeltRenderer()
    r.feed(1.0, HapticFrame((0.5,)))
    with pytest.raises(ParameterError, match="must increase"):
        r.feed(0.5, HapticFrame((0.5,)))
    with pytest.raises(ParameterError, match="before the last frame"):
        r.finish(0.5)


def test_pulse_level_change_keeps_the_rhythm():
    frames = [(0.0, HapticFrame((0.8,), (4.0,))), (0.1, HapticFrame((0.4,), (4.0,)))]
    sched = BeltRenderer(BeltParams()).render(frames, 0.5)
    assert [(round(t, 4), d) for t, _, d in sched.rows()] == [(0.0, 0.8), (0.1, 0.4), (0.125, 0.0), (0.25, 0.4),
                                                              (0.375, 0.0)]



def test_no_haptic_frames(tmp_path):
    sched = render_schedule([Cues(0.0), Cues(0.1, events=[Event("x", 0.1)])])
    assert sched.motors == 0 and sched.write_csv(tmp_path / "e.csv").read_text() == "t_s,motor,duty\n"
    with pytest.raises(ParameterError, match="drives no motors"):
        sched.write_wav(tmp_path / "e.wav")
    assert not (tmp_path / "e.wav").exists()
