"""The stereo front end a preset asks for, and the calibration it runs with.

Dependency direction: -> ``sonify.pipeline`` (Resolved), ``sonify.stereo`` (imported when a
stereo input is opened: it pulls in OpenCV), the contracts.
"""

from __future__ import annotations

from typing import Any

from sonify.errors import InputError
from sonify.params import to_table
from sonify.pipeline import Resolved


def stereo_frontend(resolved: Resolved, calibration: Any, mounting: tuple[float, float] | None = None):
    """The preset's stereo front end ([frontend], [grid] rows/cols, [camera] mounting prior)."""
    from sonify import stereo

    frontend = resolved.preset.section("frontend")
    # [grid] min_height_m (LeChal's 15 cm) means the same for stereo as for scenes: anything lower
    # above the ground plane is ground.
    tolerance = frontend.get("ground_tolerance_m", stereo.FrontEndParams().ground_tolerance_m)
    if isinstance(tolerance, (int, float)) and resolved.grid.min_height_m > tolerance:
        frontend["ground_tolerance_m"] = resolved.grid.min_height_m
    tables = {"frontend": frontend, "grid": to_table(resolved.grid), "camera": to_table(resolved.camera)}
    return stereo.frontend_from_preset(tables, calibration, where=resolved.preset.origin, mounting=mounting)


def calibration_for(source: Any, calib: str | None, spec: str):
    """The calibration of a stereo input: ``--calib`` if given, else the source's own (a
    recording carries one); neither is a user error (one line, naming the input)."""
    from sonify import stereo

    if calib is not None:
        return stereo.load_calibration(calib)
    if getattr(source, "calibration", None) is not None:
        return source.calibration
    raise InputError(f"{spec}: a stereo input needs --calib CALIB.json (focal length and baseline)")
