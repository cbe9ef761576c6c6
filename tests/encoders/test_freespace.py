"""freespace encoder: the contract; the doorway (1 m free, 0.7 m not) found from the grid's ground
evidence and heard from the beacon's direction in the rendered WAV (left/right ratio inverted
through the pan law) within one grid column; the bleep rate telling the depth; no free path."""

import math

import numpy as np
import pytest
import soundfile as sf

from sonify.audio.engine import AudioParams
from sonify.audio.pan import pan_gains
from sonify.encoders.freespace import FreeSpaceEncoder, FreeSpaceParams
from sonify.encoders._pulses import rate_for
from sonify.scene import Camera, Hole, Scene, SceneObject
from sonify.testing import check_encoder

ROWS, COLS, HFOV = 15, 32, 60.0          # the freespace preset's grid
COL_DEG = HFOV / COLS                    # about one column near the axis
WALL_Y, PITCH = 3.0, 10.0


def door_scene(width, centre, y=WALL_Y, far_wall=None):
    """A 2.2 m wall across the view at y (its near face at y - 0.1) with an opening ``width`` wide
    centred at x = ``centre``; optionally a far wall behind it."""
    lo, hi = centre - width / 2, centre + width / 2
    objs = [SceneObject(kind="wall", start_m=(-10.0, y), end_m=(lo, y), height_m=2.2, thickness_m=0.2),
            SceneObject(kind="wall", start_m=(hi, y), end_m=(10.0, y), height_m=2.2, thickness_m=0.2)]
    if far_wall:
        objs.append(SceneObject(kind="wall", start_m=(-10.0, far_wall), end_m=(10.0, far_wall), height_m=2.2))
    return Scene(camera=Camera(height_m=1.2, pitch_deg=PITCH, hfov_deg=HFOV, vfov_deg=45.0, max_range_m=8.0),
                 objects=tuple(objs), duration_s=3.0)


def door_azimuth(centre, y=WALL_Y):
    """The doorway's centre direction on the ground, from the walker (the wall's mid-thickness)."""
    return math.degrees(math.atan2(centre, y))


def door_clearance(width, centre, y=WALL_Y, thickness=0.2):
    """The room across the heading toward the door's centre, on the ground: the opening seen
    obliquely through a wall of that thickness (``width``·cos θ − ``thickness``·sin |θ|), m."""
    th = math.radians(door_azimuth(centre, y))
    return width * math.cos(th) - thickness * abs(math.sin(th))


def scene_toml(scene: Scene, path):
    lines = ["[scene]", f"duration_s = {scene.duration_s}", "[camera]"]
    c = scene.camera
    lines += [f"height_m = {c.height_m}", f"pitch_deg = {c.pitch_deg}", f"hfov_deg = {c.hfov_deg}",
              f"vfov_deg = {c.vfov_deg}", f"max_range_m = {c.max_range_m}"]
    for o in scene.objects:
        lines += ["[[object]]", f'kind = "{o.kind}"', f"start_m = [{o.start_m[0]}, {o.start_m[1]}]",
                  f"end_m = [{o.end_m[0]}, {o.end_m[1]}]", f"height_m = {o.height_m}", f"thickness_m = {o.thickness_m}"]
    for h in scene.holes:
        lines += ["[[hole]]", f"x_m = {h.x_m}", f"y_m = {h.y_m}", f"width_m = {h.width_m}", f"length_m = {h.length_m}"]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_freespace_keeps_the_encoder_contract():
    report = check_encoder(FreeSpaceEncoder)
    assert "no_free_path" in report.events and "hole" in report.events


@pytest.mark.parametrize("centre", [0.0, -0.25, -0.5, 0.4])
def test_a_one_metre_door_is_the_free_way_and_the_beacon_points_at_its_middle(centre):
    assert door_clearance(1.0, centre) >= 0.94  # the geometry leaves at least the 0.9 m corridor
    grid = door_scene(1.0, centre).grid(ROWS, COLS)
    best = FreeSpaceEncoder().best(grid)
    assert best is not None and best.depth_m >= 7.5
    assert best.width_m == pytest.approx(door_clearance(1.0, centre), abs=0.15)
    assert best.azimuth_deg == pytest.approx(door_azimuth(centre), abs=COL_DEG)


@pytest.mark.parametrize("centre", [-1.1, -1.3])
def test_a_one_metre_door_seen_so_obliquely_that_less_than_0_9_m_is_left_across_the_heading_is_not_free(centre):
    assert door_clearance(1.0, centre) <= 0.875
    slices = FreeSpaceEncoder().slices(door_scene(1.0, centre).grid(ROWS, COLS))
    assert all(s.depth_m < 4.0 for s in slices)


@pytest.mark.parametrize("width", [0.7, 0.45])
@pytest.mark.parametrize("centre", [0.0, -0.5, -0.8])
def test_a_gap_narrower_than_a_door_is_never_offered(width, centre):
    grid = door_scene(width, centre).grid(ROWS, COLS)
    slices = FreeSpaceEncoder().slices(grid)
    assert all(s.depth_m < 4.0 for s in slices)      # nothing leads through the gap (the wall: at most 3.5 m along)
    best = FreeSpaceEncoder().best(grid)
    assert best is not None and best.azimuth_deg == pytest.approx(0.0, abs=0.5)   # only up to the wall
    if width == 0.7 and centre != -0.8:  # the threshold decides (0.6 m fits the 0.7 m gap seen within 10 degrees)
        wider = FreeSpaceEncoder(FreeSpaceParams(min_width_m=0.6)).best(grid)
        assert wider.depth_m >= 7.5 and wider.azimuth_deg == pytest.approx(door_azimuth(centre), abs=COL_DEG)


def test_of_two_doors_the_one_nearest_straight_ahead_wins():
    cam = door_scene(1.0, 0.0).camera
    walls = [(-10.0, -1.8), (-0.6, 0.3), (1.5, 10.0)]        # 1.2 m doors centred at x = -1.2 and x = +0.9
    scene = Scene(camera=cam, objects=tuple(SceneObject(kind="wall", start_m=(a, WALL_Y), end_m=(b, WALL_Y),
                                                        height_m=2.2, thickness_m=0.2) for a, b in walls))
    grid = scene.grid(ROWS, COLS)
    slices = FreeSpaceEncoder().slices(grid)
    assert [s.azimuth_deg for s in slices] == pytest.approx([door_azimuth(-1.2), door_azimuth(0.9)], abs=COL_DEG)
    assert FreeSpaceEncoder().best(grid).azimuth_deg == pytest.approx(door_azimuth(0.9), abs=COL_DEG)


def test_a_hole_bounds_the_free_space_and_sounds_its_earcon():
    scene = Scene(camera=Camera(height_m=1.2, pitch_deg=20.0, max_range_m=8.0),
                  holes=(Hole(x_m=0.0, y_m=2.5, width_m=10.0, length_m=1.0),))
    enc = FreeSpaceEncoder()
    grid = scene.grid(ROWS, COLS)
    assert all(s.depth_m < 2.5 for s in enc.slices(grid))   # the pit 2.5 m ahead bounds every way
    cues = enc.encode(grid, enc.new_state())
    assert "hole" in [e.name for e in cues.events]


def test_a_wall_in_front_is_no_free_path_once_then_every_few_seconds():
    scene = Scene(camera=Camera(height_m=1.2, pitch_deg=10.0, max_range_m=8.0),
                  objects=(SceneObject(kind="wall", start_m=(-5.0, 0.8), end_m=(5.0, 0.8), height_m=2.2),))
    enc = FreeSpaceEncoder()
    state = enc.new_state()
    grid = scene.grid(ROWS, COLS)
    cues = [enc.encode(grid.at_time(k / 15), state) for k in range(90)]          # 6 s
    assert not any(c.voices for c in cues)
    times = [c.t for c in cues for e in c.events if e.name == "no_free_path"]
    assert times == pytest.approx([0.0, 3.0], abs=1 / 15 + 1e-9)
    unknown = scene.grid(ROWS, COLS).replace(distance=np.full((ROWS, COLS), np.nan, np.float32))
    assert FreeSpaceEncoder().best(unknown) is None                            # unknown is never free


def beacon_onsets(x, sr, f=880.0, hop=48, win=480):
    mono = x.sum(axis=1)
    frames = np.lib.stride_tricks.sliding_window_view(mono, win)[::hop]
    w = np.blackman(win)
    mag = np.abs(frames @ (np.exp(-2j * np.pi * f * np.arange(win) / sr) * w))
    db = 20 * np.log10(mag + 1e-12)
    on = db >= db.max() - 12
    return (np.flatnonzero(on[1:] & ~on[:-1]) + 1) * hop / sr


def azimuth_from_wav(x, sr, f=880.0):
    """The beacon's direction from its left/right level ratio, inverted through the pan law."""
    w = np.hanning(len(x))
    spec = np.abs(np.fft.rfft(x * w[:, None], axis=0))
    k = int(round(f * len(x) / sr))
    left, right = spec[k - 3:k + 4].max(axis=0)
    az = np.linspace(-90, 90, 18001)
    gl, gr = pan_gains(AudioParams(), az)
    ratio = 20 * np.log10(np.abs(gl) / np.maximum(np.abs(gr), 1e-12))
    return float(az[np.argmin(np.abs(ratio - 20 * np.log10(left / right)))])


@pytest.mark.parametrize("width, centre", [(1.0, -0.5), (1.2, -1.2), (0.7, -0.8)])
def test_the_rendered_beacon_points_at_the_doorway_and_its_rate_tells_the_depth(tmp_path, run_cli, width, centre):
    path = scene_toml(door_scene(width, centre), tmp_path / "door.toml")
    code, _, err = run_cli("render", path, "-o", tmp_path / "o.wav", "--preset", "freespace")
    assert code == 0, err
    x, sr = sf.read(str(tmp_path / "o.wav"), dtype="float64")
    x = x[int(0.1 * sr):]
    az = azimuth_from_wav(x, sr)
    ons = beacon_onsets(x, sr)
    rate = (len(ons) - 1) / (ons[-1] - ons[0])
    p = FreeSpaceParams()
    if width >= p.min_width_m:
        assert az == pytest.approx(door_azimuth(centre), abs=COL_DEG)
        assert rate == pytest.approx(rate_for(8.0, p.min_depth_m, p.far_m, p.rate_near_hz, p.rate_far_hz), rel=0.1)
    else:    # not free: straight ahead, up to the wall, a fast beacon
        assert az == pytest.approx(0.0, abs=1.0)
        assert abs(az - door_azimuth(centre)) > 3 * COL_DEG
        depth = FreeSpaceEncoder().best(door_scene(width, centre).grid(ROWS, COLS)).depth_m
        assert depth < WALL_Y
        assert rate == pytest.approx(rate_for(depth, p.min_depth_m, p.far_m, p.rate_near_hz, p.rate_far_hz), rel=0.1)


def walk_scene(objects, speed=1.0, start=0.0):
    """The scene approached at ``speed`` (objects move toward the camera), shifted ``start`` m nearer."""
    import dataclasses

    moved = tuple(dataclasses.replace(o, start_m=(o.start_m[0], o.start_m[1] - start),
                                      end_m=(o.end_m[0], o.end_m[1] - start), y_m=o.y_m - start,
                                      velocity_mps=(0.0, -speed)) for o in objects)
    return Scene(camera=door_scene(1.0, 0.0).camera, objects=moved, duration_s=3.0)


@pytest.mark.parametrize("width", [0.7, 0.45])
def test_walking_up_to_a_narrow_gap_it_is_never_offered(width):
    enc = FreeSpaceEncoder()
    state = enc.new_state()
    scene = walk_scene(door_scene(width, 0.25, y=4.0).objects)
    for k in range(0, 40, 2):                     # 4 m -> 1.4 m at 1 m/s
        t = k / 15
        best = enc.best(scene.grid(ROWS, COLS, t=t), state)
        wall_at = 4.0 - t - 0.1
        assert best is None or best.depth_m < wall_at + 0.6, (width, t, best)


def test_a_one_metre_door_25_cm_off_centre_is_offered_within_3_degrees_from_3_m():
    assert door_clearance(1.0, 0.25) >= 0.95
    for y in (3.0, 2.5, 2.0):
        best = FreeSpaceEncoder().best(door_scene(1.0, 0.25, y=y).grid(ROWS, COLS))
        assert best is not None and best.depth_m >= 7.0
        assert best.azimuth_deg == pytest.approx(door_azimuth(0.25, y), abs=3.0), y


@pytest.mark.parametrize("side", [-1, 1])
def test_passing_a_pole_the_beacon_keeps_at_least_0_4_m_from_it(side):
    x, y, r = side * 2.0 * math.tan(math.radians(9.0)), 2.0, 0.04
    scene = Scene(camera=door_scene(1.0, 0.0).camera,
                  objects=(SceneObject(kind="pole", x_m=x, y_m=y, radius_m=r, height_m=2.5),))
    best = FreeSpaceEncoder().best(scene.grid(ROWS, COLS))
    th = math.radians(best.azimuth_deg)
    clearance = abs(x * math.cos(th) - y * math.sin(th)) - r   # the beacon line's distance from the pole's surface
    assert clearance >= 0.4 and best.azimuth_deg * side < 0   # and on the pole's free side


def test_an_open_street_makes_no_beacon_and_the_min_width_moves_the_verdict():
    open_street = Scene(camera=door_scene(1.0, 0.0).camera).grid(ROWS, COLS)
    enc = FreeSpaceEncoder()
    assert not enc.encode(open_street, enc.new_state()).voices          # clear ahead: silence
    grid = door_scene(1.0, 0.0).grid(ROWS, COLS)
    assert FreeSpaceEncoder().best(grid).depth_m >= 7.5
    assert FreeSpaceEncoder(FreeSpaceParams(min_width_m=1.1)).best(grid).depth_m < 3.0   # 1.1 m > the door
