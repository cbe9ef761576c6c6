"""BeltSchedule's files: CSV and JSON (round trip, bad lines), PWM and carrier WAVs measured on
their samples, WAVEX channel masks, sidecars, atomic writes."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import soundfile as sf

from sonify.cues import HapticFrame
from sonify.errors import InputError
from sonify.haptics.params import BeltParams
from sonify.haptics.renderer import BeltRenderer
from sonify.haptics.schedule import BeltSchedule


def steady(duties, seconds=1.0, fps=10, params=None, pulse=None, layout="linear"):
    frames = [(k / fps, HapticFrame(tuple(duties), pulse, layout)) for k in range(int(round(seconds * fps)))]
    return BeltRenderer(params or BeltParams()).render(frames, seconds)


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



def test_carrier_ramp_smooths_changes(tmp_path):
    p = BeltParams(wav_mode="carrier", carrier_ramp_ms=5.0, sample_rate=8000, min_on_ms=0)
    sched = BeltRenderer(p).render([(0.0, HapticFrame((0.0,))), (0.5, HapticFrame((1.0,)))], 1.0)
    x, sr = sf.read(sched.write_wav(tmp_path / "r.wav"), always_2d=True)
    env = np.abs(x[:, 0])
    i = int(0.5 * sr)
    assert env[:i].max() == 0
    assert env[i: i + 20].max() < 0.5              # 2.5 ms into a 5 ms ramp: still under half
    assert env[i + 40: i + 80].max() == pytest.approx(1.0, abs=1e-3)  # ramp done: full amplitude


def test_duty_at_and_layout_changes_in_json():
    r = BeltRenderer(BeltParams(min_on_ms=0))
    r.feed(0.5, HapticFrame((0.5,), None, "linear"))
    r.feed(1.0, HapticFrame((0.2, 0.3), None, "ring"))
    sched = r.finish(1.5)
    assert sched.duty_at(0.4).tolist() == [0.0, 0.0]  # before the first row: off
    assert sched.duty_at(0.7).tolist() == [0.5, 0.0]
    assert sched.duty_at(1.2).tolist() == [0.2, 0.3]
    assert sched.duty_at(1.5).tolist() == [0.0, 0.0]  # off at the end
    doc = sched.as_json()
    assert (doc["start_s"], doc["end_s"], doc["layout"], doc["motors"]) == (0.5, 1.5, "linear", 2)
    assert doc["layout_changes"] == [{"t": 1.0, "layout": "ring", "motors": 2}]
