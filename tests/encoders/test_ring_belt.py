"""ring-belt: the motor whose sector holds an obstacle's azimuth, the curve's duty, at most M on.

Uses samples/scenes/belt/ring-poles.toml (a 120 degree waist camera; five poles at known azimuth
and range); single-pole cases keep one of its poles and move it.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sonify.encoders.ring_belt import RingBeltEncoder, RingBeltParams, sector_of_azimuth
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.haptics.params import BeltParams
from sonify.haptics.renderer import BeltRenderer
from sonify.params import build, read_toml
from sonify.scene import Scene

ROOT = Path(__file__).resolve().parents[2]
POLES = Scene.load(ROOT / "samples" / "scenes" / "belt" / "ring-poles.toml")
SHAPE = (12, 32)
# (azimuth, range) of each pole of the scene, and its expected ring motor for 8 and 16 motors
TRUTH = [(-45, 3.5), (-22, 1.5), (0, 2.5), (22, 0.8), (45, 1.8)]


def one_pole(azimuth_deg: float, range_m: float) -> Scene:
    pole = POLES.objects[0]
    a = math.radians(azimuth_deg)
    return dataclasses.replace(POLES, objects=(dataclasses.replace(pole, x_m=range_m * math.sin(a),
                                                                   y_m=range_m * math.cos(a)),))


def frames(scene: Scene, enc: RingBeltEncoder, seconds=1.0, fps=10):
    state = enc.new_state()
    for k in range(int(round(seconds * fps))):
        t = k / fps
        yield enc.encode(scene.grid(*SHAPE, t=t), state)


@pytest.mark.parametrize("motors,azimuth,motor", [
    (8, -45, 7), (8, -10, 0), (8, 0, 0), (8, 10, 0), (8, 45, 1), (8, 55, 1), (8, -55, 7),
    (16, -45, 14), (16, -22, 15), (16, 0, 0), (16, 22, 1), (16, 45, 2),
    (4, -40, 0), (4, 50, 1), (4, -50, 3),
])
def test_obstacle_at_azimuth_drives_the_motor_whose_sector_holds_it(motors, azimuth, motor):
    enc = RingBeltEncoder(RingBeltParams(motors=motors))
    sched = BeltRenderer().render(frames(one_pole(azimuth, 2.5), enc), 1.0)
    duty = sched.duty_at(0.5)
    assert sched.layout == "ring" and sched.motors == motors
    assert np.flatnonzero(duty).tolist() == [motor]
    assert duty[motor] == 0.5  # front surface at 2.4 m: the curve's (2, 3] m step
    assert int(sector_of_azimuth(azimuth, motors)) == motor


@pytest.mark.parametrize("range_m,duty", [(0.7, 1.0), (1.6, 0.75), (2.6, 0.5), (3.6, 0.25), (5.0, 0.0), (9.0, 0.0)])
def test_duty_follows_the_curve(range_m, duty):
    enc = RingBeltEncoder(RingBeltParams())
    c = list(frames(one_pole(0, range_m + 0.1), enc, seconds=0.1))[0]
    assert c.haptic.duty[0] == duty and sum(c.haptic.duty) == duty


def test_linear_curve_interpolates():
    enc = RingBeltEncoder(RingBeltParams(curve="linear", distances_m=(1.0, 3.0), duties=(1.0, 0.2)))
    c = list(frames(one_pole(0, 2.1), enc, seconds=0.1))[0]
    # front surface at 2.0 m on the axis: halfway -> 0.6 (cell-centre ray range is within 1 %)
    assert c.haptic.duty[0] == pytest.approx(0.6, abs=0.01)


@pytest.mark.parametrize("max_on", [1, 2, 3, 5])
def test_never_more_than_max_on_nearest_first(max_on):
    enc = RingBeltEncoder(RingBeltParams(motors=16, max_on=max_on, distances_m=(1.0, 2.0, 3.0, 4.0)))
    motors = [14, 15, 0, 1, 2]
    by_range = [m for _, m in sorted(zip([r for _, r in TRUTH], motors))]
    sched = BeltRenderer().render(frames(POLES, enc), 1.0)
    on = np.flatnonzero(sched.duty_at(0.5)).tolist()
    assert sorted(on) == sorted(by_range[:max_on])


def test_max_on_holds_at_every_instant_of_a_moving_scene():
    # poles walking past: the nearest set changes often; the schedule never has more than M on
    moving = dataclasses.replace(POLES, objects=tuple(
        dataclasses.replace(o, velocity_mps=(0.3 * (-1) ** i, -0.4)) for i, o in enumerate(POLES.objects)))
    enc = RingBeltEncoder(RingBeltParams(motors=16, max_on=2))
    sched = BeltRenderer().render(frames(moving, enc, seconds=3.0), 3.0)
    on = np.zeros(16, bool)
    worst = 0
    for t in np.unique(sched.t_s):
        for _, m, d in [r for r in sched.rows() if r[0] == t]:
            on[m] = d > 0
        worst = max(worst, int(on.sum()))
    assert 1 <= worst <= 2


def test_motors_behind_the_camera_stay_off():
    enc = RingBeltEncoder(RingBeltParams(motors=8, max_on=8, distances_m=(10.0,), duties=(1.0,)))
    sched = BeltRenderer().render(frames(POLES, enc, seconds=0.3), 0.3)
    # a 120 degree view reaches sectors 6 (-90), 7, 0, 1, 2 (+90) only at their edges; 3, 4, 5 never
    assert sched.duty_at(0.1)[[3, 4, 5]].tolist() == [0, 0, 0]
    assert all(m not in (3, 4, 5) for _, m, d in sched.rows() if d > 0)


def test_pulse_mode_encodes_distance_as_rate():
    enc = RingBeltEncoder(RingBeltParams(mode="pulse", pulse_max_hz=8.0, pulse_min_hz=1.0))
    near = list(frames(one_pole(0, 0.8), enc, seconds=0.1))[0].haptic
    far = list(frames(one_pole(0, 3.6), enc, seconds=0.1))[0].haptic
    assert near.duty[0] == far.duty[0] == 1.0
    assert near.pulse_hz[0] == pytest.approx(8.0) and far.pulse_hz[0] == pytest.approx(1.0 + 7.0 * 0.25)
    # rendered: on/off rows at the pulse rate, each pulse at least the minimum on-time
    enc = RingBeltEncoder(RingBeltParams(mode="pulse"))
    sched = BeltRenderer().render(frames(one_pole(0, 0.8), enc, seconds=1.0), 1.0)
    t, d = sched.motor_rows(0)
    ons = t[d > 0]
    assert np.diff(ons) == pytest.approx(np.full(len(ons) - 1, 1 / 8.0))


def test_unknown_sector_is_never_free():
    d = np.full((12, 32), np.inf, np.float32)
    d[:, 14:18] = np.nan  # the straight-ahead columns unmeasured (a texture-less wall?)
    enc = RingBeltEncoder(RingBeltParams(unknown_distance_m=1.5, unknown_pulse_hz=2.0))
    c = enc.encode(DepthGrid(d, np.ones_like(d), 120.0, 60.0), enc.new_state())
    assert c.haptic.duty[0] == 0.75 and c.haptic.pulse_hz[0] == 2.0  # as an obstacle at 1.5 m, pulsing
    d[:] = np.nan
    c = enc.encode(DepthGrid(d, np.ones_like(d), 120.0, 60.0), enc.new_state())
    assert [e.name for e in c.events] == ["no_depth"]


@pytest.mark.parametrize("table,message", [
    ({"max_on": 9}, "max_on = 9 is not allowed: must be <= motors = 8"),
    ({"distances_m": [-1.0, 2.0, 3.0, 4.0]}, "distances_m = [-1.0, 2.0, 3.0, 4.0] is not allowed"),
    ({"duties": [1.5, 0.75, 0.5, 0.25]}, "duties = [1.5, 0.75, 0.5, 0.25] is not allowed"),
    ({"pulse_max_hz": 40.0}, "pulse_max_hz = 40.0 is not allowed: must be > 0 and <= 16"),
    ({"rows": [0.8, 0.2]}, "rows = [0.8, 0.2] is not allowed: needs top < bottom"),
    ({"mode": "blink"}, "mode = 'blink' is not allowed"),
])
def test_bad_preset_values(table, message):
    with pytest.raises(ParameterError) as e:
        build(RingBeltParams, table, "ring.toml [encoder]")
    assert message in str(e.value) and "\n" not in str(e.value)


def test_shipped_preset_builds():
    t = read_toml(ROOT / "presets" / "ring-belt.toml")
    assert t["preset"]["encoder"] == "ring-belt"
    p = build(RingBeltParams, t["encoder"], "ring-belt.toml [encoder]")
    b = build(BeltParams, t["belt"], "ring-belt.toml [belt]")
    assert p.motors == 8 and b.wav_mode == "carrier" and b.carrier_hz == 250.0


def test_intensity_hysteresis_on_a_curve_step():
    enc = RingBeltEncoder(RingBeltParams(hysteresis_m=0.1))
    state = enc.new_state()
    seq = []
    for k, r in enumerate([1.95, 2.05, 1.97, 2.06, 2.3, 1.9]):  # pole surface range around the 2 m step
        d = np.full((12, 32), np.inf, np.float32)
        d[5:7, 15:17] = r / 1.0  # near the axis: range ~ depth
        c = enc.encode(DepthGrid(d, np.ones_like(d), 120.0, 60.0, t=k / 10), state)
        seq.append(c.haptic.duty[0])
    assert seq == [0.75, 0.75, 0.75, 0.75, 0.5, 0.75]


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), motors=st.sampled_from([4, 8, 16]), max_on=st.integers(1, 4))
def test_random_grids_never_exceed_max_on(seed, motors, max_on):
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.3, 6.0, (12, 32)).astype(np.float32)
    d[rng.random((12, 32)) < 0.3] = np.inf
    d[rng.random((12, 32)) < 0.2] = np.nan
    enc = RingBeltEncoder(RingBeltParams(motors=motors, max_on=max_on))
    state = enc.new_state()
    c = enc.encode(DepthGrid(d, np.ones_like(d), 120.0, 60.0), state)
    on = [i for i, x in enumerate(c.haptic.duty) if x > 0]
    assert len(on) <= max_on
    # the ones on are the nearest sectors within the curve's reach
    near = state["nearest_m"]
    left_out = [i for i in range(motors) if i not in on and near[i] <= 4.0]
    if left_out:
        assert len(on) == max_on and max(near[on]) <= min(near[left_out])
