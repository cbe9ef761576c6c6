"""lechal: a shoe camera; only obstacles taller than 15 cm, in the corridor, within 5 m count."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from sonify.encoders.lechal import LeChalEncoder, LeChalParams
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.haptics.params import BeltParams
from sonify.haptics.renderer import BeltRenderer
from sonify.params import build, read_toml
from sonify.scene import Scene

ROOT = Path(__file__).resolve().parents[2]
PRESET = read_toml(ROOT / "presets" / "lechal.toml")
SCENE = Scene.load(ROOT / "samples" / "scenes" / "belt" / "lechal-kerb-and-box.toml")
ROWS, COLS, MIN_H = PRESET["grid"]["rows"], PRESET["grid"]["cols"], PRESET["grid"]["min_height_m"]


def only(*names: str) -> Scene:
    return dataclasses.replace(SCENE, objects=tuple(o for o in SCENE.objects if o.name in names))


def encode(scene: Scene, params: LeChalParams | None = None, min_height_m: float = MIN_H):
    enc = LeChalEncoder(params or build(LeChalParams, PRESET["encoder"], "lechal.toml [encoder]"))
    return enc.encode(scene.grid(ROWS, COLS, min_height_m=min_height_m), enc.new_state())


def test_preset_is_shoe_height_with_the_15cm_threshold():
    assert PRESET["preset"]["encoder"] == "lechal"
    assert PRESET["camera"]["height_m"] <= 0.15 and MIN_H == 0.15
    build(BeltParams, PRESET["belt"], "lechal.toml [belt]")


@pytest.mark.parametrize("names,duty", [
    ((), 0.0),
    (("kerb-stone",), 0.0),          # 10 cm: lower than 15 cm, ignored
    (("box-30cm",), 0.3),            # 30 cm at 4 m in the corridor: the (3, 5] m band
    (("side-pole",), 0.0),           # 1.5 m to the side: outside the corridor
    (("far-wall",), 0.0),            # 7 m: beyond the 5 m range
    (("kerb-stone", "box-30cm", "side-pole", "far-wall"), 0.3),
])
def test_only_tall_obstacles_in_range_count(names, duty):
    c = encode(only(*names))
    assert c.haptic.motors == 1 and c.haptic.duty == (duty,)


def test_the_kerb_counts_without_the_height_threshold():
    params = dataclasses.replace(build(LeChalParams, PRESET["encoder"], "lechal.toml"), min_height_m=0.0)
    assert encode(only("kerb-stone"), params, min_height_m=0.0).haptic.duty == (0.6,)


@pytest.mark.parametrize("height,y,duty", [(0.10, 2.0, 0.0), (0.20, 2.0, 0.6), (0.10, 4.0, 0.0), (0.20, 4.0, 0.3),
                                           (0.10, 0.8, 0.0), (0.20, 0.8, 1.0)])
def test_the_15cm_rule_holds_per_cell_on_a_grid_that_kept_the_low_points(height, y, duty):
    """A producer that did not remove low points (the grid's min height 0): the encoder's own
    15 cm rule, from the cells' height spans, still ignores a 10 cm kerb but not a 20 cm box."""
    kerb = dataclasses.replace(next(o for o in SCENE.objects if o.name == "kerb-stone"), height_m=height, y_m=y)
    grid = dataclasses.replace(SCENE, objects=(kerb,)).grid(ROWS, COLS, min_height_m=0.0)
    assert np.isfinite(grid.distance).any()          # the grid itself reports the kerb
    enc = LeChalEncoder(build(LeChalParams, PRESET["encoder"], "lechal.toml [encoder]"))
    assert enc.encode(grid, enc.new_state()).haptic.duty == (duty,)


@pytest.mark.parametrize("y,duty", [(0.8, 1.0), (2.0, 0.6), (3.5, 0.3), (4.8, 0.3), (6.0, 0.0)])
def test_nearer_obstacles_count_too(y, duty):
    box = next(o for o in SCENE.objects if o.name == "box-30cm")
    scene = dataclasses.replace(SCENE, objects=(dataclasses.replace(box, y_m=y),))
    assert encode(scene).haptic.duty == (duty,)


@pytest.mark.parametrize("x,duty", [(-0.25, (0.3, 0.0)), (0.25, (0.0, 0.3)), (0.0, (0.3, 0.3))])
def test_left_right_pair(x, duty):
    box = next(o for o in SCENE.objects if o.name == "box-30cm")
    scene = dataclasses.replace(SCENE, objects=(dataclasses.replace(box, x_m=x, width_m=0.2),))
    params = build(LeChalParams, dict(PRESET["encoder"], motors=2), "lechal [encoder]")
    c = encode(scene, params)
    assert c.haptic.layout == "linear" and c.haptic.duty == duty


def test_unknown_corridor_is_never_free():
    d = np.full((ROWS, COLS), np.nan, np.float32)
    enc = LeChalEncoder(LeChalParams())
    c = enc.encode(DepthGrid(d, np.zeros_like(d), 60.0, 45.0), enc.new_state())
    assert c.haptic.duty == (0.6,) and c.haptic.pulse_hz == (2.0,)
    assert [e.name for e in c.events] == ["no_depth"]
    sched = BeltRenderer().render([(0.0, c.haptic), (0.5, c.haptic)], 1.0)
    t, duty = sched.motor_rows(0)
    assert duty.tolist() == [0.6, 0, 0.6, 0] and t.tolist() == pytest.approx([0, 0.25, 0.5, 0.75])


def test_bad_values():
    with pytest.raises(ParameterError, match="motors = 3 is not allowed: must be one of 1, 2"):
        build(LeChalParams, {"motors": 3}, "lechal [encoder]")
    with pytest.raises(ParameterError, match="must end at or before max_distance_m = 4.0"):
        build(LeChalParams, {"max_distance_m": 4.0}, "lechal [encoder]")


def test_seed_band_literally_ignores_nearer_obstacles():
    box = next(o for o in SCENE.objects if o.name == "box-30cm")
    near = dataclasses.replace(SCENE, objects=(dataclasses.replace(box, y_m=2.0),))
    params = build(LeChalParams, dict(PRESET["encoder"], min_distance_m=3.0), "lechal [encoder]")
    assert encode(near, params).haptic.duty == (0.0,)
    assert encode(SCENE, params).haptic.duty == (0.3,)
