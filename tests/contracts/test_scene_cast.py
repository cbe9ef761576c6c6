"""Scene.cast and Scene.grid through the cached per-camera views of sonify.raycast give the same
bits as casting every object on every ray (the loop the kernels were written for), whatever the
objects do: beside, straddling or behind the camera, moving in and out of view, yawed, over holes,
with a rolled camera, other intrinsics and a stereo offset; and a cold cache gives what a warm one
does (the still frame gridded once, box frames, ground hits)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import sonify.raycast as rc
from sonify.scene import LABEL_GROUND, LABEL_HOLE, LABEL_SKY, Camera, CastResult, Hole, Scene, SceneObject


def full_cast(scene: Scene, width, height, t=0.0, intrinsics=None, offset_m=0.0) -> CastResult:
    """Every object on every ray, in order (no view, no culling)."""
    d = scene.rays(width, height, intrinsics).reshape(-1, 3)
    origin = np.array([0.0, 0.0, scene.camera.height_m]) + offset_m * scene.camera.axes()[0]
    best = np.full(d.shape[0], np.inf)
    label = np.full(d.shape[0], LABEL_SKY, dtype=np.int16)
    if scene.ground:
        s = rc._hit_ground(origin, d, scene.holes)
        take = s < best
        best[take], label[take] = s[take], LABEL_GROUND
        for hole in scene.holes:
            s = rc._hit_hole(origin, d, hole)
            take = (s < best + 1e-9) & np.isfinite(s)
            best[take], label[take] = s[take], LABEL_HOLE
    for i, obj in enumerate(scene.objects):
        s = rc._hit_object(origin, d, obj, t)
        take = s < best
        best[take], label[take] = s[take], i + 1
    points = origin + d * np.where(np.isfinite(best), best, 0.0)[:, None]
    return CastResult(best.reshape(height, width).astype(np.float32), label.reshape(height, width),
                      points.reshape(height, width, 3))


SCENES = {
    "street": Scene(objects=(SceneObject(kind="pole", x_m=-0.8, y_m=2.5, radius_m=0.08, height_m=3.0),
                             SceneObject(kind="wall", start_m=(1.6, 1.0), end_m=(1.6, 6.0), height_m=1.4),
                             SceneObject(kind="person", x_m=0.3, y_m=7.5, velocity_mps=(0.0, -0.8)))),
    "beside and behind": Scene(objects=(
        SceneObject(kind="box", x_m=0.6, y_m=0.0, width_m=0.5, length_m=0.5, height_m=1.5),      # straddles the camera plane
        SceneObject(kind="box", x_m=0.0, y_m=-2.0, width_m=3.0, length_m=0.5, height_m=2.0),     # wholly behind
        SceneObject(kind="pole", x_m=3.0, y_m=0.5, radius_m=0.2, height_m=2.0),                  # beside, out of view
        SceneObject(kind="box", x_m=-0.5, y_m=1.0, width_m=0.4, length_m=0.3, height_m=1.0, yaw_deg=35.0,
                    velocity_mps=(0.0, -0.6)))),                                                 # walks past the camera
    "rolled over holes": Scene(camera=Camera(height_m=1.4, pitch_deg=25.0, roll_deg=7.0, max_range_m=6.0),
                               holes=(Hole(x_m=0.5, y_m=2.5, width_m=0.8, length_m=1.0, depth_m=0.5),),
                               objects=(SceneObject(kind="pole", x_m=0.3, y_m=3.0, velocity_mps=(0.4, 0.0)),
                                        SceneObject(kind="wall", start_m=(-2.0, 1.0), end_m=(-0.5, 5.0),
                                                    height_m=2.0, velocity_mps=(0.2, 0.0)),
                                        SceneObject(kind="box", x_m=0.0, y_m=2.0, base_m=0.8, height_m=0.4))),
    "no ground, level": Scene(camera=Camera(pitch_deg=0.0), ground=False,
                              objects=(SceneObject(kind="box", x_m=0.0, y_m=2.0, width_m=1.0, height_m=1.5,
                                                   velocity_mps=(0.0, 0.5)),)),
}


@pytest.mark.parametrize("name", sorted(SCENES))
def test_a_cast_is_every_object_on_every_ray(name):
    scene = SCENES[name]
    for t in (0.0, 0.7, 2.5, 6.0, 20.0):
        for kw in ({}, {"intrinsics": (50.0, 52.0, 30.0, 20.0), "offset_m": 0.063}):
            a, b = scene.cast(64, 40, t, **kw), full_cast(scene, 64, 40, t, **kw)
            for k in ("depth", "label", "points"):
                assert np.array_equal(getattr(a, k), getattr(b, k)), (name, t, kw, k)
                assert getattr(a, k).dtype == getattr(b, k).dtype


def _same(g, h):
    assert np.array_equal(g.distance, h.distance, equal_nan=True) and np.array_equal(g.confidence, h.confidence)
    assert list(g.masks) == list(h.masks) and list(g.columns) == list(h.columns)
    assert all(np.array_equal(g.masks[k], h.masks[k]) for k in g.masks)
    assert all(np.array_equal(g.columns[k], h.columns[k], equal_nan=True) for k in g.columns)
    assert (g.t, g.pose, g.hfov_deg, g.vfov_deg, g.max_range_m) == (h.t, h.pose, h.hfov_deg, h.vfov_deg, h.max_range_m)
    assert g.distance.flags.c_contiguous and not g.distance.flags.writeable


@pytest.mark.parametrize("name", sorted(SCENES))
def test_a_warm_view_grids_what_a_cold_one_does(name):
    scene = SCENES[name]
    times = np.arange(0.0, 24.0, 0.8)
    warm = [scene.grid(15, 16, float(t)) for t in times]          # the mover leaves the view: still frames
    for t, g in zip(times, warm):
        rc._VIEWS.clear()
        _same(g, scene.grid(15, 16, float(t)))


def test_the_still_frame_is_the_frame_at_its_own_time():
    scene = SCENES["street"]                                        # the person is behind the camera by 10 s
    a, b = scene.grid(15, 16, 30.0), scene.grid(15, 16, 40.0)
    assert a.t == 30.0 and b.t == 40.0 and a.distance is b.distance  # one still grid, re-timed
    rc._VIEWS.clear()
    _same(scene.grid(15, 16, 40.0), b)


def test_objects_are_cast_on_their_rectangle_of_rays_only():
    scene = SCENES["beside and behind"]
    view = rc.view(scene, 64, 40, None, 0.0)
    straddling, behind, beside, _ = (view.hit(i, o, 0.0) for i, o in enumerate(scene.objects))
    assert straddling[0] == (0, 40, 0, 64)            # a corner behind the camera: every ray
    assert behind is None and beside is None          # wholly behind, or projecting outside the image
    street = SCENES["street"]
    (r0, r1, c0, c1), s = rc.view(street, 64, 40, None, 0.0).hit(0, street.objects[0], 0.0)
    assert c1 - c0 < 16 and s.size == (r1 - r0) * (c1 - c0)   # the pole: a narrow strip of columns


# --- many frames at once (Scene.grids, the scene input's chunks) -------------------------------------

_objects = st.builds(
    SceneObject, kind=st.sampled_from(("box", "pole", "wall", "person")),
    x_m=st.floats(-3, 3), y_m=st.floats(-2, 9), width_m=st.floats(0.1, 3), length_m=st.floats(0.1, 2),
    height_m=st.floats(0.05, 3), base_m=st.sampled_from((0.0, 0.0, 0.5, 1.2)), yaw_deg=st.floats(-90, 90),
    radius_m=st.floats(0.03, 0.6), start_m=st.tuples(st.floats(-3, 3), st.floats(0, 8)),
    end_m=st.tuples(st.floats(-3, 3), st.floats(0, 8)), thickness_m=st.floats(0.05, 0.5),
    velocity_mps=st.one_of(st.just((0.0, 0.0)), st.tuples(st.floats(-1.5, 1.5), st.floats(-2, 2)))
).filter(lambda o: o.kind != "wall" or o.start_m != o.end_m)
_scenes = st.builds(
    Scene, camera=st.builds(Camera, height_m=st.floats(0.2, 2.0), pitch_deg=st.floats(-10, 45),
                            roll_deg=st.floats(-20, 20), hfov_deg=st.floats(30, 100), vfov_deg=st.floats(20, 80),
                            max_range_m=st.floats(3, 12)),
    objects=st.lists(_objects, max_size=4).map(tuple),
    holes=st.lists(st.builds(Hole, x_m=st.floats(-2, 2), y_m=st.floats(0.5, 6), width_m=st.floats(0.2, 2),
                             length_m=st.floats(0.2, 2), depth_m=st.floats(0.05, 1)), max_size=1).map(tuple),
    ground=st.booleans())
_times = st.lists(st.floats(0, 15), min_size=1, max_size=40)


@settings(max_examples=40, deadline=None)
@given(scene=_scenes, times=_times, shape=st.tuples(st.integers(1, 12), st.integers(1, 12), st.integers(1, 4)),
       min_height=st.sampled_from((0.0, 0.15)))
def test_many_frames_at_once_grid_what_one_frame_at_a_time_does(scene, times, shape, min_height):
    rows, cols, ss = shape
    rc._VIEWS.clear()
    many = scene.grids(rows, cols, times, supersample=ss, min_height_m=min_height)
    rc._VIEWS.clear()
    assert len(many) == len(times) and scene.grids(rows, cols, []) == []
    for t, g in zip(times, many):
        _same(g, scene.grid(rows, cols, t, supersample=ss, min_height_m=min_height))   # bit for bit


@settings(max_examples=40, deadline=None)
@given(scene=_scenes, times=_times)
def test_a_cast_of_many_frames_is_every_object_on_every_ray_of_each(scene, times):
    view = rc.view(scene, 48, 30, None, 0.0)
    hits = {i: view.hits(o, times, view.blocks_at(o, times)) for i, o in enumerate(scene.objects)
            if o.velocity_mps != (0.0, 0.0)}
    best, label = scene._cast_many(view, len(times), hits)
    for k, t in enumerate(times):
        ref = full_cast(scene, 48, 30, t)
        points = view.origin + view.d * np.where(np.isfinite(best[k]), best[k], 0.0)[:, None]
        assert np.array_equal(best[k].reshape(30, 48).astype(np.float32), ref.depth)
        assert np.array_equal(label[k].reshape(30, 48), ref.label)
        assert np.array_equal(points.reshape(30, 48, 3), ref.points)


def test_a_chunk_casts_its_movers_once_and_only_on_the_frames_they_meet(monkeypatch):
    scene = SCENES["street"]                                  # the person meets the view for its first ~10 s
    calls = []
    kernel = rc._hit_cylinder
    monkeypatch.setattr(rc, "_hit_cylinder", lambda o, d, cx, *a: calls.append(np.shape(cx)) or kernel(o, d, cx, *a))
    rc._VIEWS.clear()
    times = [k / 15 for k in range(140, 172)]                 # 9.3 s .. 11.4 s: the person passes the camera
    scene.grids(15, 16, times)
    lit = [b is not None for b in rc.view(scene, 96, 90, None, 0.0).blocks_at(scene.objects[2], times)]
    assert 0 < sum(lit) < len(times)
    assert calls == [(), (sum(lit), 1)] or calls == [(sum(lit), 1), ()]   # the still pole once, the person once


@settings(max_examples=60, deadline=None)
@given(scene=_scenes, times=_times)
def test_the_analytic_behind_cull_agrees_with_projecting_each_frame(scene, times):
    view = rc.view(scene, 48, 30, None, 0.0)
    for obj in scene.objects:
        assert view.blocks_at(obj, times) == view.blocks([rc._shape(obj, t) for t in times])
