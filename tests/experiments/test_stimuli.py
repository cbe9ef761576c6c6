"""Stimulus batches, measured on the WAVs they write: batteries, ramps, levels, calibration, resume."""

import csv
import json

import numpy as np
import pytest
import soundfile as sf

from sonify.encoders.tonal import TonalParams, level_db, pitch_ladder, row_frequencies
from sonify.audio.binaural import woodworth_itd_s
from sonify.errors import InputError, ParameterError, SonifyError
from sonify.grid import DepthGrid, cell_angles_deg
from sonify.experiments.levels import fast_max_dbfs, load_calibration
from sonify.experiments.stimuli import Options, load_trials, raised_cosine, run_batch
from sonify.audio.engine import AudioParams, pan_gains
from sonify.experiments.trials import parse_table

from measure import dominant_freq, rms_db

SR = 48000
CEILING = 10 ** (-6 / 20)


def battery(tmp_path, name, limit=None, **kw):
    trials, _ = load_trials(None, name, limit)
    res = run_batch(trials, Options(out_dir=tmp_path / name, **kw), progress="none")
    assert not res.failures
    rows = manifest(tmp_path / name)
    for r in rows:  # every stimulus peaks within the limiter ceiling, and has its ramps
        x = read(tmp_path / name, r)
        assert np.abs(x).max() <= CEILING + 1e-7 and not x[0].any() and not x[-1].any()
    return res, rows


def manifest(out):
    with open(out / "manifest.csv") as f:
        return list(csv.DictReader(f))


def read(out, row):
    x, sr = sf.read(str(out / row["file"]), dtype="float64")
    assert sr == SR
    return x


def steady(x, ms=50):
    n = int(ms * 1e-3 * SR)
    return x[n:-n]


def table(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return parse_table(p)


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
        col = int(r["cell_col"])
        gl, gr = pan_gains(AudioParams(pan_law="linear"), cell_angles_deg(16, 60.0)[col:col + 1])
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


def test_every_object_sounds_as_exactly_its_cell(tmp_path):
    """The object lands in the intended cell, alone, at the intended depth."""
    from sonify.experiments.stimuli import prepare, timeline_for

    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,set.camera.pitch_deg\n"
                             "a,visual-system,-25.131,18.334,0.5,10\nb,visual-system,14.176,-12,2.9,0\n"
                             "c,visual-system,2,-21,3,25\n")
    for t in trials:
        p = prepare(t, Options(out_dir=tmp_path))
        g = next(iter(timeline_for(p).grids()))
        assert np.flatnonzero(np.isfinite(g.distance)).tolist() == [p.cell[0] * 16 + p.cell[1]]
        assert float(g.distance[p.cell]) == pytest.approx(t.distance_m, rel=0.004)


def test_onset_and_offset_are_raised_cosine_ramps(tmp_path):
    text = "trial_id,preset,azimuth_deg,elevation_deg,distance_m,ramp_ms\n"
    trials = table(tmp_path, text + "r,visual-system,2.067,0,1,10\nflat,visual-system,2.067,0,1,0\n")
    run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
    ramped = sf.read(str(tmp_path / "o" / "r.wav"))[0][:, 1]
    flat = sf.read(str(tmp_path / "o" / "flat.wav"))[0][:, 1]
    n = int(0.010 * SR)
    env = raised_cosine(len(flat), n)
    assert ramped[0] == 0.0 and ramped[-1] == 0.0
    ok = np.abs(flat) > 0.1 * np.abs(flat).max()
    np.testing.assert_allclose(ramped[ok], (flat * env)[ok], atol=2e-7)
    np.testing.assert_array_equal(ramped[n:-n], flat[n:-n])
    # the flat stimulus starts at full level: the pre-roll took the engine's own glide away
    assert np.abs(flat[:SR // 100]).max() == pytest.approx(np.abs(flat).max(), rel=1e-3)


def test_peaks_stay_within_the_ceiling_even_for_a_wall_of_voices(tmp_path):
    d = np.full((15, 16), 0.3, np.float32)
    DepthGrid(d, np.ones_like(d), 60.0, 45.0).save(tmp_path / "wall.npz")
    trials = table(tmp_path, "trial_id,preset,grid,duration_s\nw,visual-system,wall.npz,0.5\n")
    run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
    (row,) = manifest(tmp_path / "o")
    x = read(tmp_path / "o", row)
    assert np.abs(x).max() <= CEILING + 1e-7 and int(row["limited_blocks"]) > 0


def test_level_db_sets_the_reference_and_keeps_the_law(tmp_path):
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,level_db\n"
                             "a,visual-system,2.067,0,0.3,-30\nb,visual-system,2.067,0,3,-30\n")
    run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
    a, b = (steady(read(tmp_path / "o", r)) for r in manifest(tmp_path / "o"))
    gl, gr = pan_gains(AudioParams(), cell_angles_deg(16, 60.0)[8:9])
    assert 20 * np.log10(np.abs(a[:, 1]).max()) == pytest.approx(-30 + 20 * np.log10(gr[0]), abs=0.02)
    assert rms_db(b) - rms_db(a) == pytest.approx(float(level_db(TonalParams(), 3.0)), abs=0.15)


def test_level_above_the_limiter_ceiling_is_refused_not_normalised(tmp_path):
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,level_db\n"
                             "a,visual-system,2,0,1,-3\n")
    with pytest.raises(ParameterError, match="row 1 .trial a.: reference level -3.0 dBFS is above the limiter ceiling"):
        run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
    assert not (tmp_path / "o").exists()


def cal_file(tmp_path, left=100.0, right=102.0):
    p = tmp_path / "cal.json"
    p.write_text(json.dumps({"headphone": "test phones", "db_spl_at_0dbfs": {"left": left, "right": right}}))
    return load_calibration(p)


def test_calibrated_level_spl_reaches_the_ears_at_that_level(tmp_path):
    cal = cal_file(tmp_path)
    assert cal.channel_trim_db == (0.0, -2.0)
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,level_spl\n"
                             "a,visual-system,2.067,0,0.3,70\n")
    run_batch(trials, Options(out_dir=tmp_path / "o", calibration=cal), progress="none")
    (row,) = manifest(tmp_path / "o")
    x = steady(read(tmp_path / "o", row))
    gl, gr = pan_gains(AudioParams(), cell_angles_deg(16, 60.0)[8:9])
    # at the ear: dBFS + the channel's calibration; the right channel was trimmed by 2 dB
    left_spl = 20 * np.log10(np.abs(x[:, 0]).max()) + 100.0
    right_spl = 20 * np.log10(np.abs(x[:, 1]).max()) + 102.0
    assert left_spl == pytest.approx(70 + 20 * np.log10(gl[0]), abs=0.03)
    assert right_spl == pytest.approx(70 + 20 * np.log10(gr[0]), abs=0.03)
    side = json.loads((tmp_path / "o" / "a.json").read_text())
    assert side["reference_spl"] == 70.0 and side["calibration"]["channel_trim_db"] == [0.0, -2.0]
    assert side["spl"]["right_spl_z_max"] == pytest.approx(right_spl, abs=0.05)
    assert float(row["spl_max_db"]) <= 80.0


def test_level_over_the_spl_ceiling_is_refused_before_anything_is_written(tmp_path):
    cal = cal_file(tmp_path)
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,level_spl\n"
                             "a,visual-system,2,0,1,70\nb,visual-system,2,0,1,85\n")
    with pytest.raises(ParameterError, match=r"row 2 \(trial b\): level 85.0 dB SPL exceeds the ceiling 80 dB SPL"):
        run_batch(trials, Options(out_dir=tmp_path / "o", calibration=cal), progress="none")
    assert not (tmp_path / "o").exists()
    # a higher ceiling is a deliberate choice
    run_batch(trials, Options(out_dir=tmp_path / "o", calibration=cal, ceiling_spl=90), progress="none")
    assert len(manifest(tmp_path / "o")) == 2


def test_a_stimulus_that_renders_over_the_ceiling_is_refused_by_measurement(tmp_path):
    """Nominal level fine, but 240 voices add up to the limiter ceiling: 94 dB SPL here."""
    cal = cal_file(tmp_path, 100.0, 100.0)
    d = np.full((15, 16), 0.3, np.float32)
    DepthGrid(d, np.ones_like(d), 60.0, 45.0).save(tmp_path / "wall.npz")
    trials = table(tmp_path, "trial_id,preset,grid,duration_s,level_spl\n"
                             "ok,visual-system,wall.npz,0.5,40\nloud,visual-system,wall.npz,0.5,75\n")
    res = run_batch(trials, Options(out_dir=tmp_path / "o", calibration=cal), progress="none")
    assert len(res.failures) == 1 and "row 2 (trial loud)" in res.failures[0] and "over the ceiling" in res.failures[0]
    assert [r["trial_id"] for r in manifest(tmp_path / "o")] == ["ok"]
    assert not (tmp_path / "o" / "loud.wav").exists() and not (tmp_path / "o" / "loud.json").exists()


def test_level_spl_without_a_calibration_is_refused(tmp_path):
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,level_spl\na,visual-system,2,0,1,60\n")
    with pytest.raises(ParameterError, match="needs a headphone calibration"):
        run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")


@pytest.mark.parametrize("content, fragment", [
    ('{"db_spl_at_0dbfs": {"left": 100}}', "exactly the keys left and right"),
    ('{"db_spl_at_0dbfs": 300}', "within 40..160"),
    ('{"gain": 3, "db_spl_at_0dbfs": 100}', "unknown key 'gain'"),
    ('{"headphone": "x"}', "missing db_spl_at_0dbfs"),
    ("not json", "not valid JSON"),
])
def test_bad_calibration_files(tmp_path, content, fragment):
    p = tmp_path / "c.json"
    p.write_text(content)
    with pytest.raises(InputError, match=fragment):
        load_calibration(p)


def test_fast_level_of_a_sine_reads_its_peak_level():
    t = np.arange(SR) / SR
    x = 10 ** (-20 / 20) * np.sin(2 * np.pi * 1000 * t)
    assert fast_max_dbfs(x, SR) == pytest.approx(-20.0, abs=0.01)
    assert fast_max_dbfs(x, SR, "A") == pytest.approx(-20.0, abs=0.05)  # A-weighting is 0 dB at 1 kHz
    low = 10 ** (-20 / 20) * np.sin(2 * np.pi * 63 * t)
    assert fast_max_dbfs(low, SR, "A") == pytest.approx(-20 - 26.2, abs=0.1)  # IEC 61672: -26.2 dB at 63 Hz


def test_rerunning_a_finished_batch_renders_nothing(tmp_path):
    trials, _ = load_trials(None, "visual-system-distance", 4)
    opts = Options(out_dir=tmp_path / "o")
    first = run_batch(trials, opts, progress="none")
    assert (first.rendered, first.unchanged) == (4, 0)
    before = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in (tmp_path / "o").iterdir()}
    again = run_batch(trials, opts, progress="none")
    assert (again.rendered, again.unchanged) == (0, 4)
    after = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in (tmp_path / "o").iterdir() if p.name != "manifest.csv"}
    assert all(before[k] == v for k, v in after.items())
    assert manifest(tmp_path / "o") == [dict(r, row=str(r["row"])) for r in manifest(tmp_path / "o")]


def test_a_changed_row_or_a_missing_file_renders_again(tmp_path):
    text = "trial_id,preset,azimuth_deg,elevation_deg,distance_m\na,visual-system,2,0,1\nb,visual-system,2,0,2\n"
    opts = Options(out_dir=tmp_path / "o")
    run_batch(table(tmp_path, text), opts, progress="none")
    res = run_batch(table(tmp_path, text.replace(",2,0,2", ",2,0,2.5")), opts, progress="none")
    assert (res.rendered, res.unchanged) == (1, 1)
    (tmp_path / "o" / "a.wav").unlink()
    res = run_batch(table(tmp_path, text.replace(",2,0,2", ",2,0,2.5")), opts, progress="none")
    assert (res.rendered, res.unchanged) == (1, 1)
    res = run_batch(table(tmp_path, text.replace(",2,0,2", ",2,0,2.5")), Options(out_dir=tmp_path / "o", force=True),
                    progress="none")
    assert res.rendered == 2


def test_same_table_gives_byte_identical_files_with_any_number_of_jobs(tmp_path):
    trials, _ = load_trials(None, "visual-system-combined", 6)
    run_batch(trials, Options(out_dir=tmp_path / "a"), progress="none", jobs=1)
    run_batch(trials, Options(out_dir=tmp_path / "b"), progress="none", jobs=2)
    names = sorted(p.name for p in (tmp_path / "a").iterdir() if not p.name.startswith("."))
    assert names == sorted(p.name for p in (tmp_path / "b").iterdir() if not p.name.startswith("."))
    assert len(names) == 13  # 6 WAVs, 6 sidecars, the manifest
    for n in names:
        assert (tmp_path / "a" / n).read_bytes() == (tmp_path / "b" / n).read_bytes(), n


def test_sidecar_and_manifest_record_the_resolved_trial(tmp_path):
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,seed,set.encoder.max_distance_m,meta.c\n"
                             "a,visual-system,2,0,1,42,4,near\n")
    run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
    side = json.loads((tmp_path / "o" / "a.json").read_text())
    (row,) = manifest(tmp_path / "o")
    assert side["seed"] == 42 and side["trial"]["meta"] == {"c": "near"}
    assert side["preset"]["parameters"]["encoder"]["max_distance_m"] == 4.0
    assert side["input"]["cell"] == [7, 8] and side["ramp_ms"] == 10.0
    assert json.loads(row["parameters"])["encoder"]["max_distance_m"] == 4.0
    assert row["overrides"] == "encoder.max_distance_m=4" and row["spec_sha256"] == side["spec_sha256"]
    from sonify.files import sha256_file
    assert row["sha256"] == sha256_file(tmp_path / "o" / "a.wav")
    assert float(row["duration_s"]) == 1.0 and float(row["peak_dbfs"]) < -6


def test_moving_object_approaches_and_gets_louder(tmp_path):
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,approach_mps,duration_s\n"
                             "m,visual-system,2.067,0,3,1.0,2\n")
    run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
    x = sf.read(str(tmp_path / "o" / "m.wav"))[0]
    quarter = len(x) // 4
    assert rms_db(x[quarter:2 * quarter]) < rms_db(x[2 * quarter:3 * quarter]) < rms_db(x[3 * quarter:-2000])


def test_belt_training_battery_feels_and_sounds_like_its_patterns(tmp_path):
    """Varde belt (seed table 3 and 4): the free side's motors at the duty of the obstacle's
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


def test_belt_pattern_blocks_the_thirds_of_the_view(tmp_path):
    from sonify.experiments.stimuli import prepare, timeline_for

    trials = table(tmp_path, "trial_id,preset,belt_pattern,distance_m\nl,visual-system,left,2\n"
                             "b,visual-system,blocked,1.2\nc,visual-system,centre,3\n")
    for t in trials:
        g = next(iter(timeline_for(prepare(t, Options(out_dir=tmp_path))).grids()))
        lower = g.distance[8:]  # below the horizon
        thirds = [lower[:, :5], lower[:, 6:10], lower[:, 11:]]
        blocked = [bool(np.isfinite(x).all()) for x in thirds]
        free = [bool(np.isposinf(x).all()) for x in thirds]
        want = {"left": (0,), "centre": (1,), "right": (2,), "blocked": ()}[t.belt_pattern]
        for i in range(3):
            assert (free[i] if i in want else blocked[i]), (t.belt_pattern, i)
        finite = g.distance[np.isfinite(g.distance)]
        assert finite.min() == pytest.approx(t.distance_m, rel=0.05)


def test_png_and_contact_sheet(tmp_path):
    import cv2

    trials, _ = load_trials(None, "visual-system-horizontal", 3)
    run_batch(trials, Options(out_dir=tmp_path / "o", png=True), progress="none", sheet=tmp_path / "sheet.png")
    for t in trials:
        img = cv2.imread(str(tmp_path / "o" / f"{t.trial_id}.png"))
        assert img is not None and img.shape[0] > 300
    sheet = cv2.imread(str(tmp_path / "sheet.png"))
    assert sheet is not None and sheet.shape[1] >= 4 * 480
    assert manifest(tmp_path / "o")[0]["png"] == "horiz-001.png"


def test_bad_options():
    with pytest.raises(SonifyError):
        run_batch([], Options(out_dir=None, subtype="PCM_16"), progress="none")
    with pytest.raises(SonifyError):
        run_batch([], Options(out_dir=None), progress="none", jobs=0)


def woodworth_lag(x, up=16):
    left, right = x[:, 0], x[:, 1]
    cc = np.fft.irfft(np.fft.rfft(left) * np.conj(np.fft.rfft(right)), len(left) * up)
    window = int(0.001 * SR * up)  # lags within +-1 ms
    lags = np.r_[np.arange(0, window), np.arange(-window, 0)]
    return lags[np.argmax(np.r_[cc[:window], cc[-window:]])] / up / SR


@pytest.mark.parametrize("col", [0, 3, 6, 9, 12, 15])
def test_itd_ild_stimuli_delay_matches_woodworth(tmp_path, col):
    az = cell_angles_deg(16, 60.0)[col]
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,set.audio.pan_law,set.encoder.timbre\n"
                             f"b,visual-system,{az:.4f},-15,1,itd_ild,harmonic\n")
    run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
    x = steady(sf.read(str(tmp_path / "o" / "b.wav"))[0], ms=100)
    # woodworth_itd_s > 0: the left ear hears it later, left(t) = right(t - itd): the
    # cross-correlation sum_n left[n + k] right[n] peaks at k = itd
    assert woodworth_lag(x) == pytest.approx(float(woodworth_itd_s(az)), abs=20e-6)
    assert (rms_db(x[:, 1]) > rms_db(x[:, 0])) == (az > 0)


def test_scene_and_grid_file_trials_render_through_the_pipeline(tmp_path):
    import shutil
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    shutil.copy(root / "samples" / "scenes" / "street.toml", tmp_path / "street.toml")
    d = np.full((15, 16), np.inf, np.float32)
    d[3, 12] = 1.0
    DepthGrid(d, np.ones_like(d), 60.0, 45.0).save(tmp_path / "one.npz")
    trials = table(tmp_path, "trial_id,preset,scene,grid,duration_s\ns,visual-system,street.toml,,1.5\n"
                             "g,visual-system,,one.npz,0.5\n")
    run_batch(trials, Options(out_dir=tmp_path / "o", subtype="PCM_24"), progress="none")
    s, g = manifest(tmp_path / "o")
    assert s["kind"] == "scene" and s["input"].endswith("street.toml")
    assert sf.info(str(tmp_path / "o" / "s.wav")).subtype == "PCM_24"
    assert sf.info(str(tmp_path / "o" / "s.wav")).duration == pytest.approx(1.5)
    x = steady(read(tmp_path / "o", g))
    assert dominant_freq(x.sum(axis=1), SR) == pytest.approx(row_frequencies(TonalParams(), 15)[3], rel=0.003)
    side = json.loads((tmp_path / "o" / "s.json").read_text())
    assert side["input"]["kind"] == "scene" and len(side["input"]["sha256"]) == 64


def test_bench_stimuli_smoke():
    from sonify.bench.stimuli import bench_stimuli

    r = bench_stimuli(limit=4)
    assert r["sonify_stimuli_per_s_1_job"] > 0 and r["sonify_stimuli_per_s_2_jobs"] > 0
    assert r["slab_stimuli_per_s"] is None or r["slab_stimuli_per_s"] > 0


def test_a_killed_runs_temporary_files_are_removed_and_one_batch_writes_a_folder(tmp_path):
    import fcntl

    from sonify.experiments.stimuli import LOCK_NAME

    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m\na,visual-system,2,0,1\n")
    out = tmp_path / "o"
    out.mkdir()
    (out / ".a.wav.k3j2h1.tmp").write_bytes(b"half a wav")
    (out / ".someone-else.tmp").write_bytes(b"not ours")
    run_batch(trials, Options(out_dir=out), progress="none")
    assert not (out / ".a.wav.k3j2h1.tmp").exists() and (out / ".someone-else.tmp").exists()
    with open(out / LOCK_NAME, "a+") as f:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(InputError, match="another sonify stimuli run is writing to this folder"):
            run_batch(trials, Options(out_dir=out), progress="none")


def test_moving_rows_renders_nothing_and_the_manifest_follows_the_table(tmp_path):
    a = "a,visual-system,2,0,1\n"
    b = "b,visual-system,2,0,2\n"
    head = "trial_id,preset,azimuth_deg,elevation_deg,distance_m\n"
    opts = Options(out_dir=tmp_path / "o")
    run_batch(table(tmp_path, head + a + b), opts, progress="none")
    res = run_batch(table(tmp_path, head + b + a), opts, progress="none")
    assert res.rendered == 0
    assert [(r["trial_id"], r["row"]) for r in manifest(tmp_path / "o")] == [("b", "1"), ("a", "2")]
