"""The front end's PNG: four panels side by side plus a legend, written atomically."""

from __future__ import annotations

import cv2

from sonify.params import build
from sonify.stereo.frontend import FrontEnd, FrontEndParams
from sonify.stereo.sources import StereoFrame
from sonify.stereo.visualize import render_panels, save_png

from _stereo_data import SCENES, rendered


def test_png_panels(tmp_path):
    r = rendered("hole")
    cam = SCENES["hole"].camera
    fe = FrontEnd(build(FrontEndParams, {"max_range_m": 8.0}, "t"), r.calibration, 12, 16, cam.height_m, cam.pitch_deg)
    res = fe.process_full(StereoFrame(r.left, r.right, 0.5, "hole"))
    img = render_panels(res)
    h, w = res.left.shape
    assert img.ndim == 3 and img.shape[1] >= 4 * w and img.shape[0] > h
    p = tmp_path / "grid.png"
    save_png(res, p)
    back = cv2.imread(str(p))
    assert back is not None and back.shape == img.shape
    assert not list(tmp_path.glob("*.tmp"))
    # not colour alone: the grid panel carries text, so it is not uniform in any cell row
    grid_panel = img[26:26 + h, -w:]
    assert (grid_panel.std(axis=(0, 1)) > 10).all()
