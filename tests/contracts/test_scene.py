import math

import numpy as np
import pytest

from sonify.errors import InputError, ParameterError
from sonify.scene import Camera, Hole, Scene, SceneObject


def level_camera(**kw):
    return Camera(pitch_deg=0.0, **kw)


@pytest.mark.parametrize("y", [1.0, 2.5, 5.0, 7.5])
def test_frontal_box_depth_is_exact(y):
    box = SceneObject(kind="box", x_m=0, y_m=y, width_m=1.0, length_m=0.2, height_m=2.4)
    g = Scene(camera=level_camera(), objects=(box,)).grid(9, 8)
    centre = g.distance[4, 3:5]
    assert np.allclose(centre, y - 0.1, atol=1e-5)


def test_ground_is_safe_and_sky_free():
    g = Scene(camera=Camera(pitch_deg=20)).grid(10, 10)
    assert np.all(np.isposinf(g.distance))
    assert not g.mask("hole").any()


def test_pole_on_the_left_is_in_left_columns():
    pole = SceneObject(kind="pole", x_m=-1.0, y_m=3.0, radius_m=0.1, height_m=3.0)
    g = Scene(camera=level_camera(), objects=(pole,)).grid(6, 8)
    cols = np.flatnonzero(np.isfinite(g.distance).any(axis=0))
    assert cols.max() < 4
    assert math.isclose(np.nanmin(g.distance[np.isfinite(g.distance)]), 2.9, rel_tol=0.01)


def test_moving_person_approaches():
    p = SceneObject(kind="person", x_m=0, y_m=6.0, velocity_mps=(0.0, -1.0))
    s = Scene(camera=level_camera(), objects=(p,))
    d = [float(np.min(s.grid(6, 6, t).distance)) for t in (0.0, 1.0, 2.0)]
    assert np.allclose(d, [5.75, 4.75, 3.75], atol=0.03)  # ray sampling of a cylinder
    assert d[0] > d[1] > d[2]


def test_hole_is_finite_and_flagged():
    s = Scene(camera=Camera(pitch_deg=25), holes=(Hole(x_m=0, y_m=2.5, width_m=1.5, length_m=1.0, depth_m=0.5),))
    g = s.grid(12, 12)
    hole = g.mask("hole")
    assert hole.any()
    assert np.all(np.isfinite(g.distance[hole]))
    assert np.all(np.isposinf(g.distance[~hole]))


def test_low_objects_ignored_with_min_height():
    kerb = SceneObject(kind="box", x_m=0, y_m=2.0, width_m=2, length_m=0.3, height_m=0.10)
    s = Scene(camera=Camera(height_m=0.1, pitch_deg=0), objects=(kerb,))
    assert np.isfinite(s.grid(8, 8).distance).any()
    assert not np.isfinite(s.grid(8, 8, min_height_m=0.15).distance).any()


@pytest.mark.parametrize("roll", [20.0, -20.0, 0.0])
def test_roll_tilts_a_centred_pole_by_the_roll_angle_and_the_right_way(roll):
    """Positive roll = clockwise as the wearer sees it, so the world turns anticlockwise in the
    image: a vertical pole's top leans left. Its column, row by row, moves by tan(roll) * fx / fy
    pixels per row (fx, fy of the 64x48, 60x45 degree view)."""
    pole = SceneObject(kind="pole", x_m=0, y_m=3.0, radius_m=0.05, height_m=3.0)
    cast = Scene(camera=Camera(pitch_deg=0, roll_deg=roll), objects=(pole,)).cast(64, 48)
    rows = [r for r in range(48) if (cast.label[r] == 1).any()]
    assert len(rows) >= 40, f"the pole crosses only rows {rows}"  # no empty row gets compared
    centre = np.array([np.flatnonzero(cast.label[r] == 1).mean() for r in rows])
    slope = np.polyfit(rows, centre, 1)[0]
    fx, fy = 32 / math.tan(math.radians(30)), 24 / math.tan(math.radians(22.5))
    assert slope == pytest.approx(math.tan(math.radians(roll)) * fx / fy, abs=0.02)
    top, bottom = centre[rows.index(5)], centre[rows.index(42)]
    if roll > 0:
        assert top < 31.5 - 4 and bottom > 31.5 + 4   # top left of centre, bottom right
    elif roll < 0:
        assert top > 31.5 + 4 and bottom < 31.5 - 4
    else:
        assert top == bottom == 31.5


def test_scene_file_round_trip(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[scene]\nname = "x"\nduration_s = 3\n[camera]\nheight_m = 1.0\n'
                 '[[object]]\nkind = "wall"\nstart_m = [-1, 2]\nend_m = [1, 2]\n[[hole]]\ny_m = 4\n')
    s = Scene.load(f)
    assert s.name == "x" and s.duration_s == 3 and s.objects[0].kind == "wall" and len(s.holes) == 1


@pytest.mark.parametrize("text, message", [
    ('[camera]\nheight_m = -1\n', "height_m = -1"),
    ('[[object]]\nkind = "tree"\n', "kind = 'tree'"),
    ('[[object]]\ncolour = 3\n', "unknown key 'colour'"),
    ('[[object]]\nkind = "wall"\n', "wall needs"),
    ('[weather]\nrain = true\n', "unknown table 'weather'"),
    ('[scene]\nduration_s = 0\n', "duration_s"),
    ('this is = not toml [', "not valid TOML"),
])
def test_bad_scene_files_name_file_and_key(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises((ParameterError, InputError), match=message) as e:
        Scene.load(f)
    assert "bad.toml" in str(e.value) and "\n" not in str(e.value)
