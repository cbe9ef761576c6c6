"""The mixer, measured on its output: the 50 ms crossfade, the sensor-lost fade and cue, the
heartbeat, and the timeout's range."""

import numpy as np
import pytest

from sonify.errors import ParameterError
from sonify.session.mixer import Mixer, percentiles
from sonify.session.slots import build_slots

from session.sessiontools import Driver


def test_a_preset_switch_crossfades_linearly_over_50_ms():
    """Switch to quiet (silent voices) and compare with the same session left alone: the old
    preset's output is scaled by a ramp from 1 to 0 that reaches 0 after 50 ms (2400 samples)."""
    ref, sw = Driver(["visual-system", "quiet"]), Driver(["visual-system", "quiet"])
    a, b = ref.play(0.5), sw.play(0.5)
    assert np.array_equal(a, b) and np.abs(a[-4800:]).max() > 0.01
    sw.press_program(1)
    a, b = ref.play(0.1), sw.play(0.1)
    sr = sw.sr
    n = int(0.05 * sr)
    big = np.abs(a[:n, 0]) > 0.3 * np.abs(a[:n, 0]).max()
    k = np.flatnonzero(big)
    gain = b[k, 0] / a[k, 0]
    slope, intercept = np.polyfit(k, gain, 1)
    assert intercept == pytest.approx(1.0, abs=0.01)
    assert -intercept / slope / sr * 1000 == pytest.approx(50.0, abs=0.5)  # the ramp reaches 0 at 50 ms
    assert np.abs(gain - (intercept + slope * k)).max() < 0.01  # and is a straight line
    ev = sw.mixer.events()
    assert [(e["name"], e["preset"]) for e in ev] == [("preset", "quiet")] and ev[0]["t"] == pytest.approx(0.5)
    # after the fade: no trace of the old voice (the announcement beeps are at other frequencies)
    spec = lambda x: np.abs(np.fft.rfft(x[:, 0] * np.hanning(len(x))))
    voice = int(np.argmax(spec(a[n:])))
    assert spec(b[n:])[voice] < 1e-3 * spec(a[n:])[voice]


def test_no_frame_for_the_timeout_fades_the_voices_in_50_ms_and_says_sensor_lost_until_frames_return():
    d = Driver(["visual-system"], timeout_s=0.5, lost_repeat_s=1.0)
    steady = d.play(0.5)
    lost = d.play(2.6, frames=False)
    names = [(e["name"], e.get("repeat", False), e["t"]) for e in d.mixer.events()]
    assert [n[:2] for n in names] == [("sensor_lost", False), ("sensor_lost", True), ("sensor_lost", True)]
    t_lost = names[0][2]
    assert t_lost == pytest.approx(0.5 + 0.5, abs=0.011)  # the last frame at 0.49 s, + 0.5 s, on a block
    assert names[1][2] - t_lost == pytest.approx(1.0, abs=0.011)
    i = int(round((t_lost - 0.5) * d.sr))  # the sample of the cue in ``lost``
    level = np.abs(steady[-4800:]).max()
    assert np.abs(lost[i - 4800:i]).max() == pytest.approx(level, rel=0.01)  # held until the timeout
    cue = d.slots[0].waves["sensor_lost"]
    voices = lost[i:i + len(cue)] - cue  # what is left besides the cue: the voices fading out
    fade = int(0.05 * d.sr)
    assert np.abs(voices[:240]).max() > 0.85 * level  # the first 5 ms
    assert np.abs(voices[fade // 2 - 120:fade // 2 + 120]).max() == pytest.approx(0.5 * level, abs=0.1 * level)
    assert np.abs(voices[fade - 240:fade]).max() < 0.15 * level  # the last 5 ms of the 50
    assert np.abs(voices[fade:]).max() < 1e-6  # gone after 50 ms
    d.play(0.1)
    assert d.mixer.events()[-1]["name"] == "sensor_resumed" and not d.mixer.lost and d.mixer.lost_count == 1


def test_the_quiet_preset_ticks_a_heartbeat_every_2_s():
    d = Driver(["quiet", "visual-system"])
    d.mixer.restart_clock(0.0)
    x = d.play(4.5)
    env = np.abs(x[:, 0]).reshape(-1, 480).max(axis=1)
    onsets = np.flatnonzero(np.diff((env > 0.5 * env.max()).astype(int)) == 1) + 1
    np.testing.assert_allclose(onsets * 480 / d.sr, [2.0, 4.0], atol=0.011)


@pytest.mark.parametrize("timeout", [0.01, 61.0, float("nan")])
def test_a_sensor_timeout_outside_0_05_to_60_s_is_refused(timeout):
    slots = build_slots(["visual-system"], [], 256)
    with pytest.raises(ParameterError, match="sensor timeout"):
        Mixer(slots, 0, timeout_s=timeout)


def test_percentiles_of_latencies():
    assert percentiles(np.array([])) == {"p50": None, "p99": None, "max": None}
    p = percentiles(np.arange(101) / 1000.0)
    assert p == {"p50": pytest.approx(0.05), "p99": pytest.approx(0.099), "max": pytest.approx(0.1)}
