"""The pieces of the render pictures: duty bars measured in pixels, the distance scale's shading
and ticks, bleeps found from voice onsets, the voice trace's bins, the --png-times checks."""

import numpy as np
import pytest

from sonify.cues import Cues, HapticFrame, Voice
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.render.picture import draw_snapshots
from sonify.render.picture_parts import (BAR_GAP, BAR_TOP, BAR_W, DUTY_BGR, bar_height, distance_scale, duty_panel,
                                         grey_of, scale_ticks)
from sonify.render.snapshot_facts import snapshot_facts
from sonify.render.trace import BleepWatch, VoiceTrace, snapshot_times


def test_each_duty_bar_is_filled_to_its_duty():
    duties = [0.0, 0.1, 0.5, 0.93, 1.0]
    img = duty_panel(duties, 200)
    full = bar_height(200)
    fill = np.all(img == np.array(DUTY_BGR, np.uint8), axis=2)
    for m, d in enumerate(duties):
        col = fill[:, BAR_GAP + m * (BAR_W + BAR_GAP) + BAR_W // 2]
        assert col.sum() == round(d * full)
        if d:  # filled from the bottom of the bar up
            assert np.flatnonzero(col).max() == BAR_TOP + full - 1


def test_distance_scale_shades_like_the_grid_and_ticks_metres():
    assert scale_ticks(10.0) == [0, 2, 4, 6, 8, 10] and scale_ticks(3.0) == [0, 0.5, 1, 1.5, 2, 2.5, 3]
    img = distance_scale(101, 10.0)
    # inside the black frame: row y shows the grey of y/100 of the range, near = bright
    assert img[1, 8, 0] == grey_of(0.1, 10.0) == 252 and img[99, 8, 0] == grey_of(9.9, 10.0) == 40
    assert img[50, 8, 0] == grey_of(5.0, 10.0) and img[0, 8, 0] == 0


def bleep_frames(rate_hz, fps=15.0, seconds=3.0, t0=0.0):
    """Frames of a voice "b" on for one frame every 1/rate s, and a steady cell voice."""
    out = []
    period = round(fps / rate_hz)
    for i in range(int(seconds * fps)):
        voices = [Voice(("cell", 0, 0), 300.0, 0.5)]
        if i % period == 0:
            voices.append(Voice("b", 660.0, 0.25, -20.0))
        out.append(Cues(t0 + i / fps, voices))
    return out


def test_a_repeating_named_voice_is_a_bleep_with_its_rate_and_a_cell_voice_is_not():
    w = BleepWatch()
    for k, c in enumerate(bleep_frames(2.5)):
        w.feed(c.t, c, first=k == 0)
    (b,) = w.bleeps()
    assert b["voice"] == "b" and b["rate_hz"] == pytest.approx(2.5, rel=0.01)
    assert b["pitch_hz"] == 660.0 and b["level_db"] == pytest.approx(-12.0, abs=0.1) and b["azimuth_deg"] == -20.0


def test_a_voice_already_sounding_when_the_watch_starts_is_not_an_onset():
    w = BleepWatch()
    frames = [Cues(i / 15, [Voice("b", 440.0, 1.0)] if i in (0, 20) else []) for i in range(30)]
    for c in frames:  # primed on frame 0 (not the render's first): one onset only, no bleep
        w.feed(c.t, c)
    assert w.bleeps() == []


def test_voice_trace_keeps_the_loudest_per_pitch_and_bin():
    tr = VoiceTrace(2.0, bins=4)
    tr.add(0.1, Cues(0.1, [Voice("a", 440.0, 0.2), Voice("b", 441.0, 0.5)]))
    tr.add(1.9, Cues(1.9, [Voice("a", 880.0, 0.1)]))
    assert tr.level[0, 57] == pytest.approx(0.5) and tr.level[3, 69] == pytest.approx(0.1)
    assert list(tr.used()) == [57, 69] and tr.level.sum() == pytest.approx(0.6)


def test_png_times_are_sorted_and_checked():
    assert snapshot_times([2.0, 0.5], 3.0) == [0.5, 2.0]
    for bad, msg in (([3.0], "outside"), ([1.0, 1.0], "twice"), ([], "at least one"), ([i / 10 for i in range(13)], "at most")):
        with pytest.raises(ParameterError, match=msg):
            snapshot_times(bad, 3.0)


def test_a_snapshot_of_a_belt_frame_draws_its_bars_and_says_its_duties():
    g = DepthGrid(np.full((4, 6), 2.0), np.ones((4, 6)), 60.0, 45.0, t=0.0, max_range_m=8.0)
    cues = Cues(0.0, (), HapticFrame((0.25, 1.0, 0.0), None, "ring"))
    facts = snapshot_facts(g, cues)
    assert [m["duty"] for m in facts["motors"]] == [0.25, 1.0, 0.0]
    assert "belt duty: m0 (0 deg clockwise) 25%, m1 (120 deg clockwise) 100%, m2 (240 deg clockwise) 0%" in facts["caption"]
    img = draw_snapshots([(g, cues)], facts=[facts])
    fill = np.all(img == np.array(DUTY_BGR, np.uint8), axis=2)
    full = bar_height(140)  # 4 rows: the band's minimum body
    assert fill.sum() == (round(0.25 * full) + full) * BAR_W
