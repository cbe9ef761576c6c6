"""varde-belt on scene files with known truth, measured on the rendered CSV and WAV.

The scenes (samples/scenes/belt/*.toml) place their obstacles 2 m ahead; :func:`scene_at` scales
every horizontal coordinate by D / 2 m, which moves them to D and keeps every angle, so each region
stays covered the same way at every distance. Walls are 2 cm thick: the grid's depth is D - 1 cm.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from hypothesis import given, settings
from hypothesis import strategies as st

from sonify.encoders.varde_belt import VardeBeltEncoder, VardeBeltParams
from sonify.cues import HapticFrame
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.haptics.params import BeltParams
from sonify.haptics.renderer import BeltRenderer
from sonify.haptics.schedule import BeltSchedule
from sonify.params import build, read_toml
from sonify.scene import Scene

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "samples" / "scenes" / "belt"
DISTANCES = [0.5, 1.0, 1.5, 2.0, 2.4, 2.8, 3.3, 4.5, 5.0, 6.5, 8.0]
FPS = 10


#: The seed's table 4 in metres (docs/architecture.md, Reference behaviours): free distance of the
#: straight path, (above, up to and including) m -> duty. "<= 1.7 m 100 %, 1.7-3.7 m 75 %,
#: 3.7-5.7 m 25 %, beyond 0 %" (an unknown path counts as blocked at 0 m: the first band).
SEED_BANDS = ((-np.inf, 1.7, 1.0), (1.7, 3.7, 0.75), (3.7, 5.7, 0.25), (5.7, np.inf, 0.0))
#: The same table read off by hand at every scene's wall depth z = D - 1 cm (DISTANCES below).
SEED_DUTY = {0.49: 1.0, 0.99: 1.0, 1.49: 1.0, 1.99: 0.75, 2.39: 0.75, 2.79: 0.75, 3.29: 0.75, 4.49: 0.25,
             4.99: 0.25, 6.49: 0.0, 7.99: 0.0}


def scene_at(name: str, distance_m: float) -> Scene:
    scene = Scene.load(SCENES / f"{name}.toml")
    k = distance_m / 2.0
    objs = tuple(dataclasses.replace(o, x_m=o.x_m * k, y_m=o.y_m * k, width_m=o.width_m * k,
                                     start_m=tuple(v * k for v in o.start_m), end_m=tuple(v * k for v in o.end_m))
                 for o in scene.objects)
    return dataclasses.replace(scene, objects=objs)


def run(scene: Scene, params: VardeBeltParams, shape=(12, 16), seconds=1.0, belt: BeltParams | None = None):
    """Encode a static scene for ``seconds`` at FPS; return (schedule, events)."""
    enc = VardeBeltEncoder(params)
    state = enc.new_state()
    grid = scene.grid(*shape)
    renderer = BeltRenderer(belt or BeltParams())
    events = []
    n = int(round(seconds * FPS))
    for k in range(n):
        cues = enc.encode(grid.replace(t=k / FPS), state)
        events += list(cues.events)
        renderer.feed_cues(cues)
    return renderer.finish(n / FPS), events


def expected(name: str, z: float) -> tuple[list[float], set[str]]:
    """Truth: per-motor duty (4 motors) and the alert names, from geometry and the seed's rules."""
    d = SEED_DUTY[round(z, 2)]
    head = z < 3.0 and name != "free-centre"  # a 3 m wall covers the head band when it blocks the centre
    if name == "free-left":
        return [d, d, 0, 0], {"head_height"} if head else set()
    if name == "free-right":
        return [0, 0, d, d], {"head_height"} if head else set()
    if name == "free-centre":
        return [0, 0, 0, 0], set()
    if name == "all-blocked":
        if z < 2.6:
            return [1, 1, 1, 1], {"no_free_path"} | ({"head_height"} if head else set())
        return [0, 0, 0, 0], {"head_height"} if head else set()
    raise KeyError(name)


@pytest.mark.parametrize("statistic", ["mode", "p90"])
@pytest.mark.parametrize("name", ["free-left", "free-right", "free-centre", "all-blocked"])
def test_scene_truth_on_csv_and_wav(tmp_path, name, statistic):
    for D in DISTANCES:
        z = D - 0.01
        sched, events = run(scene_at(name, D), VardeBeltParams(statistic=statistic))
        want, alerts = expected(name, z)
        csv = sched.write_csv(tmp_path / f"{name}-{D}.csv")
        back = BeltSchedule.read_csv(csv)
        assert back.motors == 4
        got = back.duty_at(0.5)
        assert got.tolist() == pytest.approx(want, abs=1e-6), f"{name} at {D} m ({statistic})"
        assert {e.name for e in events} == alerts, f"{name} at {D} m ({statistic})"
        # the PWM WAV: one channel per motor, each channel's mean equals the scheduled duty +-1 %
        wav = sched.write_wav(tmp_path / f"{name}-{D}.wav", mode="pwm")
        x, sr = sf.read(wav, always_2d=True)
        assert x.shape[1] == 4 and sr == BeltParams().sample_rate
        mean = x[int(0.1 * sr): int(0.9 * sr)].mean(axis=0)
        assert mean == pytest.approx(want, abs=0.01), f"{name} at {D} m ({statistic}): WAV means {mean}"


@pytest.mark.parametrize("statistic", ["mode", "p90"])
@pytest.mark.parametrize("D,alert", [(2.0, True), (2.4, True), (3.4, False), (4.5, False), (6.5, False), (8.0, False)])
def test_head_height_obstacle_alerts(D, alert, statistic):
    sched, events = run(scene_at("head-height", D), VardeBeltParams(statistic=statistic))
    names = [e.name for e in events]
    assert ("head_height" in names) == alert
    assert "no_free_path" not in names
    if alert:
        head = next(e for e in events if e.name == "head_height")
        assert head.t == 0.0 and head.data["distance_m"] == pytest.approx(D - 0.05, abs=0.05)
        # nothing hangs lower than 1.5 m this near: the path itself is free, the belt stays still
        assert sched.duty_at(0.5).tolist() == [0, 0, 0, 0]


@pytest.mark.parametrize("shape", [(6, 9), (24, 32), (48, 64)])
def test_regions_are_grid_fractions(shape):
    """Any grid size: the same scene gives the same decision."""
    sched, _ = run(scene_at("free-right", 3.3), VardeBeltParams(statistic="p90"), shape=shape, seconds=0.3)
    assert sched.duty_at(0.1).tolist() == [0, 0, 0.75, 0.75]


def test_two_motor_belt():
    sched, _ = run(scene_at("free-left", 1.5), VardeBeltParams(motors=2))
    assert sched.duty_at(0.5).tolist() == [1.0, 0.0]


def test_alert_repeats_while_condition_lasts():
    _, events = run(scene_at("all-blocked", 1.0), VardeBeltParams(alert_repeat_s=0.5), seconds=2.0)
    t = [e.t for e in events if e.name == "no_free_path"]
    assert t == pytest.approx([0.0, 0.5, 1.0, 1.5])  # from the first frame, then every 0.5 s


def test_steady_scene_produces_no_repeated_rows():
    sched, _ = run(scene_at("free-left", 2.4), VardeBeltParams(), seconds=3.0)
    rows = sched.rows()
    # opening rows (every motor), the two left motors off at the end, nothing in between
    assert [(t, m) for t, m, _ in rows] == [(0, 0), (0, 1), (0, 2), (0, 3), (3.0, 0), (3.0, 1)]
    for m in range(4):
        _, d = sched.motor_rows(m)
        assert np.all(np.diff(d) != 0)


def _grid(left, centre, right, head=np.inf, unknown=()):
    """A 12x16 grid with one value per region (head band: rows 0-2, cols 5-10)."""
    d = np.full((12, 16), np.inf, np.float32)
    d[3:, :5], d[3:, 5:11], d[3:, 11:] = left, centre, right
    d[:3, 5:11] = head
    for sl in unknown:
        d[sl] = np.nan
    return DepthGrid(d, np.ones_like(d), 54.0, 42.0)


def test_unknown_region_counts_as_blocked_never_free():
    enc = VardeBeltEncoder(VardeBeltParams(statistic="p90"))
    # centre blocked at 2 m, left unknown, right blocked at 3 m: go right (unknown is never the way)
    c = enc.encode(_grid(np.nan, 2.0, 3.0), enc.new_state())
    assert c.haptic.duty == (0, 0, 0.75, 0.75)
    # everything unknown: no free path, all motors on, and the alert says why
    c = enc.encode(_grid(np.nan, np.nan, np.nan, np.nan), enc.new_state())
    assert c.haptic.duty == (1, 1, 1, 1)
    nfp = next(e for e in c.events if e.name == "no_free_path")
    assert nfp.data["unknown"] == ["left", "centre", "right"]
    assert "head_unknown" in {e.name for e in c.events}
    # an unknown centre while the left is free: steer left at full intensity
    c = enc.encode(_grid(np.inf, np.nan, 1.0), enc.new_state())
    assert c.haptic.duty == (1, 1, 0, 0)


def test_hysteresis_keeps_side_and_intensity_steady():
    enc = VardeBeltEncoder(VardeBeltParams(statistic="p90", switch_margin_m=0.3, distance_hysteresis_m=0.15))
    state = enc.new_state()
    sides, duties = [], []
    # left and right alternate as the freer by 0.1 m; the centre obstacle hovers around 1.7 m
    for k in range(20):
        l, r = (4.0, 3.9) if k % 2 else (3.9, 4.0)
        c = enc.encode(_grid(l, 1.75 if k % 2 else 1.65, r).replace(t=k / 10), state)
        on = [i for i, x in enumerate(c.haptic.duty) if x > 0]
        sides.append(tuple(on))
        duties.append(max(c.haptic.duty))
    assert len(set(sides)) == 1, sides
    assert set(duties) == {1.0}, duties
    # a clearly freer side wins, and a clearly farther obstacle relaxes the intensity
    c = enc.encode(_grid(2.8, 2.0, 6.0).replace(t=3.0), state)
    assert c.haptic.duty == (0, 0, 0.75, 0.75)


@pytest.mark.parametrize("table,message", [
    ({"no_free_path_m": -1.0}, "no_free_path_m = -1.0 is not allowed: must be > 0"),
    ({"distances_m": [1.7, -3.7, 5.7]}, "distances_m = [1.7, -3.7, 5.7] is not allowed"),
    ({"duties": [1.2, 0.75, 0.25]}, "duties = [1.2, 0.75, 0.25] is not allowed: must be a list whose items are each >= 0 and <= 1"),
    ({"distances_m": [3.7, 1.7, 5.7]}, "must increase strictly"),
    ({"duties": [1.0, 0.5]}, "they must pair up"),
    ({"left_region": [0.25, 1.0, 0.0, 0.5]}, "left_region = [0.25, 1.0, 0.0, 0.5] overlaps centre_region"),
    ({"head_region": [0.0, 0.5, 0.3, 0.7]}, "head_region = [0.0, 0.5, 0.3, 0.7] overlaps left_region = [0.25, 1.0, 0.0, 0.3333]"),
    ({"right_region": [0.25, 1.0, 0.6667, 1.2]}, "right_region = [0.25, 1.0, 0.6667, 1.2] is not allowed"),
    ({"head_region": [-0.1, 0.2, 0.3, 0.7]}, "head_region = [-0.1, 0.2, 0.3, 0.7] is not allowed"),
    ({"centre_region": [0.5, 0.25, 0.3333, 0.6667]}, "needs row_top < row_bottom"),
    ({"motors": 3}, "motors = 3 is not allowed: must be even"),
    ({"statistic": "median"}, "statistic = 'median' is not allowed: must be one of 'nearest', 'mode', 'p90'"),
    ({"hysteresis": 1}, "unknown key 'hysteresis'"),
])
def test_bad_preset_values_are_one_line_errors(table, message):
    with pytest.raises(ParameterError) as e:
        build(VardeBeltParams, table, "presets/x.toml [encoder]")
    text = str(e.value)
    assert text.startswith("presets/x.toml [encoder]: ") and message in text and "\n" not in text


def test_shipped_preset_builds_and_matches_the_seed():
    t = read_toml(ROOT / "presets" / "varde-belt.toml")
    assert t["preset"]["encoder"] == "varde-belt"
    p = build(VardeBeltParams, t["encoder"], "varde-belt.toml [encoder]")
    build(BeltParams, t["belt"], "varde-belt.toml [belt]")
    assert (p.no_free_path_m, p.head_alert_m, p.distances_m, p.duties) == (2.6, 3.0, (1.7, 3.7, 5.7), (1.0, 0.75, 0.25))
    # the encoder's intensity against the seed's table, just inside each band's edges (a grid
    # holds float32 metres: 1.7 itself is stored as 1.70000005 m, past the edge)
    for z, want in ((0.5, 1.0), (1.69, 1.0), (1.71, 0.75), (3.69, 0.75), (3.71, 0.25), (5.69, 0.25),
                    (5.71, 0.0), (9.0, 0.0)):
        enc = VardeBeltEncoder(VardeBeltParams(statistic="p90"))
        c = enc.encode(_grid(np.inf, z, np.inf), enc.new_state())
        assert max(c.haptic.duty) == want, f"straight path free to {z} m"


def test_region_too_small_for_the_grid_is_a_clear_error():
    enc = VardeBeltEncoder(VardeBeltParams(statistic="mode"))  # the seed's image regions
    with pytest.raises(ParameterError, match="covers no cell of a 2x2 grid"):
        enc.encode(DepthGrid(np.full((2, 2), np.inf, np.float32), np.ones((2, 2), np.float32), 54, 42),
                   enc.new_state())


def test_encoder_outputs_linear_haptic_frames_only():
    enc = VardeBeltEncoder()
    c = enc.encode(scene_at("free-left", 2.0).grid(12, 16), enc.new_state())
    assert isinstance(c.haptic, HapticFrame) and c.haptic.layout == "linear" and c.haptic.motors == 4
    assert len(c.bank) == 0


def test_shipped_belt_table_kicks_the_low_duty_and_keeps_the_mean(tmp_path):
    """With the preset's [belt] (ERM kick 20 ms below 50 %), 25 % starts with a kick, then holds."""
    t = read_toml(ROOT / "presets" / "varde-belt.toml")
    belt = build(BeltParams, t["belt"], "varde-belt.toml [belt]")
    enc_params = build(VardeBeltParams, t["encoder"], "varde-belt.toml [encoder]")
    sched, _ = run(scene_at("free-right", 4.5), enc_params, belt=belt)
    back = BeltSchedule.read_csv(sched.write_csv(tmp_path / "k.csv"))
    assert [(round(t, 3), m, d) for t, m, d in back.rows()] == [
        (0.0, 0, 0.0), (0.0, 1, 0.0), (0.0, 2, 1.0), (0.0, 3, 1.0), (0.02, 2, 0.25), (0.02, 3, 0.25),
        (1.0, 2, 0.0), (1.0, 3, 0.0)]
    x, sr = sf.read(sched.write_wav(tmp_path / "k.wav"), always_2d=True)
    assert x[int(0.1 * sr): int(0.9 * sr)].mean(axis=0) == pytest.approx([0, 0, 0.25, 0.25], abs=0.01)


@pytest.mark.parametrize("statistic,duty", [("mode", {(0, 0, 0, 0)}), ("p90", {(1, 1, 0, 0), (0, 0, 1, 1)})])
def test_thin_pole_ahead_mode_misses_it_p90_does_not(statistic, duty):
    """A 20 cm pole 1.5 m straight ahead covers a few cells of the centre region: the seed's mode sees
    the free majority (a documented limitation of the seed); p90, the nearest 10 %, steers around it."""
    base = Scene.load(SCENES / "free-centre.toml")
    pole = dataclasses.replace(base.objects[0], kind="pole", x_m=0.0, y_m=1.5, radius_m=0.1, height_m=2.0)
    sched, _ = run(dataclasses.replace(base, objects=(pole,)), VardeBeltParams(statistic=statistic), seconds=0.3)
    assert tuple(sched.duty_at(0.1)) in duty


def test_never_stays_on_a_blocked_path_for_the_margin():
    enc = VardeBeltEncoder(VardeBeltParams(statistic="p90", switch_margin_m=0.3))
    state = enc.new_state()
    assert enc.encode(_grid(2.9, 2.8, 2.85), state).haptic.duty == (0, 0, 0, 0)  # centre, within the margin
    # the centre closes in below the no-free-path distance; the left is only a little freer: go left now
    c = enc.encode(_grid(2.75, 2.5, 2.2).replace(t=0.1), state)
    assert c.haptic.duty == (0.75, 0.75, 0, 0) and not c.events


_values = st.one_of(st.just(np.inf), st.just(np.nan), st.floats(0.3, 9.0))


@settings(max_examples=200, deadline=None)
@given(left=_values, centre=_values, right=_values, statistic=st.sampled_from(["mode", "p90"]))
def test_decision_rules_for_any_region_values(left, centre, right, statistic):
    """Fresh state, uniform regions: the seed's rules, with unknown counted as blocked at 0 m."""
    enc = VardeBeltEncoder(VardeBeltParams(statistic=statistic))
    c = enc.encode(_grid(left, centre, right), enc.new_state())
    dist = {k: (0.0 if np.isnan(v) else v) for k, v in (("left", left), ("centre", centre), ("right", right))}
    if statistic == "mode":  # the grey levels: whatever rounds to grey 0 (7 m and a little nearer) is free
        def grey(v):
            return (1 / v - 1 / 7.0) / (1 / 1.7 - 1 / 7.0) * 255 if v > 0 else np.inf
        dist = {k: np.inf if grey(v) < 0.5 else v for k, v in dist.items()}
    names = {e.name for e in c.events}
    duty = c.haptic.duty
    if all(v < 2.6 - 0.02 for v in dist.values()):
        assert duty == (1, 1, 1, 1) and "no_free_path" in names
        return
    if any(v > 2.6 + 0.02 for v in dist.values()):
        assert "no_free_path" not in names
        best = max(dist.values())
        on_left, on_right = duty[0] > 0, duty[2] > 0
        assert not (on_left and on_right)
        if on_left:
            assert dist["left"] > 0 and dist["left"] >= best - 0.3 and dist["left"] > dist["centre"] + 0.3
        if on_right:
            assert dist["right"] > 0 and dist["right"] >= best - 0.3 and dist["right"] > dist["centre"] + 0.3
        if on_left or on_right:
            band = [d for lo, hi, d in SEED_BANDS if lo < dist["centre"] <= hi]
            assert max(duty) in band or abs(dist["centre"] - 1.7) < 0.02 \
                or abs(dist["centre"] - 3.7) < 0.05 or abs(dist["centre"] - 5.7) < 0.1
        elif dist["centre"] < best - 0.3:
            # the freer side was not taken: only because the centre obstacle is beyond the table
            assert dist["centre"] > 5.7


@pytest.mark.parametrize("statistic,slack", [("p90", 0.0), ("mode", 0.1)])
def test_walking_towards_the_wall_steps_up_the_intensity_on_time(tmp_path, statistic, slack):
    """Free left, the wall approaching from 6.5 m at 1 m/s: the CSV changes at the table's distances."""
    enc = VardeBeltEncoder(VardeBeltParams(statistic=statistic))
    state, renderer, events = enc.new_state(), BeltRenderer(BeltParams()), []
    for k in range(60):
        D = 6.5 - k / 10
        cues = enc.encode(scene_at("free-left", D).grid(12, 16, t=k / 10), state)
        events += cues.events
        renderer.feed_cues(cues)
    back = BeltSchedule.read_csv(renderer.finish(6.0).write_csv(tmp_path / "walk.csv"))
    for m in (0, 1):
        t, d = back.motor_rows(m)
        assert d.tolist() == [0, 0.25, 0.75, 1.0, 0]
        # depth D - 0.01 m reaches 5.7, 3.7, 1.7 m at t = 0.8, 2.8, 4.8 s
        assert t.tolist() == pytest.approx([0.0, 0.8, 2.8, 4.8, 6.0], abs=slack + 1e-6)
    for m in (2, 3):
        assert back.motor_rows(m)[1].tolist() == [0]
    head = [e.t for e in events if e.name == "head_height"]
    assert head[0] == pytest.approx(3.5 + 0.1, abs=slack + 1e-6)  # entered at 3.5 s, held 0.1 s and head[1] == pytest.approx(head[0] + 2.0)
    assert "no_free_path" not in {e.name for e in events}


@pytest.mark.parametrize("statistic", ["nearest", "p90", "mode"])
@pytest.mark.parametrize("where", ["walls", "all-blocked scene"])
def test_no_free_path_means_every_heading_strictly_nearer(statistic, where):
    """"Every heading nearer than no_free_path_m": a heading exactly at the threshold is not
    blocked. The headings' distances are read from the encoder itself (a far threshold), then the
    threshold is set to exactly the farthest of them: no "no free path"; a micrometre more: all
    motors on and the alert."""
    grid = _grid(2.0, 2.2, 2.4) if where == "walls" else scene_at("all-blocked", 2.0).grid(12, 16)
    enc = VardeBeltEncoder(VardeBeltParams(statistic=statistic, no_free_path_m=50.0))
    state = enc.new_state()
    enc.encode(grid, state)
    far = max(state["distances"][n] for n in ("left", "centre", "right"))
    assert 1.9 < far < 2.5
    enc = VardeBeltEncoder(VardeBeltParams(statistic=statistic, no_free_path_m=far))
    c = enc.encode(grid, enc.new_state())
    assert "no_free_path" not in {e.name for e in c.events} and c.haptic.duty != (1, 1, 1, 1)
    enc = VardeBeltEncoder(VardeBeltParams(statistic=statistic, no_free_path_m=far + 1e-6))
    c = enc.encode(grid, enc.new_state())
    assert "no_free_path" in {e.name for e in c.events} and c.haptic.duty == (1, 1, 1, 1)
