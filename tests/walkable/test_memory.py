"""sonify.walkable.memory: an obstacle that leaves the view while approached stays until passed;
one wholly in view and unseen is forgotten; the cap; standing still is not remembered."""

import numpy as np
import pytest

from sonify.scene import Camera, Scene, SceneObject
from sonify.walkable import REMEMBERED, Body, Memory, walkable

CAM = Camera(height_m=1.2, pitch_deg=10.0, hfov_deg=60.4, vfov_deg=47.1, max_range_m=10.0)


def sign(y, speed, base=1.6):
    return SceneObject(kind="box", x_m=0.0, y_m=y, width_m=0.6, length_m=0.05, height_m=0.2, base_m=base,
                       velocity_mps=(0.0, -speed))


def walk(scene, seconds, fps=15, memory=None):
    memory = memory or Memory()
    out = []
    for k in range(int(seconds * fps)):
        t = k / fps
        out.append((t, walkable(scene.grid(15, 16, t=t), Body(), memory)))
    return out


def test_a_sign_that_leaves_the_top_of_the_view_is_remembered_until_it_is_reached():
    speed, start = 1.2, 4.0
    frames = walk(Scene(camera=CAM, objects=(sign(start, speed),)), 3.6)
    remembered = [(t, s) for t, s in frames if np.any(s.fp.kind == REMEMBERED)]
    assert remembered, "the sign was never remembered"
    first = remembered[0][0]
    # from the geometry: the sign's bottom (1.6 m) leaves a view topping 23.55 - 10 = 13.55 degrees
    # above the horizontal at (1.6 - 1.2) / tan(13.55 deg) = 1.66 m, i.e. at t = (4 - 1.66) / 1.2 = 1.95 s
    assert first == pytest.approx((start - 0.4 / np.tan(np.radians(23.55 - 10))) / speed, abs=0.25)
    for t, s in frames:
        truth = start - speed * t - 0.025          # its near face, straight ahead
        if t >= first and truth > 0.2:
            assert s.free_m(0.0) == pytest.approx(truth, abs=0.3), t   # carried forward, within 0.3 m
    assert not np.any(frames[-1][1].fp.kind == REMEMBERED)            # passed at 3.3 s: forgotten


def test_memory_is_capped_and_a_standing_walker_remembers_nothing():
    frames = walk(Scene(camera=CAM, objects=(sign(4.0, 1.2),)), 3.5, memory=Memory(memory_s=0.5))
    t_rem = [t for t, s in frames if np.any(s.fp.kind == REMEMBERED)]
    assert t_rem and t_rem[-1] - t_rem[0] <= 0.5 + 1e-9
    # a sign that is not approached (speed 0) and out of view is never remembered
    frames = walk(Scene(camera=CAM, objects=(sign(1.2, 0.0),)), 1.0)
    assert not any(np.any(s.fp.kind == REMEMBERED) for _, s in frames)


def test_an_obstacle_that_vanishes_in_full_view_is_forgotten():
    box = SceneObject(kind="box", x_m=0.0, y_m=3.0, width_m=0.6, length_m=0.3, height_m=1.0,
                      velocity_mps=(0.0, -1.0))
    memory = Memory()
    scene = Scene(camera=CAM, objects=(box,))
    for k in range(8):
        walkable(scene.grid(15, 16, t=k / 15), Body(), memory)
    empty = Scene(camera=CAM).grid(15, 16, t=8 / 15)   # it is gone where the camera can see
    assert not np.any(walkable(empty, Body(), memory).fp.kind == REMEMBERED)
