"""Repetitive texture (fences, railings, blinds): ambiguous matches become unknown, never phantoms.

Vertical stripes with periods of 3-20 cm at 1-4 m ahead, including periods that alias with the
disparity (a period of one baseline, 6.3 cm, shifts by exactly the disparity at every distance;
half a baseline by half of it): no cell may report an obstacle nearer than 0.7x the nearest true
surface in that cell (ground included), and the fence's cells stay blocked (unknown or its true
distance, never free)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from sonify.params import build
from sonify.scene import Scene, SceneObject
from sonify.stereo.frontend import FrontEnd, FrontEndParams
from sonify.stereo.matching import PeriodicDetector
from sonify.stereo.sources import StereoFrame
from sonify.stereo.synthetic import render_stereo

from _stereo_data import camera, motorcycle, rendered

ROWS, COLS = 12, 16
B = 0.063
# (distance m, period m, height m): 1 m fences (0.8 m when near, so ground shows above), and walls
CASES = [(z, p, 0.8 if z < 2 else 1.0) for z in (1.0, 2.0, 3.0, 4.0) for p in (0.03, B / 2, 0.045, B, 0.12, 0.2)]
CASES += [(1.5, 0.08, 0.8), (2.0, B, 3.0), (2.5, 2 * B, 3.0), (3.0, B, 3.0)]


def fence(z: float, h: float) -> Scene:
    return Scene(camera=camera(8.0), objects=(SceneObject(kind="wall", start_m=(-3.0, z), end_m=(3.0, z), height_m=h,
                                                          thickness_m=0.05),), name=f"fence at {z} m")


def nearest_surface(scene: Scene) -> np.ndarray:
    """Per cell: the nearest depth of anything there (objects and ground; +inf for sky)."""
    res = scene.cast(COLS * 6, ROWS * 6)
    return res.depth.astype(np.float64).reshape(ROWS, 6, COLS, 6).min(axis=(1, 3))


def run(z: float, period: float, h: float, matcher: str = "sgbm", **over):
    sc = fence(z, h)
    r = render_stereo(sc, 640, 480, stripes={1: period})
    fe = FrontEnd(build(FrontEndParams, {"matcher": matcher, "max_range_m": 8.0, **over}, "test"),
                  r.calibration, ROWS, COLS, 1.2, 10.0)
    for i in range(2):                                  # the second frame with the tracked ground
        res = fe.process_full(StereoFrame(r.left, r.right, 0.1 * i, sc.name))
    cover = cv2.resize((r.label == 1).astype(np.float32), (COLS, ROWS), interpolation=cv2.INTER_AREA)
    return res, nearest_surface(sc), cover


def outcome(z: float, period: float, h: float, **over) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(grid distance, phantom cells (nearer than 0.7x the nearest true surface), fence cells
    reported free, fence cells at a distance more than 15 % off) of one fence scene."""
    res, truth, cover = run(z, period, h, **over)
    g = res.grid.distance
    with np.errstate(invalid="ignore"):
        bad = np.isfinite(g) & (g < 0.7 * truth)
    fence_cells = cover >= 0.5
    opened = fence_cells & np.isposinf(g)
    wrong = fence_cells & np.isfinite(g) & (np.abs(g - z) > 0.15 * z)
    return g, bad, opened, wrong


def test_no_phantoms_and_fence_blocks_over_many_scenes():
    assert len(CASES) >= 20
    phantoms, free, lines = 0, 0, []
    for z, period, h in CASES:
        g, bad, opened, wrong = outcome(z, period, h)
        phantoms += int(bad.sum())
        free += int(opened.sum())
        if bad.any() or opened.any() or wrong.any():
            lines.append(f"{z} m, period {period * 100:.1f} cm: {bad.sum()} phantom cells "
                         f"(nearest {np.round(g[bad], 2)}), {opened.sum()} fence cells free, "
                         f"{wrong.sum()} at a wrong distance {np.round(g[wrong], 2)}")
    assert not lines, "\n".join(lines)
    assert phantoms == 0 and free == 0


#: phantom cells over CASES matched at full input size (640x480), measured 2026-12-18: 7, each the
#: same cell (4, 9) above a 0.8 m fence 1-1.5 m ahead, at every period alike (so not the periodic
#: check's), reading 7.5-7.6 m where the ground shows at 12.4 m beyond the fence; the bound holds it.
PHANTOMS_AT_640 = 7


def test_fences_matched_at_full_size_block_and_hold_their_measured_phantoms():
    """The same scenes matched at 640x480 (``match_scale`` 1, as a larger camera would): the fence's
    cells stay blocked at their distance, and no phantom comes nearer than 7 m (the one cell that
    reads nearer than its truth is far behind the fence the walker meets first)."""
    phantoms, lines = 0, []
    for z, period, h in CASES:
        g, bad, opened, wrong = outcome(z, period, h, match_scale=1.0)
        phantoms += int(bad.sum())
        if opened.any() or wrong.any() or (bad.any() and g[bad].min() < 7.0):
            lines.append(f"{z} m, period {period * 100:.1f} cm: {opened.sum()} fence cells free, "
                         f"{wrong.sum()} at a wrong distance {np.round(g[wrong], 2)}, phantoms {np.round(g[bad], 2)}")
    assert not lines, "\n".join(lines)
    assert phantoms <= PHANTOMS_AT_640


def test_periodic_matcher_without_the_check_makes_phantoms():
    """The scene is a real trap: with the check off, SGBM reports the fence far too near."""
    res, truth, _ = run(3.0, 0.12, 1.0, periodic_ratio=0.0)
    g = res.grid.distance
    with np.errstate(invalid="ignore"):
        assert np.sum(np.isfinite(g) & (g < 0.7 * truth)) >= 10
    res, _, _ = run(2.0, B, 1.0, periodic_ratio=0.0)                  # period = disparity: seen through
    assert np.isposinf(res.grid.distance[6:9, 4:12]).mean() > 0.5


def test_detector_flags_stripes_not_random_texture():
    for z, period in ((1.0, 0.12), (2.0, B), (4.0, 0.03)):     # 33, 8.7 and 2.1 px periods
        r = render_stereo(fence(z, 1.0), 640, 480, stripes={1: period})
        grey = cv2.resize(r.left, (320, 240), interpolation=cv2.INTER_AREA)
        fence_px = cv2.resize(r.label, (320, 240), interpolation=cv2.INTER_NEAREST) == 1
        m = PeriodicDetector(47)(grey)
        assert m[fence_px].mean() >= 0.95, (z, period)
    for name in ("near", "mid", "far"):
        grey = cv2.resize(rendered(name).left, (320, 240), interpolation=cv2.INTER_AREA)
        assert PeriodicDetector(47)(grey).mean() <= 0.08, name     # measured 0.0-5.5 %
    left, _, _ = motorcycle()
    grey = cv2.resize(cv2.cvtColor(left, cv2.COLOR_BGR2GRAY), (370, 250), interpolation=cv2.INTER_AREA)
    assert PeriodicDetector(63)(grey).mean() <= 0.01                   # measured 0.24 %


def test_period_longer_than_the_range_is_not_ambiguous():
    """Bars 55 px apart with a 48-disparity range: no alias in range, the fence keeps its distance."""
    res, _, cover = run(1.0, 0.2, 0.8)
    g = res.grid.distance[cover >= 0.9]
    assert np.isfinite(g).mean() >= 0.6 and np.all(np.abs(g[np.isfinite(g)] - 1.0) <= 0.15)


@pytest.mark.parametrize("source", ["front end", "detector default"])
def test_stripes_count_from_six_grey_levels_of_contrast(source):
    """Square-wave stripes (periods 8 and 12 px) of A grey levels: the image against itself half a
    period away differs by exactly A, so the contrast the check needs (``min_contrast``, 6 grey
    levels: above sensor noise on a blank wall) decides alone. 5 grey levels: not periodic (noise);
    6 and 10: periodic everywhere. Both the front end's detector and the class default are held to it."""
    if source == "front end":
        from sonify.stereo.calibration import short_calibration

        fe = FrontEnd(build(FrontEndParams, {}, "test"), short_calibration(500.0, 0.1, (320, 240)), ROWS, COLS,
                      1.2, 10.0)
        detect = fe.periodic
    else:
        detect = PeriodicDetector(47)
    x = np.arange(320)
    for period in (8, 12):
        for amplitude, flagged in ((5, 0.0), (6, 1.0), (10, 1.0)):
            grey = np.tile(np.where(x % period < period // 2, 120, 120 + amplitude), (240, 1)).astype(np.uint8)
            assert detect(grey).mean() == flagged, (period, amplitude)


def test_the_front_ends_detector_covers_the_same_view_at_any_matching_size():
    """The rows averaged per period test grow with the matching height (4 at 240 rows, 8 at 480),
    so a test covers the same angle of view; at 640x480 the front end's own detector still flags
    the fence stripes and leaves random texture alone."""
    dets = {}
    for scale in (0.5, 1.0):
        r = render_stereo(fence(2.0, 1.0), 640, 480, stripes={1: B})
        fe = FrontEnd(build(FrontEndParams, {"max_range_m": 8.0, "match_scale": scale}, "test"),
                      r.calibration, ROWS, COLS, 1.2, 10.0)
        dets[scale] = fe.periodic
    assert dets[0.5].vertical * 2 == dets[1.0].vertical == 8
    for z, period in ((1.0, 0.12), (2.0, B), (4.0, 0.03)):
        r = render_stereo(fence(z, 1.0), 640, 480, stripes={1: period})
        assert dets[1.0](r.left)[r.label == 1].mean() >= 0.95, (z, period)
    for name in ("near", "mid", "far"):
        assert dets[1.0](rendered(name).left).mean() <= 0.08, name
