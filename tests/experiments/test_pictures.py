"""Pictures of trials: the per-trial PNG, the contact sheet, the voices as text."""

import re

import cv2
import numpy as np
import pytest

from sonify.experiments.batch import load_trials, run_batch
from sonify.experiments.pictures import middle_snapshot, voice_lines
from sonify.experiments.prepare import Options, prepare
from sonify.render.picture import note_name

from experiments.stimtools import manifest, table


def test_png_and_contact_sheet(tmp_path):
    trials, _ = load_trials(None, "visual-system-horizontal", 3)
    run_batch(trials, Options(out_dir=tmp_path / "o", png=True), progress="none", sheet=tmp_path / "sheet.png")
    for t in trials:
        img = cv2.imread(str(tmp_path / "o" / f"{t.trial_id}.png"))
        assert img is not None and img.shape[0] > 300
    sheet = cv2.imread(str(tmp_path / "sheet.png"))
    assert sheet is not None and sheet.shape[1] >= 4 * 480
    assert manifest(tmp_path / "o")[0]["png"] == "horiz-001.png"


def test_contact_sheets_paginate(tmp_path):
    from sonify.experiments.pictures import SHEET_PAGE, sheet_pages, write_sheet

    assert SHEET_PAGE == 25
    p = tmp_path / "s.png"
    assert sheet_pages(p, 25) == [p] and [q.name for q in sheet_pages(p, 200)][::7] == ["s-p01.png", "s-p08.png"]
    assert len(sheet_pages(p, 200)) == 8 and len(sheet_pages(p, 26)) == 2
    trials, _ = load_trials(None, "visual-system-horizontal", 5)
    preps = [prepare(t, Options(out_dir=tmp_path)) for t in trials]
    pages = write_sheet(preps, p, "five", per_page=2)
    assert [q.name for q in pages] == ["s-p01.png", "s-p02.png", "s-p03.png"] and not p.exists()
    imgs = [cv2.imread(str(q)) for q in pages]
    one = cv2.imread(str(write_sheet(preps[:1], tmp_path / "one.png", "one")[0]))
    assert all(im is not None and im.shape == imgs[0].shape for im in imgs)  # a page: one row of 4 tiles
    assert imgs[0].shape[0] == one.shape[0]
    # a batch of 26 trials: 2 pages, announced in one line
    import io

    trials, _ = load_trials(None, "visual-system-combined", 26)
    err = io.StringIO()
    run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none", sheet=tmp_path / "b.png", stream=err)
    assert err.getvalue().splitlines()[-1] == "contact sheet: 2 pages b-p01.png .. b-p02.png (25 trials a page)"
    assert cv2.imread(str(tmp_path / "b-p02.png")).shape[0] < cv2.imread(str(tmp_path / "b-p01.png")).shape[0]


@pytest.mark.parametrize("freq, name", [(440.0, "A4"), (261.6256, "C4"), (27.5, "A0"), (4186.0, "C8"),
                                        (466.16, "A#4"), (452.0, "A4"), (453.5, "A#4"), (65.406, "C2")])
def test_note_names_of_frequencies(freq, name):
    assert note_name(freq) == name


def test_voice_lines_say_cell_pitch_side_and_level(tmp_path):
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m\n"
                             "near,visual-system,2.067,0,0.3\nfar,visual-system,-28.425,21.136,3\n")
    near, far = (prepare(t, Options(out_dir=tmp_path)) for t in trials)
    (_, cues), = middle_snapshot(near)
    (line,) = voice_lines(near, cues)
    # row 7 of 15 plays E4 (329.6 Hz); column 8 is right of centre; the nearest voice at the reference
    assert line.startswith("cell 7,8: E4 329.6 Hz, azimuth +2.1 deg (L ")
    left, right = map(float, re.search(r"\(L ([0-9.]+) R ([0-9.]+)\)", line).groups())
    assert 0.5 < left < right < 0.8  # a little right of centre, the constant-power law's gains
    # per ear, the peak of the voice's sine: the reference (-12 dBFS) times the pan gain
    peak_l, peak_r = map(float, re.search(r"peak L (-[0-9.]+) R (-[0-9.]+) dBFS$", line).groups())
    assert peak_l == pytest.approx(-12 + 20 * np.log10(left), abs=0.06)
    assert peak_r == pytest.approx(-12 + 20 * np.log10(right), abs=0.06)
    (_, cues), = middle_snapshot(far)
    (line,) = voice_lines(far, cues)
    # top-left cell: row 0 plays G6 (1568.0 Hz); 3 m is 17.2 dB under the reference (the level law)
    assert line.startswith("cell 0,0: G6 1568.0 Hz, azimuth -28.4 deg")
    left, right = map(float, re.search(r"\(L ([0-9.]+) R ([0-9.]+)\)", line).groups())
    peak_l, peak_r = map(float, re.search(r"peak L (-[0-9.]+) R (-[0-9.]+) dBFS$", line).groups())
    assert peak_l == pytest.approx(-29.2 + 20 * np.log10(left), abs=0.06) and peak_l > peak_r


def test_voice_lines_of_a_belt_pattern_give_each_motors_duty(tmp_path):
    (t,) = table(tmp_path, "trial_id,preset,belt_pattern,distance_m\nb,varde-belt,left,2.5\n")
    p = prepare(t, Options(out_dir=tmp_path))
    (_, cues), = middle_snapshot(p)
    lines = voice_lines(p, cues)
    # free on the left: the left motors at the 2.5 m band's 75 %, the right ones off
    assert lines[0] == "belt (linear): motor 0 75 %, motor 1 75 %, motor 2 0 %, motor 3 0 %"
    assert lines[-1] == "no voices"


def test_a_caption_gives_the_azimuth_and_gains_the_sound_plays_at_not_its_cells_centre(tmp_path):
    """0 deg on visual-system's 16 columns is column 8, centred at +2.07 deg; the stimulus plays
    at 0 deg (placement), so the caption says +0.0 deg with equal gains, as the WAV's two channels are."""
    import soundfile as sf

    from sonify.experiments.batch import run_batch

    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m\nz,visual-system,0,0,1\n")
    p = prepare(trials[0], Options(out_dir=tmp_path))
    (_, cues), = middle_snapshot(p)
    (line,) = voice_lines(p, cues)
    assert line.startswith("cell 7,8: E4 329.6 Hz, azimuth +0.0 deg (L 0.71 R 0.71)"), line
    peak_l, peak_r = map(float, re.search(r"peak L (-[0-9.]+) R (-[0-9.]+) dBFS$", line).groups())
    res = run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
    x, _ = sf.read(str(tmp_path / "o" / "z.wav"))
    steady = np.abs(x[len(x) // 4: 3 * len(x) // 4]).max(axis=0)
    assert not res.failures and peak_l == peak_r
    assert 20 * np.log10(steady) == pytest.approx([peak_l, peak_r], abs=0.2)  # what plays, per ear
