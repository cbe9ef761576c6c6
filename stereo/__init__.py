"""sonify's stereo-depth front end: calibrated stereo pairs → metres → coarse DepthGrid.

Public API (what ``sonify.pipeline`` / ``sonify.cli`` call)::

    from stereo import (FrontEnd, FrontEndParams, frontend_from_preset, load_calibration, calibrate,
                        open_source, open_pair, save_png, StereoFrame)

Imports only the leaves sonify.grid, sonify.scene, sonify.params, sonify.errors (+ numpy, scipy, cv2).
"""

from stereo.calibration import Calibration, calibrate, load_calibration, short_calibration
from stereo.frontend import FrontEnd, FrontEndParams, FrontEndResult, frontend_from_preset
from stereo.sources import (CameraSource, DirectorySource, PairSource, RecordingWriter, StereoFrame,
                            SyntheticSource, VideoSource, open_pair, open_recording, open_source)
from stereo.visualize import render_panels, save_png

__all__ = ["Calibration", "calibrate", "load_calibration", "short_calibration", "FrontEnd", "FrontEndParams",
           "FrontEndResult", "frontend_from_preset", "CameraSource", "DirectorySource", "PairSource",
           "RecordingWriter", "StereoFrame", "SyntheticSource", "VideoSource", "open_pair", "open_recording",
           "open_source", "render_panels", "save_png"]
