"""Grid modifiers: what each keeps, measured on rendered WAVs where it matters; preset syntax."""

import math

import numpy as np
import pytest

from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.inputs.timeline import scene_timeline
from sonify.modifiers import HIDDEN, MODIFIERS, FrontalSelector, Flashlight, MaxRange, apply_chain, build_chain
from sonify.pipeline import resolve
from sonify.preset import load_preset
from sonify.render.offline import render_offline
from sonify.scene import Camera, Scene, SceneObject

PRESET = '''[preset]
name = "mod-test"
encoder = "tonal"
{extra}
'''


def preset_file(tmp_path, extra=""):
    p = tmp_path / "p.toml"
    p.write_text(PRESET.format(extra=extra))
    return p


def pole(x, y, r=0.1):
    return SceneObject(kind="pole", x_m=x, y_m=y, radius_m=r, height_m=2.0)


def render(resolved, *objects, duration=1.0):
    s = Scene(camera=Camera(), objects=tuple(objects), duration_s=duration)
    return render_offline(scene_timeline(s, resolved, 15.0, None, {"kind": "test"}), resolved).rendered.audio


def rms_db(a):
    p = float(np.mean(a.astype(np.float64) ** 2))
    return 10 * math.log10(p) if p > 0 else -math.inf


FLASH = '[[modifier]]\nname = "flashlight"\nwidth_deg = 20.0\n'


def test_flashlight_obstacles_outside_the_cone_are_silent_in_the_wav(tmp_path):
    lit = resolve(load_preset(preset_file(tmp_path, FLASH)))
    plain = resolve(load_preset(preset_file(tmp_path)))
    centre = pole(0.0, 2.5)
    sides = (pole(-1.4, 2.5), pole(1.4, 2.5))       # at about +-29 deg: outside a 20 deg cone
    assert rms_db(render(plain, *sides)) > -60      # they do sound without the flashlight
    assert np.max(np.abs(render(lit, *sides))) == 0.0
    with_sides = render(lit, centre, *sides)
    alone = render(lit, centre)
    assert rms_db(alone) > -60
    assert np.array_equal(with_sides, alone)        # the side poles add nothing at all


def test_flashlight_cone_is_around_the_optical_axis():
    g = DepthGrid(np.full((15, 16), 2.0, np.float32), np.ones((15, 16)), 60, 45)
    out = Flashlight(Flashlight.Params(width_deg=20.0)).apply(g)
    lit = np.isfinite(out.distance)
    assert lit[7, 7] and lit[7, 8] and not lit[0, 0] and not lit[7, 0] and not lit[7, 15]
    assert np.array_equal(out.mask(HIDDEN), ~lit)          # silenced, and flagged as hidden (not free)
    az, el = np.meshgrid(g.azimuths_deg(), g.elevations_deg())
    off = np.degrees(np.arccos(1 / np.sqrt(1 + np.tan(np.radians(az)) ** 2 + np.tan(np.radians(el)) ** 2)))
    assert np.array_equal(lit, off <= 10.0) and 10 < lit.sum() < 40
    assert Flashlight(Flashlight.Params(width_deg=180.0)).apply(g).mask(HIDDEN).sum() == 0


def test_frontal_selector_keeps_only_the_nearest_object_ahead():
    s = Scene(camera=Camera(), objects=(
        SceneObject(kind="box", x_m=0.0, y_m=3.2, width_m=1.0, length_m=0.4, height_m=1.5),   # ahead, far
        SceneObject(kind="box", x_m=0.1, y_m=2.2, width_m=0.4, length_m=0.4, height_m=0.8),   # ahead, near
        SceneObject(kind="box", x_m=-1.1, y_m=1.5, width_m=0.4, length_m=0.4, height_m=1.2)))  # nearest, to the left
    g = s.grid(15, 16)
    out = FrontalSelector().apply(g)
    kept = np.isfinite(out.distance)
    assert kept.any()
    near_ahead = float(np.min(out.distance[kept]))
    assert near_ahead == pytest.approx(2.0, abs=0.25)            # the near box ahead, not the left one
    assert np.all(out.distance[kept] < 2.6)                     # nothing of the far box
    assert np.array_equal(out.mask(HIDDEN), np.isfinite(g.distance) & ~kept | (~np.isfinite(g.distance)))
    empty = Scene(camera=Camera(), objects=(pole(-1.2, 2.0),)).grid(15, 16)
    assert not np.isfinite(FrontalSelector().apply(empty).distance).any()   # nothing ahead: nothing


def test_max_range_makes_far_cells_free_and_says_so():
    d = np.array([[1.0, 2.5, np.inf, np.nan]], np.float32)
    g = DepthGrid(d, np.ones((1, 4)), 60, 45, max_range_m=8.0, columns={"ground_clear_m": np.array(
        [6.0, np.nan, 8.0, 1.0], np.float32)})
    out = MaxRange(MaxRange.Params(distance_m=2.0)).apply(g)
    assert out.distance[0, 0] == 1.0 and np.isposinf(out.distance[0, 1]) and np.isnan(out.distance[0, 3])
    assert out.max_range_m == 2.0                                # +inf now means: free out to 2 m
    assert list(np.nan_to_num(out.columns["ground_clear_m"], nan=-1)) == [2.0, -1, 2.0, 1.0]
    assert HIDDEN not in out.masks


def test_chain_applies_in_order_and_presets_reach_the_encoder(tmp_path):
    extra = FLASH + '\n[[modifier]]\nname = "max-range"\ndistance_m = 2.0\n'
    r = resolve(load_preset(preset_file(tmp_path, extra)))
    assert [m.name for m in r.modifiers] == ["flashlight", "max-range"]
    g = DepthGrid(np.full((15, 16), 3.0, np.float32), np.ones((15, 16)), 60, 45)
    assert not r.encode(g, r.new_encoder_state()).voices       # everything beyond 2 m
    assert r.as_json()["modifiers"] == [{"name": "flashlight", "width_deg": 20.0},
                                        {"name": "max-range", "distance_m": 2.0}]
    over = resolve(load_preset(preset_file(tmp_path, extra)).with_overrides(["modifier.2.distance_m=5"]))
    assert over.modifiers[1].params.distance_m == 5.0
    assert len(over.encode(g, over.new_encoder_state()).voices) > 0


@pytest.mark.parametrize("extra, message", [
    ('[[modifier]]\nname = "torch"\n', "name = 'torch' is not allowed"),
    ('[[modifier]]\nwidth_deg = 3.0\n', "name = None"),
    ('[[modifier]]\nname = "flashlight"\nwidth = 3.0\n', "unknown key 'width'"),
    ('[[modifier]]\nname = "flashlight"\nwidth_deg = 0\n', "width_deg = 0"),
    ('[[modifier]]\nname = "max-range"\ndistance_m = -1\n', "distance_m = -1"),
    ('[modifier]\nname = "flashlight"\n', "array of tables"),
])
def test_bad_modifier_tables_are_one_line(tmp_path, extra, message):
    path = preset_file(tmp_path, extra)
    with pytest.raises(ParameterError, match=message) as e:
        resolve(load_preset(path))
    assert "\n" not in str(e.value) and str(path) in str(e.value)


def test_set_needs_an_existing_modifier(tmp_path):
    p = load_preset(preset_file(tmp_path, FLASH))
    for bad in ("modifier.2.width_deg=5", "modifier.width_deg=5", "modifier.0.width_deg=5"):
        with pytest.raises(ParameterError, match="modifier.N.key"):
            p.with_overrides([bad])


def test_registry_and_direct_chain():
    assert set(MODIFIERS) == {"flashlight", "frontal-selector", "max-range"}
    chain = build_chain([{"name": "max-range", "distance_m": 1.5}], "here")
    g = DepthGrid(np.full((2, 2), 2.0, np.float32), np.ones((2, 2)), 60, 45)
    assert not np.isfinite(apply_chain(chain, g).distance).any()
    assert apply_chain((), g) is g
