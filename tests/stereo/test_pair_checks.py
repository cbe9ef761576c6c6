"""Wrong stereo pairs are refused with one line (exit 2), never turned into a plausible grid:
the same image twice, and the two cameras swapped (the shipped street pair and Middlebury's
Motorcycle, which scikit-image ships)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from sonify.errors import InputError
from sonify.params import build
from sonify.stereo.calibration import load_calibration, short_calibration
from sonify.stereo.frontend import FrontEnd, FrontEndParams
from sonify.stereo.sources import StereoFrame

SAMPLES = Path(__file__).resolve().parents[2] / "samples" / "stereo"


def street():
    return (cv2.imread(str(SAMPLES / "street_left.png")), cv2.imread(str(SAMPLES / "street_right.png")),
            load_calibration(SAMPLES / "street_calib.json"))


def motorcycle():
    skdata = pytest.importorskip("skimage.data")
    left, right, _ = skdata.stereo_motorcycle()
    cal = short_calibration(994.978, 0.193001, (741, 500), doffs=31.086)
    return cv2.cvtColor(left, cv2.COLOR_RGB2BGR), cv2.cvtColor(right, cv2.COLOR_RGB2BGR), cal


@pytest.mark.parametrize("pair", [street, motorcycle])
def test_the_right_way_round_passes_swapped_and_identical_are_refused(pair):
    left, right, cal = pair()
    fe = lambda: FrontEnd(build(FrontEndParams, {"max_range_m": 10.0}, "test"), cal, 12, 16, 1.2, 10.0)  # noqa: E731
    fe().process(StereoFrame(left, right, 0.0, "pair"))               # as given: fine
    with pytest.raises(InputError, match=r"^swapped: the left and right images look swapped .*give the left"):
        fe().process(StereoFrame(right, left, 0.0, "swapped"))
    with pytest.raises(InputError, match=r"^same: the left and right images are the same picture"):
        fe().process(StereoFrame(left, left.copy(), 0.0, "same"))


def test_the_cli_refuses_a_swapped_pair_in_one_line_and_writes_nothing(tmp_path, run_cli):
    code, out, err = run_cli("grid", "--left", SAMPLES / "street_right.png", "--right", SAMPLES / "street_left.png",
                             "--calib", SAMPLES / "street_calib.json", "-o", tmp_path / "g.npz")
    assert code == 2 and err.count("\n") == 1 and "look swapped" in err, err
    assert not any(tmp_path.iterdir())
    code, out, err = run_cli("grid", "--left", SAMPLES / "street_left.png", "--right", SAMPLES / "street_left.png",
                             "--calib", SAMPLES / "street_calib.json", "-o", tmp_path / "g.npz")
    assert code == 2 and "same picture" in err and not any(tmp_path.iterdir())


def test_only_the_first_frame_pays_for_the_orientation_check():
    left, right, cal = street()
    fe = FrontEnd(build(FrontEndParams, {"max_range_m": 10.0}, "test"), cal, 12, 16, 1.2, 10.0)
    fe.process(StereoFrame(left, right, 0.0, "a"))
    fe.process(StereoFrame(right, left, 0.1, "b"))  # later frames are not re-checked (the cost is one match)
    assert fe._orientation_ok
