"""Belt decisions a careful guide would make, measured on `sonify render ... --belt OUT.csv`:
the final duties read from the CSV in the middle of the render (not its end-of-schedule rows) and
the events from the sidecar, on scene files (exact truth) and on synthetic stereo pairs rendered
from the same scenes (what the walker's camera gives: 63 mm baseline, 640x480)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from sonify.haptics.schedule import BeltSchedule
from sonify.scene import Scene
from sonify.stereo.synthetic import render_stereo

# the varde-belt preset's camera (waist, 10 degrees down, the seed's 54 x 42 degree view)
CAMERA = """[scene]
name = "{name}"
duration_s = 1.0

[camera]
height_m = 1.0
pitch_deg = 10.0
hfov_deg = 54.0
vfov_deg = 42.0
max_range_m = 10.0
"""


def wall(x0: float, x1: float, y: float, height: float = 3.0) -> str:
    return (f'[[object]]\nkind = "wall"\nstart_m = [{x0}, {y}]\nend_m = [{x1}, {y}]\n'
            f'thickness_m = 0.05\nheight_m = {height}\n')


def box(x: float, y: float, width: float, height: float) -> str:
    return (f'[[object]]\nkind = "box"\nx_m = {x}\ny_m = {y}\nwidth_m = {width}\nlength_m = 0.3\n'
            f'height_m = {height}\n')


# the centre region covers azimuths within +-10.8 degrees (columns 5..10 of 16)
SCENES = {
    # left free, centre and right walled at 1.2 m (the wall starts 8.8 degrees left of the axis)
    "left-free-1.2": wall(-0.19, 3.0, 1.2),
    # a 0.65 m wide obstacle straight ahead at 2.7 m, the rest of the centre ground; the right walled at 1.5 m
    "centre-box-2.7": box(0.0, 2.7, 0.65, 1.2) + wall(0.35, 3.0, 1.5),
    "open-street": "",
    "all-blocked": wall(-3.0, 3.0, 1.5),
    # a wall across the centre and the right at 1.5 m; on the stereo pair it is texture-less
    "blank-wall-1.5": wall(-0.2, 3.0, 1.5, 2.5),
}
# (duties of motors 0..3 mid-render, alerts that must be raised, or None: no event at all)
EXPECT = {
    "left-free-1.2": ([1, 1, 0, 0], {"head_height"}),
    "centre-box-2.7": ([0.75, 0.75, 0, 0], set()),
    "open-street": ([0, 0, 0, 0], None),
    "all-blocked": ([1, 1, 1, 1], {"no_free_path"}),
    "blank-wall-1.5": ([1, 1, 0, 0], set()),
}


def scene_file(tmp_path: Path, name: str) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(CAMERA.format(name=name) + SCENES[name])
    return path


def stereo_pair(tmp_path: Path, name: str) -> list[str]:
    """The scene rendered as a stereo pair (PNG files + calibration); the blank wall keeps only
    sensor noise on its face in both views."""
    scene = Scene.load(scene_file(tmp_path, name))
    r = render_stereo(scene, 640, 480)
    left, right = r.left, r.right
    if name.startswith("blank-wall"):
        f = 320 / math.tan(math.radians(27.0))
        right_label = scene.cast(640, 480, intrinsics=(f, f, 320, 240), offset_m=0.063).label
        rng = np.random.default_rng(5)
        flat = lambda img, lab: np.where(lab == 1, np.clip(150 + rng.normal(0, 2, img.shape), 0, 255),  # noqa: E731
                                         img).astype(np.uint8)
        left, right = flat(left, r.label), flat(right, right_label)
    cv2.imwrite(str(tmp_path / "l.png"), left)
    cv2.imwrite(str(tmp_path / "r.png"), right)
    r.calibration.save(tmp_path / "calib.json")
    return ["--left", str(tmp_path / "l.png"), "--right", str(tmp_path / "r.png"), "--calib",
            str(tmp_path / "calib.json"), "--duration", "1.0"]


def render(run_cli, tmp_path: Path, source: list, *extra) -> tuple[BeltSchedule, list[dict]]:
    code, _, err = run_cli("render", *source, "-o", tmp_path / "a.wav", "--preset", "varde-belt",
                           "--belt", tmp_path / "b.csv", *extra)
    assert code == 0, err
    events = json.loads((tmp_path / "a.json").read_text())["events"]
    return BeltSchedule.read_csv(tmp_path / "b.csv"), [e for e in events if e["name"] != "preset"]


def check(name: str, sched: BeltSchedule, events: list[dict], how: str) -> None:
    duty, alerts = EXPECT[name]
    mid = [sched.duty_at(t).tolist() for t in (0.4, 0.6, 0.8)]
    for got in mid:
        assert got == pytest.approx(duty, abs=1e-6), f"{name} ({how}): duties {mid}, expected {duty}"
    names = {e["name"] for e in events}
    if alerts is None:
        assert events == [], f"{name} ({how}): expected no event at all, got {sorted(names)}"
        assert all(d == 0 for _, _, d in sched.rows()), f"{name} ({how}): a motor was driven"
    else:
        assert alerts <= names, f"{name} ({how}): alerts {sorted(names)}, expected {sorted(alerts)}"
        assert "head_unknown" not in names or name.startswith("blank-wall"), f"{name} ({how}): {sorted(names)}"


@pytest.mark.parametrize("name", list(SCENES))
def test_scene_truth(tmp_path, run_cli, name):
    sched, events = render(run_cli, tmp_path, [scene_file(tmp_path, name)])
    check(name, sched, events, "scene")


@pytest.mark.parametrize("name", ["left-free-1.2", "centre-box-2.7", "open-street", "all-blocked",
                                  "blank-wall-1.5"])
def test_stereo_pair_of_the_same_scene(tmp_path, run_cli, name):
    sched, events = render(run_cli, tmp_path, stereo_pair(tmp_path, name))
    check(name, sched, events, "stereo")


def test_the_blank_wall_is_never_free_and_a_belt_facing_it_steers_round_it(tmp_path, run_cli):
    """Straight ahead at 1.5 m, no texture: the stereo grid has no depth on its face, yet the
    centre and the right (the wall's) are blocked and the left motors drive at 100 %."""
    source = stereo_pair(tmp_path, "blank-wall-1.5")
    code, _, err = run_cli("grid", *source[:6], "-o", tmp_path / "g.npz", "--preset", "varde-belt")
    assert code == 0, err
    from sonify.grid import DepthGrid
    g = DepthGrid.load(tmp_path / "g.npz")
    face = g.distance[3:, 6:10]                    # the wall's face in the centre path
    assert np.isnan(face).mean() > 0.8 and not np.isposinf(face).any()
    sched, _ = render(run_cli, tmp_path, source)
    assert sched.duty_at(0.5).tolist() == [1, 1, 0, 0]


def test_the_seed_statistic_is_one_set_away_and_misses_the_narrow_obstacle(tmp_path, run_cli):
    """`--set encoder.statistic=mode` (the seed's) loses the 0.65 m obstacle to the ground
    around it (centre free: no vibration); the shipped default does not (left 75 %)."""
    path = tmp_path / "only-box.toml"
    path.write_text(CAMERA.format(name="only-box") + box(0.0, 2.7, 0.65, 1.2) + wall(0.35, 3.0, 1.5))
    sched, _ = render(run_cli, tmp_path, [path], "--set", "encoder.statistic=mode")
    assert sched.duty_at(0.5).tolist() == [0, 0, 0, 0]
    sched, _ = render(run_cli, tmp_path, [path])
    assert sched.duty_at(0.5).tolist() == [0.75, 0.75, 0, 0]
