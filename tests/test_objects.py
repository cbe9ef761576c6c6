"""sonify.objects on synthetic scenes (Scene.grid is the exact truth)."""

import math

import numpy as np
import pytest

from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.objects import ObjectParams, Tracker, TrackerParams, find_objects, label_objects
from sonify.scene import Camera, Scene, SceneObject


def scene(*objects, **camera):
    return Scene(camera=Camera(**camera), objects=tuple(objects))


def box(x, y, w, h=1.0, length=0.4, **kw):
    return SceneObject(kind="box", x_m=x, y_m=y + length / 2, width_m=w, length_m=length, height_m=h, **kw)


@pytest.mark.parametrize("rows, cols", [(15, 16), (30, 40)])
@pytest.mark.parametrize("x, y, w", [(0.1, 2.0, 1.0), (0.1, 3.0, 1.0), (-0.3, 2.0, 0.6), (0.4, 4.0, 1.5),
                                     (0.0, 2.5, 0.8), (-0.7, 3.0, 1.2)])
def test_width_and_height_within_15_percent(rows, cols, x, y, w):
    """Within 15 % on the 30x40 grid; on 15x16, where these boxes span 4-8 cells, within one
    cell (an edge can lie anywhere in its cell: the grid's own resolution)."""
    g = scene(box(x, y, w, h=1.0)).grid(rows, cols)
    (o,) = find_objects(g)
    cell = o.nearest_m * 2 * math.tan(math.radians(30)) / cols
    assert abs(o.width_m - w) <= (0.15 * w if cols == 40 else max(0.15 * w, cell)), o.width_m
    assert o.grounded and o.bottom_m == 0.0
    assert abs(o.height_m - 1.0) <= 0.15, o.height_m
    assert o.nearest_m == pytest.approx(float(np.nanmin(np.where(np.isfinite(g.distance), g.distance, np.nan))))


def test_width_error_is_15_percent_on_average_even_on_the_coarse_grid():
    errors = []
    for x in np.linspace(-0.5, 0.5, 7):
        for y, w in ((2.0, 1.0), (3.0, 1.0), (2.5, 0.8), (4.0, 1.5), (2.0, 0.6)):
            (o,) = find_objects(scene(box(float(x), y, w)).grid(15, 16))
            errors.append(abs(o.width_m - w) / w)
    assert np.mean(errors) <= 0.15 and np.percentile(errors, 90) <= 0.25, (np.mean(errors), max(errors))


def test_width_is_measured_against_the_ground_not_the_head():
    """Sound of Vision's definition: the same box, the same width whatever the camera's pitch or
    roll (a width on the image plane would change with both)."""
    widths = []
    for pitch, roll in [(10, 0), (25, 0), (0, 0), (10, 15), (10, -20)]:
        g = scene(box(0.0, 2.5, 1.0), pitch_deg=pitch, roll_deg=roll, vfov_deg=60).grid(30, 40)
        (o,) = find_objects(g)
        widths.append(o.width_m)
    assert max(widths) - min(widths) <= 0.12, widths
    assert all(abs(wd - 1.0) <= 0.15 for wd in widths)


def test_angles_are_level_with_the_ground():
    """A box straight ahead is at azimuth ~0 in the ground frame even with the camera rolled; its
    elevation span is measured from the horizontal, so pitching the camera does not move it."""
    for roll in (0, 20):
        (o,) = find_objects(scene(box(0.0, 3.0, 0.6, h=2.0), roll_deg=roll, vfov_deg=70).grid(30, 40))
        assert abs(o.azimuth_deg) < 2.0
        lo, hi = o.azimuth_span_deg
        assert lo < 0 < hi
    tops = []
    for pitch in (0, 15):
        (o,) = find_objects(scene(box(0.0, 3.0, 0.6, h=1.0), pitch_deg=pitch, vfov_deg=80).grid(40, 40))
        tops.append(o.elevation_span_deg[1])
    # the box top (1 m) is 0.2 m below a 1.2 m camera at 3 m: about -4 deg, whatever the pitch
    assert all(-8.0 < t < 0.5 for t in tops), tops


def test_two_objects_side_by_side_at_different_distances_are_separate():
    g = scene(box(-0.45, 2.0, 0.6), box(0.3, 3.2, 0.8)).grid(15, 16)
    labels, n = label_objects(g)
    assert n == 2
    objs = find_objects(g)
    assert [round(o.nearest_m, 1) for o in objs] == sorted(round(o.nearest_m, 1) for o in objs)
    assert objs[0].azimuth_deg < 0 < objs[1].azimuth_deg
    # touching in the image: some cell of one is a neighbour of a cell of the other
    near = labels == 1
    grown = near | np.roll(near, 1, axis=1) | np.roll(near, -1, axis=1)
    assert np.any(grown & (labels == 2))


def test_a_wall_is_one_object():
    frontal = scene(SceneObject(kind="wall", start_m=(-3.0, 3.0), end_m=(3.0, 3.0), height_m=2.5))
    receding = scene(SceneObject(kind="wall", start_m=(1.4, 0.5), end_m=(1.4, 6.0), height_m=2.0))
    for s in (frontal, receding):
        for shape in ((15, 16), (30, 40)):
            labels, n = label_objects(s.grid(*shape))
            assert n == 1, (shape, labels)


def owners(s: Scene, rows: int, cols: int, t: float, ss: int = 6) -> np.ndarray:
    """The scene object (1..N, 0 = none) whose surface is nearest in each cell: the truth of which
    object a cell shows, from the ray cast."""
    res = s.cast(cols * ss, rows * ss, t)
    z = np.where(res.label > 0, res.depth, np.inf).reshape(rows, ss, cols, ss).transpose(0, 2, 1, 3)
    lab = res.label.reshape(rows, ss, cols, ss).transpose(0, 2, 1, 3).reshape(rows, cols, -1)
    pick = z.reshape(rows, cols, -1).argmin(axis=2)
    own = np.take_along_axis(lab, pick[..., None], axis=2)[..., 0]
    return np.where(np.isfinite(z.reshape(rows, cols, -1).min(axis=2)), own, 0)


@pytest.mark.parametrize("rows, cols", [(15, 16), (30, 40)])
@pytest.mark.parametrize("wall_x, person_x", [(1.5, 0.4), (1.4, 0.3), (2.0, 0.8), (-1.5, -0.4)])
def test_a_person_beside_a_receding_wall_is_its_own_object(rows, cols, wall_x, person_x):
    """A pavement: a facade receding along one side, a person walking toward the camera 0.6-1.0 m
    clear of it (wider than a body: a walker could pass between them). In no frame does one
    object hold cells of both; the facade alone stays one object up to 5 m (the old rule, linking
    any distances within 25 %, joined them at 4 m on 15x16 beside a wall at 1.5 m)."""
    gap = abs(wall_x) - 0.1 - (abs(person_x) + 0.25)
    assert gap >= 0.6
    facade = SceneObject(kind="wall", start_m=(wall_x, 0.3), end_m=(wall_x, 12.0), height_m=3.0, thickness_m=0.2)
    person = SceneObject(kind="person", x_m=person_x, y_m=5.0, velocity_mps=(0.0, -1.2))
    s = scene(facade, person, max_range_m=10.0, height_m=1.2, pitch_deg=10.0, hfov_deg=60.0, vfov_deg=47.0)
    for t in np.arange(0.0, 3.0, 0.25):
        g = s.grid(rows, cols, t)
        labels, n = label_objects(g)
        own = owners(s, rows, cols, t)
        for k in range(1, n + 1):
            assert not (np.any(own[labels == k] == 1) and np.any(own[labels == k] == 2)), (t, labels, own)
    alone = scene(SceneObject(kind="wall", start_m=(wall_x, 0.3), end_m=(wall_x, 5.0), height_m=3.0, thickness_m=0.2),
                  height_m=1.2, pitch_deg=10.0, hfov_deg=60.0, vfov_deg=47.0)
    assert label_objects(alone.grid(rows, cols))[1] == 1


@pytest.mark.parametrize("rows, cols", [(15, 16), (30, 40)])
def test_a_bin_beside_a_parked_car_is_its_own_object(rows, cols):
    """A 0.4 m bin 0.8 m clear of a parked car's side, both at 3 m: two objects."""
    car = box(1.4, 2.8, 1.8, h=1.5, length=4.5)
    bin_ = box(-0.5, 3.0, 0.4, h=1.0)     # its right side at -0.3 m, 0.8 m left of the car side (x = 0.5)
    s = scene(car, bin_)
    g = s.grid(rows, cols)
    labels, n = label_objects(g)
    own = owners(s, rows, cols, 0.0)
    for k in range(1, n + 1):
        assert len(set(own[labels == k].tolist()) - {0}) == 1, (labels, own)


def test_ground_gap_is_checked():
    with pytest.raises(ParameterError, match="ground_gap_m"):
        ObjectParams(ground_gap_m=0.0)
    with pytest.raises(ParameterError, match="ground_gap_m"):
        ObjectParams(ground_gap_m=math.nan)


def test_a_moving_object_keeps_its_id_across_the_view():
    """A box crossing the view left to right at 1 m/s beside a static pole: same id every frame,
    the pole's id never changes either."""
    mover = box(-2.0, 3.0, 0.6, velocity_mps=(1.0, 0.0))
    pole = SceneObject(kind="pole", x_m=0.9, y_m=1.5, radius_m=0.1, height_m=2.0)
    s = scene(mover, pole)
    tracker = Tracker()
    ids, azimuths = {}, []
    for k in range(60):
        t = k / 15
        objs = tracker.update(find_objects(s.grid(15, 16, t)), t)
        for o in objs:
            kind = "pole" if o.nearest_m < 2.0 else "box"
            ids.setdefault(kind, set()).add(o.id)
            if kind == "box":
                azimuths.append(o.azimuth_deg)
    assert len(ids["box"]) == 1 and len(ids["pole"]) == 1 and ids["box"] != ids["pole"]
    assert azimuths[0] < -20 and azimuths[-1] > 15    # it did cross the view


def test_tracker_gate_and_memory():
    g = lambda c: DepthGrid(np.where(np.arange(16)[None, :] == c, 2.0, np.inf).astype(np.float32)  # noqa: E731
                            * np.ones((15, 1), np.float32), np.ones((15, 16)), 60, 45, camera_height_m=1.2,
                            camera_pitch_deg=0.0, camera_roll_deg=0.0)
    tr = Tracker(TrackerParams(gate_m=0.3, max_speed_mps=0.0, keep_s=0.5))
    (a,) = tr.update(find_objects(g(3)), 0.0)
    (b,) = tr.update(find_objects(g(4)), 0.1)        # one column: ~0.14 m at 2 m, within the gate
    assert a.id == b.id == 1
    (c,) = tr.update(find_objects(g(12)), 0.2)       # a jump across the view: a new object
    assert c.id == 2
    tr.update([], 0.3)
    (d,) = tr.update(find_objects(g(12)), 0.5)       # hidden for a moment: its id comes back
    assert d.id == 2
    tr.update([], 1.2)
    (e,) = tr.update(find_objects(g(12)), 1.3)       # gone longer than keep_s: new id, never reused
    assert e.id == 3


def test_holes_never_merge_with_obstacles_and_unknown_is_no_object():
    d = np.full((15, 16), np.inf, np.float32)
    d[10:12, 4:8] = 2.0
    d[10:12, 8:10] = 2.05
    d[0:3, 0:3] = np.nan
    hole = np.zeros((15, 16), bool)
    hole[10:12, 8:10] = True
    g = DepthGrid(d, np.ones((15, 16)), 60, 45, masks={"hole": hole})
    objs = find_objects(g)
    assert len(objs) == 2 and sorted(o.hole for o in objs) == [False, True]
    assert not label_objects(g)[0][0:3, 0:3].any()
    assert find_objects(DepthGrid(np.full((4, 4), np.inf, np.float32), np.ones((4, 4)), 60, 45)) == []


def test_unknown_pose_measures_relative_to_the_camera():
    d = np.full((15, 16), np.inf, np.float32)
    d[4:9, 6:10] = 2.0
    (o,) = find_objects(DepthGrid(d, np.ones((15, 16)), 60, 45))
    assert math.isnan(o.bottom_m) and math.isnan(o.top_m) and not o.grounded
    assert o.height_m > 0 and o.width_m > 0
    assert o.as_json()["bottom_m"] is None


def test_tolerance_decides_what_links():
    d = np.full((3, 6), np.inf, np.float32)
    d[1, :3] = 2.0
    d[1, 3:] = 2.4
    g = DepthGrid(d, np.ones((3, 6)), 60, 45)
    assert label_objects(g, ObjectParams(rel_tol=0.25))[1] == 1
    assert label_objects(g, ObjectParams(rel_tol=0.1, abs_tol_m=0.1))[1] == 2
    with pytest.raises(ParameterError, match="connectivity"):
        ObjectParams(connectivity=6)


def test_the_per_geometry_tables_give_what_a_cold_start_does():
    """label_objects keeps neighbour pairs per shape and ground-plane coefficients per (shape, fov,
    pose): grids of one shape under other poses (NaN, -0.0 included) and fields of view must never
    share a table wrongly."""
    import sonify.objects as so

    rng = np.random.default_rng(5)
    grids = []
    for pitch, roll, hfov in [(10.0, 0.0, 60.0), (30.0, 12.0, 60.0), (math.nan, math.nan, 60.0), (-0.0, 0.0, 90.0),
                              (0.0, -0.0, 90.0), (10.0, 0.0, 40.0)]:
        d = rng.uniform(0.5, 6.0, (15, 16))
        d[rng.random((15, 16)) < 0.2] = np.inf
        grids.append(DepthGrid(distance=d.astype(np.float32), confidence=np.ones((15, 16), np.float32), hfov_deg=hfov,
                               vfov_deg=45.0, camera_height_m=1.2, camera_pitch_deg=pitch, camera_roll_deg=roll))
    for p in (ObjectParams(), ObjectParams(connectivity=4), ObjectParams(ground_gap_m=0.3)):
        warm = [label_objects(g, p) for g in grids for _ in range(2)]
        for i, g in enumerate(grids):
            so._TABLES.clear()
            lab, n = label_objects(g, p)
            assert n == warm[2 * i][1] and np.array_equal(lab, warm[2 * i][0])


def test_a_re_timed_grid_reuses_its_segmentation_and_a_writable_one_never_does():
    import sonify.objects as so

    s = Scene(camera=Camera(pitch_deg=10.0), objects=(SceneObject(kind="box", x_m=0.0, y_m=2.0, width_m=1.0),
                                                       SceneObject(kind="pole", x_m=-1.0, y_m=3.0)))
    g = s.grid(15, 16)
    first, n = label_objects(g)
    again, m = label_objects(g.at_time(5.0))                    # the same read-only arrays
    assert n == m == 2 and np.array_equal(first, again) and again is not first
    again[:] = 0                                                 # a caller's copy: the next one is whole
    assert np.array_equal(label_objects(g.at_time(6.0))[0], first)
    assert label_objects(g, ObjectParams(connectivity=4))[1] == 2   # other params: segmented anew
    d = np.array(g.distance)                                    # writable: never kept by identity
    d[d > 2.5] = np.inf
    flat = so._segment(DepthGrid.trusted(d, g.confidence, g.hfov_deg, g.vfov_deg, 0.0, g.max_range_m, {}, {},
                                         1.2, 10.0, 0.0), ObjectParams())
    grid = DepthGrid.trusted(d, g.confidence, g.hfov_deg, g.vfov_deg, 0.0, g.max_range_m, {}, {}, 1.2, 10.0, 0.0)
    label_objects(grid)
    d[:] = np.inf
    assert label_objects(grid)[1] == 0 and flat[1] == 1


@pytest.mark.parametrize("rows, cols", [(15, 16), (30, 40)])
@pytest.mark.parametrize("y", [1.0, 3.0, 5.0, 7.0])
def test_one_person_is_one_object_at_every_distance(rows, cols, y):
    """A lone 0.5 m person: neighbouring cells of one body lie up to a cell apart on the ground
    (0.5 m at 7 m on 16 columns), so a ground gap below that would split the person. Truth: the
    ray cast says which cells show the person."""
    s = scene(SceneObject(kind="person", x_m=0.2, y_m=y), height_m=1.2, pitch_deg=10.0, hfov_deg=60.0, vfov_deg=47.0)
    labels, n = label_objects(s.grid(rows, cols))
    own = owners(s, rows, cols, 0.0)
    assert len(set(labels[own == 1].tolist()) - {0}) == 1, labels


@pytest.mark.parametrize("seed", range(3))
def test_a_facade_with_range_noise_stays_one_object(seed):
    """Stereo ranges jitter: the facade of the pavement test (x = 1.4 m, out to 5 m) with 1.5 %
    range noise on every cell stays one object on 15x16 (the receding-surface test holds under
    noise along the rays)."""
    s = scene(SceneObject(kind="wall", start_m=(1.4, 0.3), end_m=(1.4, 5.0), height_m=3.0, thickness_m=0.2),
              height_m=1.2, pitch_deg=10.0, hfov_deg=60.0, vfov_deg=47.0)
    g = s.grid(15, 16)
    noise = np.random.default_rng(seed).normal(1.0, 0.015, g.distance.shape).astype(np.float32)
    g = g.replace(distance=np.where(np.isfinite(g.distance), g.distance * noise, g.distance))
    assert label_objects(g)[1] == 1


def test_the_labels_are_those_of_a_plain_union_find_over_the_documented_links():
    """The vectorised segmentation against the rule in words, pair by pair in Python: neighbours
    link when both are finite, both holes or neither, within the distance tolerance and (ground
    test on) close on the ground or continuing a straight surface; objects are numbered nearest
    first, ties by their first cell in scan order; smaller than min_cells is 0."""
    import math

    from sonify.objects import _OFFSETS, _continues, _ground_points, _segment

    rng = np.random.default_rng(11)
    for _ in range(150):
        r, c = int(rng.integers(1, 9)), int(rng.integers(1, 10))
        d = rng.choice([0.4, 1.0, 2.5, 6.0], size=(r, c)) * rng.uniform(0.8, 1.2, (r, c))
        u = rng.random((r, c))
        d[u < 0.15], d[(u > 0.15) & (u < 0.3)] = np.nan, np.inf
        hole = rng.random((r, c)) < 0.15
        g = DepthGrid(d.astype(np.float32), np.ones((r, c)), 60.0, 45.0, masks={"hole": hole},
                      camera_height_m=1.4, camera_pitch_deg=-10.0)
        p = ObjectParams(rel_tol=float(rng.choice([0.0, 0.25])), ground_gap_m=float(rng.choice([0.6, math.inf])),
                         connectivity=int(rng.choice([4, 8])), min_cells=int(rng.choice([1, 2])))
        z, gp = g.distance.astype(np.float64), _ground_points(g)
        parent = list(range(r * c))

        def find(i):
            while parent[i] != i:
                i = parent[i]
            return i

        def at(i, j):
            return gp[i, j] if 0 <= i < r and 0 <= j < c else complex(math.nan, math.nan)

        for i in range(r):
            for j in range(c):
                for di, dj in _OFFSETS[p.connectivity]:
                    k, m = i + di, j + dj
                    if not (0 <= k < r and 0 <= m < c and np.isfinite(z[i, j]) and np.isfinite(z[k, m])):
                        continue
                    a, b = g.distance[i, j], g.distance[k, m]
                    if hole[i, j] != hole[k, m] or not abs(a - b) <= p.abs_tol_m + p.rel_tol * min(a, b):
                        continue
                    step = gp[k, m] - gp[i, j]
                    if math.isfinite(p.ground_gap_m) and not abs(step) <= p.ground_gap_m:
                        before, after = gp[i, j] - at(i - di, j - dj), at(k + di, m + dj) - gp[k, m]
                        if not (_continues(np.array([before]), np.array([step]))[0]
                                or _continues(np.array([step]), np.array([after]))[0]):
                            continue
                    x, y = find(i * c + j), find(k * c + m)
                    parent[max(x, y)] = min(x, y)
        comps: dict[int, list[int]] = {}
        for i in range(r * c):
            if np.isfinite(z.flat[i]):
                comps.setdefault(find(i), []).append(i)
        kept = sorted((min(float(g.distance.flat[i]) for i in cells), min(cells), cells)
                      for cells in comps.values() if len(cells) >= p.min_cells)
        want = np.zeros(r * c, np.int32)
        for n, (_, _, cells) in enumerate(kept, 1):
            want[cells] = n
        labels, n = _segment(g, p)
        assert n == len(kept) and np.array_equal(labels.reshape(-1), want)
