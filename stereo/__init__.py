"""sonify's stereo-depth front end: calibrated stereo pairs → metres → coarse DepthGrid.

What ``sonify.inputs`` / ``sonify.cli`` call::

    from sonify.stereo import frontend_from_preset, load_calibration, open_source, open_pair, calibrate, save_png

    cal = load_calibration("calib.json")                  # or source.calibration (scenes, recordings)
    fe = frontend_from_preset(preset_dict, cal, where="presets/x.toml")   # [frontend] [grid] [camera]
    for frame in open_source("pairs:DIR", fps=10.0):      # or open_pair(left, right)
        grid = fe.process(frame)                          # sonify.grid.DepthGrid (masks["hole"])
        save_png(fe.last, "grid.png")                     # left | depth | ground | grid + legend

    cal = calibrate(left_paths, right_paths, pattern=(9, 6), square_mm=25.0); cal.save("calib.json")

    from sonify.stereo.bench import bench_frontend               # `sonify bench`: a dict (json-able)

Imports only the leaves sonify.grid, sonify.scene, sonify.params, sonify.errors (+ numpy, scipy, cv2).
"""

from sonify.stereo.calibration import Calibration, calibrate, load_calibration, short_calibration
from sonify.stereo.frontend import FrontEnd, FrontEndParams, FrontEndResult, frontend_from_preset
from sonify.stereo.sources import (CameraSource, DirectorySource, PairSource, RecordingWriter, StereoFrame,
                            SyntheticSource, VideoSource, open_pair, open_recording, open_source)
from sonify.stereo.visualize import render_panels, save_png

__all__ = ["Calibration", "calibrate", "load_calibration", "short_calibration", "FrontEnd", "FrontEndParams",
           "FrontEndResult", "frontend_from_preset", "CameraSource", "DirectorySource", "PairSource",
           "RecordingWriter", "StereoFrame", "SyntheticSource", "VideoSource", "open_pair", "open_recording",
           "open_source", "render_panels", "save_png"]
