"""Offline rendering: cues applied at the sample of their time, the span rendered, the belt and the
picture snapshots from the same pass."""

from pathlib import Path

import numpy as np
import pytest

from sonify.audio.engine import AudioEngine, AudioParams
from sonify.cues import Cues, Event, Voice
from sonify.errors import ParameterError
from sonify.inputs.open import open_input
from sonify.pipeline import resolve
from sonify.preset import load_preset
from sonify.render.offline import offline_block, render_offline, render_timeline

SCENES = Path(__file__).resolve().parents[2] / "samples" / "scenes"
SCENE = SCENES / "street.toml"
FREE_LEFT = SCENES / "belt" / "free-left.toml"
SR = 48000


def _tone(t, f=440.0, events=()):
    return Cues(t, [Voice("a", f, 0.25)], events=events)


def _level_db(x, f):
    w = np.hanning(len(x))
    spec = np.abs(np.fft.rfft(x.sum(axis=1) * w)) / (w.sum() / 2)
    k = int(round(f * len(x) / SR))
    return 20 * np.log10(spec[k - 2:k + 3].max() + 1e-12)


def test_cues_start_at_the_sample_of_their_time_relative_to_t0():
    engine = AudioEngine(AudioParams(sample_rate=SR), block=480)
    out = render_timeline([_tone(10.5, events=[Event("no_free_path", 10.5)])], engine, 1.0, t0=10.0)
    assert out.audio.shape == (SR, 2) and out.frames == 1 and out.sample_rate == SR
    assert not np.any(out.audio[:SR // 2])  # silence before the first frame ...
    assert np.abs(out.audio[SR // 2:SR // 2 + 480]).max() > 0  # ... sound from its sample on
    assert _level_db(out.audio[SR // 2 + 4800:], 440.0) > _level_db(out.audio[SR // 2 + 4800:], 520.0) + 40
    assert [(e["name"], e["t"]) for e in out.events] == [("no_free_path", 0.5)]


def test_frames_after_the_end_are_ignored_and_out_of_order_frames_are_refused():
    engine = AudioEngine(AudioParams(sample_rate=SR), block=480)
    out = render_timeline([_tone(0.0), _tone(0.5), _tone(2.0)], engine, 1.0)
    assert out.frames == 2 and len(out.audio) == SR
    with pytest.raises(ParameterError, match="out of time order"):
        render_timeline([_tone(0.5), _tone(0.2)], AudioEngine(AudioParams(sample_rate=SR), block=480), 1.0)
    with pytest.raises(ParameterError, match="duration must be > 0"):
        render_timeline([], engine, 0.0)


@pytest.mark.parametrize("sr, fps, block", [(48000, 15.0, 3200), (44100, 15.0, 2940), (48000, 30.0, 1600),
                                            (48000, 7.0, 4096), (48000, 1000.0, 4096), (8000, 0.5, 4096)])
def test_one_block_per_frame_when_a_frame_is_a_whole_number_of_samples(sr, fps, block):
    assert offline_block(sr, fps) == block


def test_a_scene_renders_its_duration_with_snapshots_evenly_spaced():
    r = resolve(load_preset("visual-system"))
    tl = open_input(str(SCENE), r, fps=15.0, duration_s=2.0)
    res = render_offline(tl, r, snapshots=4, seed=7)
    assert res.rendered.audio.shape == (2 * r.audio.sample_rate, 2) and res.rendered.frames == 30
    assert [round(g.t, 4) for g, _ in res.snapshots] == [0.2667, 0.8, 1.2667, 1.8]  # first frames >= 0.25, 0.75, ...
    assert res.schedule.motors == 0  # a tonal preset drives no belt
    assert res.sidecar["seed"] == 7 and res.sidecar["frames"] == 30 and res.sidecar["calibration"] is None
    assert np.abs(res.rendered.audio).max() > 0.01


def test_a_belt_preset_renders_its_schedule_over_the_same_span():
    """Centre and right blocked by a wall at 2 m, left free: the left motors (0, 1) say "go left"
    for the whole render (2 s: the 1 s scene's last frame held), and stop at its end."""
    r = resolve(load_preset("varde-belt"))
    res = render_offline(open_input(str(FREE_LEFT), r, fps=15.0, duration_s=2.0), r)
    s = res.schedule
    assert s.motors == 4 and s.start_s == 0.0 and s.end_s == pytest.approx(2.0)
    for t in (0.0, 1.0, 1.9):
        duty = s.duty_at(t)
        assert duty[0] > 0.5 and duty[1] > 0.5 and duty[2] == 0 and duty[3] == 0, (t, duty)
    assert not np.any(s.duty_at(2.0))


def test_a_plain_walk_grids_a_scene_a_chunk_at_a_time_to_the_same_samples(monkeypatch):
    # a moving scene through one preset: the walk casts ENCODE_CHUNK frames at once (Scene.grids),
    # and the samples, events and cues equal those of a walk that grids one frame at a time
    from sonify.pipeline import ENCODE_CHUNK
    from sonify.scene import Scene

    r = resolve(load_preset("default"))
    calls = []
    grids = Scene.grids

    def counted(self, *a, **k):
        calls.append((a[0], a[1], list(a[2]), k))
        return grids(self, *a, **k)

    def render():
        tl = open_input(str(SCENE), r, fps=15.0, duration_s=3.0)
        return render_offline(tl, r, snapshots=3, seed=1)

    monkeypatch.setattr(Scene, "grids", counted)
    chunked = render()
    g, times = r.grid, [k / 15.0 for k in range(45)]  # the preset's [grid], every frame time once, in order
    assert calls == [(g.rows, g.cols, times[k:k + ENCODE_CHUNK],
                      {"supersample": g.supersample, "min_height_m": g.min_height_m}) for k in (0, ENCODE_CHUNK)]
    monkeypatch.setattr(Scene, "grids", lambda self, rows, cols, times, **k: [grids(self, rows, cols, [t], **k)[0]
                                                                              for t in times])  # (= Scene.grid)
    alone = render()
    assert chunked.rendered.audio.tobytes() == alone.rendered.audio.tobytes()
    assert chunked.rendered.events == alone.rendered.events
    assert [c.bank.gain.tobytes() for _, c in chunked.snapshots] == [c.bank.gain.tobytes() for _, c in alone.snapshots]
