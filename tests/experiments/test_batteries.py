"""The shipped batteries, measured on the WAVs they write (pitch ladder, pan law, level law, belt
patterns), and the battery index itself."""

import json

import numpy as np
import pytest
import soundfile as sf

from sonify.audio.engine import AudioParams
from sonify.audio.pan import pan_gains
from sonify.encoders.tonal import TonalParams, level_db, pitch_ladder, row_frequencies
from sonify.errors import ParameterError
from sonify.experiments.batch import run_batch
from sonify.experiments.batteries import battery_names, battery_table, describe_batteries
from sonify.experiments.prepare import Options
from sonify.grid import cell_angles_deg

from experiments.stimtools import CEILING, SR, battery, manifest, read, steady, table
from measure import dominant_freq, rms_db


def test_vertical_battery_pitches_are_the_ladder(tmp_path):
    res, rows = battery(tmp_path, "visual-system-vertical")
    assert len(rows) == 15
    want = row_frequencies(TonalParams(), 15)
    ladder = pitch_ladder(TonalParams())
    measured = []
    for r in rows:
        x = read(tmp_path / "visual-system-vertical", r)
        f = dominant_freq(steady(x).sum(axis=1), SR)
        assert f == pytest.approx(want[int(r["cell_row"])], rel=0.003)
        measured.append(f)
        assert np.abs(x).max() <= CEILING
    # rows top to bottom: the whole Do-Mi-Sol ladder, octaves 6 down to 2, each pitch once
    assert [int(r["cell_row"]) for r in rows] == list(range(15))
    np.testing.assert_allclose(sorted(measured), ladder, rtol=0.003)


def test_horizontal_battery_left_right_ratio_follows_the_pan_law(tmp_path):
    _, rows = battery(tmp_path, "visual-system-horizontal")
    az = cell_angles_deg(16, 60.0)
    assert sorted(int(r["cell_col"]) for r in rows) == list(range(16))
    ratios = []
    for r in rows:
        x = steady(read(tmp_path / "visual-system-horizontal", r))
        col = int(r["cell_col"])
        gl, gr = pan_gains(AudioParams(), az[col:col + 1])
        got = rms_db(x[:, 0]) - rms_db(x[:, 1])
        assert got == pytest.approx(20 * np.log10(gl[0] / gr[0]), abs=0.05)
        ratios.append(got)
    assert np.all(np.diff(ratios) < 0)  # left to right: the left ear's share falls


def test_horizontal_battery_with_the_linear_law(tmp_path):
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,set.audio.pan_law\n"
                             "a,visual-system,-21.1,0,1,linear\nb,visual-system,12,0,1,linear\n")
    run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
    for r in manifest(tmp_path / "o"):
        x = steady(read(tmp_path / "o", r))
        # played at the requested azimuth, not the cell's centre (sonify.experiments.placement)
        assert float(r["placed_azimuth_deg"]) == float(r["azimuth_deg"])
        gl, gr = pan_gains(AudioParams(pan_law="linear"), np.array([float(r["azimuth_deg"])]))
        assert rms_db(x[:, 0]) - rms_db(x[:, 1]) == pytest.approx(20 * np.log10(gl[0] / gr[0]), abs=0.05)


def test_distance_battery_levels_fall_monotonically_by_the_level_law(tmp_path):
    _, rows = battery(tmp_path, "visual-system-distance")
    d = np.array([float(r["distance_m"]) for r in rows])
    assert d.min() == 0.3 and d.max() == 3.0 and np.all(np.diff(d) > 0)
    lv = np.array([rms_db(steady(read(tmp_path / "visual-system-distance", r))) for r in rows])
    assert np.all(np.diff(lv) < 0)
    want = level_db(TonalParams(), d)
    np.testing.assert_allclose(lv - lv[0], want - want[0], atol=0.15)
    # the nearest object plays at the reference level (-12 dBFS peak hard-panned), never normalised
    x = steady(read(tmp_path / "visual-system-distance", rows[0]))
    gl, gr = pan_gains(AudioParams(), cell_angles_deg(16, 60.0)[8:9])
    assert 20 * np.log10(np.abs(x[:, 1]).max()) == pytest.approx(-12 + 20 * np.log10(gr[0]), abs=0.02)


def test_combined_battery_pitch_side_and_level_at_once(tmp_path):
    _, rows = battery(tmp_path, "visual-system-combined", limit=15)
    freqs = row_frequencies(TonalParams(), 15)
    az = cell_angles_deg(16, 60.0)
    for r in rows:
        x = read(tmp_path / "visual-system-combined", r)
        assert len(x) == 2 * SR and np.abs(x).max() <= CEILING
        x = steady(x)
        row, col = int(r["cell_row"]), int(r["cell_col"])
        assert dominant_freq(x.sum(axis=1), SR) == pytest.approx(freqs[row], rel=0.003)
        gl, gr = pan_gains(AudioParams(), az[col:col + 1])
        assert rms_db(x[:, 0]) - rms_db(x[:, 1]) == pytest.approx(20 * np.log10(gl[0] / gr[0]), abs=0.05)
        want = -12 + level_db(TonalParams(), float(r["distance_m"])) + 20 * np.log10(np.hypot(gl[0], gr[0]))
        assert rms_db(x) + 10 * np.log10(2) + 3.01 == pytest.approx(want, abs=0.15)


def test_belt_training_battery_feels_and_sounds_like_its_patterns(tmp_path):
    """Varde belt (its avoidance rules and distance-to-vibration bands): the free side's motors at the duty of the obstacle's
    distance band, none for a free centre, all at 100 % plus the no-free-path alert when blocked."""
    res, rows = battery(tmp_path, "varde-belt-training", limit=16)
    out = tmp_path / "varde-belt-training"
    band = {1.2: 1.0, 2.5: 0.75, 4.5: 0.25}
    seen = set()
    for r in rows:
        pattern, d = r["belt_pattern"], float(r["distance_m"])
        lines = (out / r["belt_csv"]).read_text().splitlines()
        assert lines[0] == "t_s,motor,duty"
        at_half = {}  # each motor's duty at 0.5 s: after any ERM kick at the start
        for t, m, v in (ln.split(",") for ln in lines[1:]):
            if float(t) <= 0.5:
                at_half[int(m)] = float(v)
        duty = [at_half[m] for m in range(4)]
        events = [e["name"] for e in json.loads((out / f"{r['trial_id']}.json").read_text())["events"]]
        if pattern == "left":
            assert duty[:2] == [band[d]] * 2 and duty[2:] == [0.0, 0.0]
        elif pattern == "right":
            assert duty[2:] == [band[d]] * 2 and duty[:2] == [0.0, 0.0]
        elif pattern == "centre":
            assert duty == [0.0] * 4
        elif d < 2.6:
            assert duty == [1.0] * 4 and "no_free_path" in events
            x = read(out, r)
            assert rms_db(x) > -50 and np.abs(x).max() <= CEILING  # the alert earcon is the audio cue
        seen.add(pattern)
        belt, bsr = sf.read(str(out / r["belt_wav"]), dtype="float64")
        assert belt.shape[1] == 4 and len(belt) == 2 * bsr
        # PWM: each motor's mean over its steady stretch is its duty (the kick comes first)
        np.testing.assert_allclose(belt[bsr // 2:bsr].mean(axis=0), duty, atol=0.02)
    assert seen == {"left", "centre", "right", "blocked"}


def test_the_index_names_and_describes_every_shipped_battery():
    assert battery_names() == ["varde-belt-training", "visual-system-combined", "visual-system-distance",
                               "visual-system-horizontal", "visual-system-vertical"]
    lines = describe_batteries()
    counts = {line.split(":")[0]: int(line.split(": ")[1].split(" ")[0]) for line in lines if not line.startswith(" ")}
    # 3 reps of 4 patterns x 3 distances; 3 x 5 x 5; 8 distances; 16 columns; 15 rows
    assert counts == {"varde-belt-training": 36, "visual-system-combined": 75, "visual-system-distance": 8,
                      "visual-system-horizontal": 16, "visual-system-vertical": 15}
    # each battery names the published study it follows by its title, not an internal reference
    sources = [line.strip() for line in lines if line.startswith("  source: ")]
    assert len(sources) == 5 and "source: Novel Method of Obstacle Detection and Avoidance for Visually Impaired People" \
        in sources[0]
    assert all("Development of a visual information to auditory information transformation system" in s for s in sources[1:])
    assert not any("study's" in line and "visual-system study" in line for line in lines)
    text, name = battery_table("visual-system-distance")
    assert name == "battery visual-system-distance" and text.startswith("trial_id,preset,")


def test_an_unknown_battery_or_one_this_build_cannot_render_is_refused(monkeypatch):
    from sonify.experiments import batteries

    with pytest.raises(ParameterError, match="unknown battery 'nope'; shipped batteries: varde-belt-training, "):
        battery_table("nope")
    index = dict(batteries.battery_index())
    index["future"] = {"file": "visual-system-distance.csv", "description": "x",
                       "needs_module": "sonify.no_such_module", "needs_text": "a renderer not yet built"}
    monkeypatch.setattr(batteries, "battery_index", lambda: index)
    with pytest.raises(ParameterError, match="battery future needs a renderer not yet built, which this build"):
        battery_table("future")
