"""Ground plane: RANSAC with the mounting prior on exact synthetic disparities (no matcher), so each
behaviour is tested on its own: a frontal wall is never the ground, the lowest surface wins,
roll is handled, the plane is tracked and held, holes are flagged."""

from __future__ import annotations


import numpy as np
import pytest

from sonify.stereo.calibration import short_calibration
from sonify.stereo.geometry import MatchGeometry
from sonify.stereo.ground import GroundSettings, GroundTracker

W, H = 320, 240
GEO = MatchGeometry.from_calibration(short_calibration(277.0, 0.063, (W, H)), W, H)


def plane_image(h=1.2, pitch=10.0, roll=0.0):
    a, b, c = GEO.ground_plane(h, pitch, roll)
    u = np.arange(W) - GEO.cx
    v = np.arange(H) - GEO.cy
    return (a * u[None, :] + b * v[:, None] + c).astype(np.float32)


def noisy(D, sigma=0.05, seed=0):
    return (D + np.random.default_rng(seed).normal(0, sigma, D.shape)).astype(np.float32)


def tracker(h=1.2, pitch=10.0, **kw):
    return GroundTracker(GEO, GroundSettings(**kw), h, pitch)


@pytest.mark.parametrize("h, pitch, roll", [(1.2, 10.0, 0.0), (1.0, 15.0, 6.0), (1.2, 4.0, -10.0)])
def test_finds_the_ground(h, pitch, roll):
    D = noisy(plane_image(h, pitch, roll))
    valid = D > 0.3
    g = tracker(1.2, 10.0).fit(D, valid)
    assert g.plane is not None and g.source == "fit"
    assert (g.height_m, g.pitch_deg, g.roll_deg) == pytest.approx((h, pitch, roll), abs=0.05 * h + 0.5)
    assert g.ground[valid].mean() > 0.97 and not g.hole.any()


def test_frontal_wall_is_never_ground():
    D = np.full((H, W), GEO.fb / 3.0, np.float32)             # a wall 3 m ahead fills the view
    g = tracker().fit(noisy(D), np.ones((H, W), bool))
    assert g.plane is None and not g.ground.any()


def test_wall_with_a_strip_of_ground():
    D = plane_image()
    wall = GEO.fb / 3.0
    D = np.where(D > wall, D, wall).astype(np.float32)         # wall 3 m ahead, ground in front of it
    D = noisy(D)
    g = tracker().fit(D, np.ones((H, W), bool))
    assert g.plane is not None
    assert g.pitch_deg == pytest.approx(10.0, abs=1.5) and g.height_m == pytest.approx(1.2, abs=0.1)
    wall_px = np.abs(D - wall) < 0.2
    assert g.ground[wall_px & (np.arange(H)[:, None] < 150)].mean() < 0.02


def test_lowest_surface_wins():
    """A raised platform (0.5 m high, parallel) covering most of the view does not beat the ground."""
    ground = plane_image(1.2)
    platform = plane_image(0.7)
    D = ground.copy()
    D[:, 60:300] = platform[:, 60:300]
    valid = D > 0.3
    g = tracker(1.2, 10.0, height_tolerance=0.5).fit(noisy(D), valid)
    assert g.height_m == pytest.approx(1.2, abs=0.05)


def test_small_ground_patch_between_obstacles():
    D = plane_image()
    D[:, :140] = GEO.fb / 2.0
    D[:, 180:] = GEO.fb / 2.5
    g = tracker().fit(noisy(D), np.ones((H, W), bool))
    assert g.plane is not None and g.height_m == pytest.approx(1.2, abs=0.05)


def test_tracked_and_held_then_dropped():
    t = tracker(hold_frames=2)
    D = noisy(plane_image(1.25, 12.0))
    valid = D > 0.3
    first = t.fit(D, valid)
    assert first.source == "fit"
    nothing = np.zeros((H, W), bool)
    assert t.fit(D, nothing).source == "held"
    assert t.fit(D, nothing).source == "held"
    assert t.fit(D, nothing).source == "none"
    t.reset()
    assert t.previous is None


def test_hole_flagged_below_the_ground():
    D = plane_image()
    pit = (slice(150, 190), slice(120, 200))
    D_pit = D.copy()
    D_pit[pit] = D[pit] / (1 + 0.4 / 1.2)                      # 40 cm below the ground along each ray
    g = tracker().fit(noisy(D_pit), D_pit > 0.3)
    assert g.hole[pit].mean() > 0.9
    outside = np.ones((H, W), bool)
    outside[pit] = False
    assert g.hole[outside].mean() < 0.001


def test_obstacle_is_not_ground():
    D = plane_image()
    box = (slice(100, 200), slice(140, 180))
    D[box] = GEO.fb / 2.0
    g = tracker().fit(noisy(D), D > 0.3)
    assert g.ground[box].mean() < 0.05


def test_disabled():
    g = tracker(enabled=False).fit(plane_image(), np.ones((H, W), bool))
    assert g.plane is None and not g.ground.any()


def test_adaptive_noise_floor_keeps_noisy_far_ground():
    D = plane_image()
    valid = D > 0.3
    noisy_far = noisy(D, sigma=0.35, seed=4)
    plain = tracker().fit(noisy_far, valid)
    adaptive = tracker(adaptive_noise=True).fit(noisy_far, valid)
    far = valid & (D < 4.0)
    assert adaptive.ground[far].mean() > plain.ground[far].mean() + 0.05
    assert adaptive.ground[far].mean() > 0.9


def test_tracking_between_full_searches():
    t = tracker(search_every=3)
    D = noisy(plane_image(1.2, 10.0))
    valid = D > 0.3
    sources = [t.fit(noisy(D, seed=i), valid).source for i in range(6)]
    assert sources == ["fit", "tracked", "tracked", "tracked", "fit", "tracked"]
    # the ground changes (the wearer bends forward): the tracked plane no longer explains it -> search
    moved = noisy(plane_image(1.0, 22.0))
    g = t.fit(moved, moved > 0.3)
    assert g.source == "fit" and g.pitch_deg == pytest.approx(22.0, abs=1.0)
