"""Pictures of trials: the per-trial PNG, the contact sheet, the voices as text."""

import cv2

from sonify.experiments.batch import load_trials, run_batch
from sonify.experiments.prepare import Options

from experiments.stimtools import manifest


def test_png_and_contact_sheet(tmp_path):
    trials, _ = load_trials(None, "visual-system-horizontal", 3)
    run_batch(trials, Options(out_dir=tmp_path / "o", png=True), progress="none", sheet=tmp_path / "sheet.png")
    for t in trials:
        img = cv2.imread(str(tmp_path / "o" / f"{t.trial_id}.png"))
        assert img is not None and img.shape[0] > 300
    sheet = cv2.imread(str(tmp_path / "sheet.png"))
    assert sheet is not None and sheet.shape[1] >= 4 * 480
    assert manifest(tmp_path / "o")[0]["png"] == "horiz-001.png"
