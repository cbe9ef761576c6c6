"""BeltRenderer / BeltSchedule: schedule rules (properties), actuator realism, CSV/JSON/WAV files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import soundfile as sf
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sonify.cues import Cues, Event, HapticFrame
from sonify.errors import InputError, ParameterError
from sonify.haptics.params import BeltParams
from sonify.haptics.renderer import BeltRenderer, render_schedule
from sonify.haptics.schedule import BeltSchedule
from sonify.params import build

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


@pytest.mark.parametrize("table,message", [
    ({"min_on_ms": -5}, "min_on_ms = -5 is not allowed: must be >= 0"),
    ({"kick_duty": 1.5}, "kick_duty = 1.5 is not allowed: must be > 0 and <= 1"),
    ({"wav_mode": "pdm"}, "wav_mode = 'pdm' is not allowed: must be one of 'pwm', 'carrier'"),
    ({"carrier_hz": 5000.0}, "carrier_hz = 5000.0 is not allowed: must be < sample_rate / 2 = 4000"),
    ({"motors": 8}, "unknown key 'motors'"),
])
def test_bad_belt_values_are_one_line_errors(table, message):
    with pytest.raises(ParameterError) as e:
        build(BeltParams, table, "presets/x.toml [belt]")
    assert str(e.value).startswith("presets/x.toml [belt]: ") and message in str(e.value)


# --- files ------------------------------------------------------------------------------------------

def test_csv_and_json(tmp_path):
    sched = steady((0.25, 1.0), seconds=0.5)
    csv = sched.write_csv(tmp_path / "b.csv")
    assert csv.read_text().splitlines() == ["t_s,motor,duty", "0.000000,0,0.25", "0.000000,1,1",
                                            "0.500000,0,0", "0.500000,1,0"]
    back = BeltSchedule.read_csv(csv)
    assert back.rows() == sched.rows()
    doc = json.loads(sched.write_json(tmp_path / "b.json", meta={"preset": "x"}).read_text())
    assert doc["format"] == "sonify-belt-schedule" and doc["motors"] == 2 and doc["layout"] == "linear"
    assert doc["rows"] == [[0.0, 0, 0.25], [0.0, 1, 1.0], [0.5, 0, 0.0], [0.5, 1, 0.0]]
    assert doc["belt"]["min_on_ms"] == 30.0 and doc["preset"] == "x"


def test_read_csv_names_the_bad_line(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text("t_s,motor,duty\n0,0,0.5\n0.1,0,1.5\n")
    with pytest.raises(InputError, match=r"bad.csv:3: duty must be 0..1"):
        BeltSchedule.read_csv(f)


@pytest.mark.parametrize("pwm_hz,sample_rate", [(200.0, 8000), (173.0, 8000), (1000.0, 48000)])
def test_pwm_channel_mean_equals_duty(tmp_path, pwm_hz, sample_rate):
    duties = (0.1, 0.25, 0.33, 0.5, 0.75, 0.9, 1.0, 0.0)
    p = BeltParams(pwm_hz=pwm_hz, sample_rate=sample_rate)
    wav = steady(duties, seconds=1.0, params=p).write_wav(tmp_path / "b.wav")
    x, sr = sf.read(wav, always_2d=True)
    assert sr == sample_rate and x.shape == (sample_rate, 8)
    assert x.mean(axis=0) == pytest.approx(duties, abs=0.01)
    assert x.min() >= 0 and x.max() <= 1
    # rectangular: samples are 0 or full scale except at most one edge sample per transition
    full = (np.abs(x[:, 3]) < 1e-4) | (np.abs(x[:, 3] - 1) < 1e-4)
    assert full.mean() > 1 - 2 * pwm_hz / sample_rate - 1e-3


def test_channel_mean_follows_a_changing_schedule(tmp_path):
    frames = [(0.0, HapticFrame((0.25, 1.0))), (0.5, HapticFrame((0.75, 0.0))), (1.0, HapticFrame((0.0, 0.5)))]
    sched = BeltRenderer().render(frames, 1.5)
    x, sr = sf.read(sched.write_wav(tmp_path / "c.wav"), always_2d=True)
    for (a, b), want in zip([(0, 0.5), (0.5, 1.0), (1.0, 1.5)], [(0.25, 1.0), (0.75, 0.0), (0.0, 0.5)]):
        assert x[int(a * sr): int(b * sr)].mean(axis=0) == pytest.approx(want, abs=0.01)


def test_carrier_amplitude_is_intensity(tmp_path):
    p = BeltParams(wav_mode="carrier", carrier_hz=250.0, sample_rate=8000)
    wav = steady((0.2, 0.5, 1.0), seconds=1.0, params=p).write_wav(tmp_path / "c.wav")
    x, sr = sf.read(wav, always_2d=True)
    assert np.sqrt((x ** 2).mean(axis=0)) * math.sqrt(2) == pytest.approx([0.2, 0.5, 1.0], abs=0.01)
    spectrum = np.abs(np.fft.rfft(x[:, 2]))
    assert np.fft.rfftfreq(len(x), 1 / sr)[np.argmax(spectrum)] == pytest.approx(250.0)


@pytest.mark.parametrize("motors,fmt", [(1, "WAV"), (2, "WAV"), (4, "WAVEX"), (16, "WAVEX")])
def test_one_channel_per_motor_wavex_above_two(tmp_path, motors, fmt):
    wav = steady((0.5,) * motors, seconds=0.2).write_wav(tmp_path / "m.wav")
    info = sf.info(wav)
    assert info.channels == motors and info.format == fmt and info.subtype == "PCM_16"
    if fmt == "WAVEX":  # no speaker assignment: motor n is channel n, no LFE routing
        head = wav.read_bytes()[:200]
        i = head.index(b"fmt ")
        assert int.from_bytes(head[i + 28:i + 32], "little") == 0
    assert sf.read(wav, always_2d=True)[0].mean(axis=0) == pytest.approx([0.5] * motors, abs=0.01)


def test_sidecar_json_and_subtypes(tmp_path):
    sched = steady((0.5, 0.25, 1.0), seconds=0.2, params=BeltParams(subtype="FLOAT"))
    wav = sched.write_wav(tmp_path / "s.wav", sidecar={"preset": "ring-belt"})
    side = json.loads((tmp_path / "s.json").read_text())
    assert side["wav"]["channels"] == 3 and side["wav"]["channel_motor"] == [0, 1, 2] and side["preset"] == "ring-belt"
    assert sf.info(wav).subtype == "FLOAT"


def test_failed_write_leaves_nothing_behind(tmp_path, monkeypatch):
    sched = steady((0.5, 0.5), seconds=0.5)
    target = tmp_path / "out.wav"
    target.write_bytes(b"old")

    def broken(*a, **k):
        yield np.zeros((10, 2))
        raise OSError("disk full")

    monkeypatch.setattr(BeltSchedule, "iter_blocks", broken)
    with pytest.raises(OSError, match="disk full"):
        sched.write_wav(target, sidecar={})
    assert target.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["out.wav"]
    with pytest.raises(InputError, match="does not exist"):
        sched.write_csv(tmp_path / "nope" / "b.csv")


def test_no_haptic_frames(tmp_path):
    sched = render_schedule([Cues(0.0), Cues(0.1, events=[Event("x", 0.1)])])
    assert sched.motors == 0 and sched.write_csv(tmp_path / "e.csv").read_text() == "t_s,motor,duty\n"
    with pytest.raises(ParameterError, match="drives no motors"):
        sched.write_wav(tmp_path / "e.wav")
    assert not (tmp_path / "e.wav").exists()


def test_belt_params_from_a_table():
    from sonify.haptics.params import belt_params
    assert belt_params({"kick_ms": 20}, "p.toml [belt]").kick_ms == 20.0
    with pytest.raises(ParameterError, match=r"^p.toml \[belt\]: unknown key 'kick'"):
        belt_params({"kick": 1}, "p.toml [belt]")


def test_pulse_level_change_keeps_the_rhythm():
    frames = [(0.0, HapticFrame((0.8,), (4.0,))), (0.1, HapticFrame((0.4,), (4.0,)))]
    sched = BeltRenderer(BeltParams()).render(frames, 0.5)
    assert [(round(t, 4), d) for t, _, d in sched.rows()] == [(0.0, 0.8), (0.1, 0.4), (0.125, 0.0), (0.25, 0.4),
                                                              (0.375, 0.0)]


def test_carrier_ramp_smooths_changes(tmp_path):
    p = BeltParams(wav_mode="carrier", carrier_ramp_ms=5.0, sample_rate=8000, min_on_ms=0)
    sched = BeltRenderer(p).render([(0.0, HapticFrame((0.0,))), (0.5, HapticFrame((1.0,)))], 1.0)
    x, sr = sf.read(sched.write_wav(tmp_path / "r.wav"), always_2d=True)
    env = np.abs(x[:, 0])
    i = int(0.5 * sr)
    assert env[:i].max() == 0
    assert env[i: i + 20].max() < 0.5              # 2.5 ms into a 5 ms ramp: still under half
    assert env[i + 40: i + 80].max() == pytest.approx(1.0, abs=1e-3)  # ramp done: full amplitude
