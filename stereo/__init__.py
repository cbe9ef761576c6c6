"""The stereo-depth front end: calibrated stereo pairs -> metres -> coarse DepthGrid."""
