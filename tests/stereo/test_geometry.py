"""Geometry: disparity ↔ metres at the matching scale, the ground plane of a camera pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sonify.stereo.calibration import short_calibration
from sonify.stereo.geometry import MatchGeometry, down_vector, plane_pose


@pytest.mark.parametrize("scale", [1.0, 0.5, 0.25])
def test_depth_independent_of_match_scale(scale):
    cal = short_calibration(994.978, 0.193001, (741, 500), doffs=31.086)
    geo = MatchGeometry.from_calibration(cal, round(741 * scale), round(500 * scale))
    d_full = 40.0
    d_match = d_full * geo.sx
    z = float(geo.depth(d_match))
    assert z == pytest.approx(994.978 * 0.193001 / (40 + 31.086), rel=2e-3)
    assert float(geo.disparity_of_depth(z)) == pytest.approx(d_match, rel=1e-6)


def test_infinite_and_nan():
    geo = MatchGeometry.from_calibration(short_calibration(500.0, 0.1, (640, 480)), 320, 240)
    z = geo.depth(np.array([0.0, np.nan, 5.0]))
    assert np.isinf(z[0]) and np.isnan(z[1]) and z[2] == pytest.approx(250 * 0.1 / 5.0)
    assert geo.effective_of_depth(math.inf) == 0.0


@pytest.mark.parametrize("h, pitch, roll", [(1.2, 10.0, 0.0), (1.0, 25.0, 5.0), (0.1, 5.0, -12.0), (1.7, -3.0, 20.0)])
def test_ground_plane_pose_round_trip(h, pitch, roll):
    geo = MatchGeometry.from_calibration(short_calibration(554.0, 0.063, (640, 480)), 320, 240)
    abc = geo.ground_plane(h, pitch, roll)
    hh, pp, rr = plane_pose(geo, abc)
    assert (float(hh), float(pp), float(rr)) == pytest.approx((h, pitch, roll), abs=1e-6)


def test_ground_plane_matches_ray_geometry():
    """A ground pixel's effective disparity from the plane equals f·B/Z of the ray's ground hit."""
    geo = MatchGeometry.from_calibration(short_calibration(554.0, 0.063, (640, 480)), 320, 240)
    h, pitch = 1.2, 10.0
    a, b, c = geo.ground_plane(h, pitch)
    v = 200.0
    yn = (v - geo.cy) / geo.fy
    z = h / (yn * math.cos(math.radians(pitch)) + math.sin(math.radians(pitch)))
    assert a == 0.0 and b * (v - geo.cy) + c == pytest.approx(geo.fb / z)
    assert b == pytest.approx(0.063 * math.cos(math.radians(pitch)) / h * geo.fx / geo.fy)   # docs/architecture.md: B·cos(p)/h


def test_wall_is_not_a_ground_pose():
    geo = MatchGeometry.from_calibration(short_calibration(554.0, 0.063, (640, 480)), 320, 240)
    wall = np.array([0.0, 0.0, geo.fb / 3.0])          # constant disparity: a frontal wall 3 m ahead
    h, p, r = plane_pose(geo, wall)
    assert np.isnan(h) or abs(float(p)) > 80


def test_down_vector_unit():
    n = down_vector(10.0, 5.0)
    assert np.linalg.norm(n) == pytest.approx(1.0)
