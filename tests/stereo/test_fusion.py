"""Fusion: depth image and single-beam range readings merged per cell, preferred source first."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.stereo.fusion import beam_cells, fuse, fuse_depth_image, fuse_range, grid_from_depth_image

NAN, INF = math.nan, math.inf


def grid(values, conf=None):
    d = np.array(values, np.float32)
    c = np.ones_like(d) if conf is None else np.array(conf, np.float32)
    return DepthGrid(distance=d, confidence=c, hfov_deg=60.0, vfov_deg=45.0, t=1.0, max_range_m=8.0)


def test_preferred_valid_readings_win_per_cell():
    a = grid([[1.0, NAN, INF, NAN]])
    b = grid([[2.0, 3.0, 1.5, NAN]])
    f = fuse(a, b, prefer="primary")
    assert np.array_equal(f.distance, np.array([[1.0, 3.0, INF, NAN]], np.float32), equal_nan=True)
    g = fuse(a, b, prefer="secondary")
    assert np.array_equal(g.distance, np.array([[2.0, 3.0, 1.5, NAN]], np.float32), equal_nan=True)
    n = fuse(a, b, rule="nearest")
    assert np.array_equal(n.distance, np.array([[1.0, 3.0, 1.5, NAN]], np.float32), equal_nan=True)
    assert f.t == 1.0 and f.hfov_deg == 60.0


def test_unknown_stays_unknown_never_free():
    a = grid([[NAN, NAN]])
    b = grid([[NAN, 2.0]])
    f = fuse(a, b)
    assert np.isnan(f.distance[0, 0]) and f.distance[0, 1] == 2.0


def test_hole_masks_are_kept():
    a = DepthGrid(distance=np.array([[1.0, 2.0]], np.float32), confidence=np.ones((1, 2), np.float32),
                  hfov_deg=60, vfov_deg=45, masks={"hole": np.array([[True, False]])})
    f = fuse(a, grid([[0.5, NAN]]), prefer="secondary")
    assert f.mask("hole").tolist() == [[True, False]]


def test_depth_image_reduced_to_cells():
    like = grid(np.full((2, 2), NAN))
    z = np.full((40, 40), 5.0)
    z[:20, :20] = 0.0                              # no readings: unknown
    z[:20, 20:] = 20.0                             # beyond range: free
    z[20:, :20][:3] = 1.0                          # a near object in 15 % of the cell: its depth wins
    g = grid_from_depth_image(z, like)
    assert np.isnan(g.distance[0, 0]) and np.isposinf(g.distance[0, 1])
    assert g.distance[1, 0] == pytest.approx(1.0, abs=0.01) and g.distance[1, 1] == pytest.approx(5.0, abs=0.01)
    fused = fuse_depth_image(grid([[NAN, 3.0], [NAN, NAN]]), z, prefer="stereo")
    assert np.isnan(fused.distance[0, 0]) and fused.distance[0, 1] == 3.0 and fused.distance[1, 0] == pytest.approx(1.0, abs=0.01)


def test_sonar_beam_cells_and_reading():
    g = grid(np.full((12, 16), INF))
    cells = beam_cells(g, 0.0, 0.0, 20.0)
    assert cells[5:7, 7:9].all() and not cells[:, 0].any() and not cells[0].any()
    f = fuse_range(g, 1.2, beam_deg=20.0, prefer="range")
    assert np.all(f.distance[cells] == pytest.approx(1.2)) and np.all(np.isposinf(f.distance[~cells]))
    s = fuse_range(g, 1.2, beam_deg=20.0, prefer="stereo")      # stereo says free: stereo wins
    assert np.all(np.isposinf(s.distance))
    u = fuse_range(grid(np.full((12, 16), NAN)), None, beam_deg=20.0)   # no echo fills unknown beam cells as free
    assert np.all(np.isposinf(u.distance[cells])) and np.all(np.isnan(u.distance[~cells]))
    far = fuse_range(grid(np.full((12, 16), NAN)), 6.0, beam_deg=20.0, sensor_max_m=5.0)
    assert np.all(np.isposinf(far.distance[cells]))


def test_bad_fusion_arguments():
    with pytest.raises(ParameterError):
        fuse(grid([[1.0]]), grid([[1.0, 2.0]]))
    with pytest.raises(ParameterError):
        fuse(grid([[1.0]]), grid([[1.0]]), rule="average")
    with pytest.raises(ParameterError):
        fuse_range(grid([[1.0]]), -1.0)
    with pytest.raises(ParameterError):
        fuse_depth_image(grid([[1.0]]), np.zeros((4, 4)), prefer="x")
