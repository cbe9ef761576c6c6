"""The walkable-space presets on synthetic stereo walks through the real front end (640x480,
f = 550 px, 63 mm baseline, chest camera 1.2 m high pitched 10 degrees down), measured on the
rendered outputs, against each scene's geometry. A static scene is rendered once per texture seed;
each frame then gets its own sensor noise (as a real camera's frames do)."""

from __future__ import annotations

import json
import tomllib

import cv2
import numpy as np
import pytest
import soundfile as sf

from sonify.haptics.schedule import BeltSchedule
from sonify.scene import Scene
from sonify.stereo.synthetic import render_stereo

from e2e.walktools import camera

# lechal's own mount (a shoe camera 0.1 m up, level) is not here: its ground evidence ends at
# 2.5-3 m near the horizon (see test_the_shoe_mount_sees_no_false_holes_on_a_flat_floor)
PRESETS = ("varde-belt", "ring-belt", "freespace", "nearest", "sound-of-vision", "visual-system", "default")
BELTS = ("varde-belt", "ring-belt", "lechal")


def pairs_dir(tmp_path, scene: Scene, seed: int, frames: int, noise: float = 2.0):
    """A folder of ``frames`` stereo pairs of a static scene (fresh noise each) and its calibration."""
    r = render_stereo(scene, 640, 480, noise_sigma=0.0, seed=seed, texture_seed=700 + seed)
    d = tmp_path / f"pairs{seed}"
    d.mkdir()
    rng = np.random.default_rng(seed)
    for k in range(frames):
        for side, img in (("left", r.left), ("right", r.right)):
            noisy = np.clip(img.astype(np.float64) + rng.normal(0, noise, img.shape), 0, 255).astype(np.uint8)
            cv2.imwrite(str(d / f"{k:03d}_{side}.png"), noisy)
    r.calibration.save(tmp_path / f"calib{seed}.json")
    return d, tmp_path / f"calib{seed}.json"


def mount(preset: str) -> dict:
    """The camera each preset is made for: the LeChal shoe (0.1 m, level), else the chest."""
    return {"height": 0.1, "pitch": 0.0} if preset == "lechal" else {}


@pytest.mark.parametrize("seed", range(5))
def test_an_open_street_seen_in_stereo_is_silent_and_still_in_every_preset(tmp_path, run_cli, seed):
    views = {}
    for preset in PRESETS:
        key = tuple(sorted(mount(preset).items()))
        if key not in views:
            scene = Scene.from_table(tomllib.loads(camera(3.0, "open", **mount(preset))))
            sub = tmp_path / f"view{len(views)}"
            sub.mkdir()
            views[key] = pairs_dir(sub, scene, seed, frames=30)
        pairs, calib = views[key]
        out = tmp_path / f"{preset}.wav"
        extra = ["--belt", tmp_path / f"{preset}.belt.csv"] if preset in BELTS else []
        code, _, err = run_cli("render", pairs, "--calib", calib, "--fps", "10", "-o", out, "--preset", preset, *extra)
        assert code == 0, err
        events = [e for e in json.loads(out.with_suffix(".json").read_text())["events"] if e["name"] != "preset"]
        assert events == [], f"seed {seed}, {preset}: {events[:3]}"
        if preset in BELTS:
            rows = BeltSchedule.read_csv(tmp_path / f"{preset}.belt.csv").rows()
            assert all(d == 0 for _, _, d in rows), f"seed {seed}, {preset}: a motor was driven"
        x, _ = sf.read(out)
        assert np.abs(x).max() == 0.0, f"seed {seed}, {preset}: not silent"


def test_the_shoe_mount_sees_no_false_holes_on_a_flat_floor():
    """At the LeChal mount (a camera 0.1 m up, level) the ground of the first half metre is nearer
    than the matcher searches: its wrong, too-small matches used to read as holes (8-14 hole
    cells per 12x16 frame). Now those pixels are unobservable (``masks["too_near"]``): 0 holes
    over 3 texture seeds x 10 noisy frames. (The shoe's motor still runs in an open street: the
    ground evidence near the horizon ends at 2.5-3 m there, an UNSEEN wall to the model.)"""
    from sonify.params import build
    from sonify.stereo.frontend import FrontEnd, FrontEndParams
    from sonify.stereo.sources import StereoFrame

    holes = 0
    for seed in range(3):
        scene = Scene.from_table(tomllib.loads(camera(1.0, "floor", height=0.1, pitch=0.0)))
        r = render_stereo(scene, 640, 480, noise_sigma=0.0, seed=seed, texture_seed=700 + seed)
        fe = FrontEnd(build(FrontEndParams, {"max_range_m": 10.0}, "test"), r.calibration, 12, 16, 0.1, 0.0)
        rng = np.random.default_rng(seed)
        for k in range(10):
            noisy = [np.clip(img + rng.normal(0, 2, img.shape), 0, 255).astype(np.uint8) for img in (r.left, r.right)]
            g = fe.process(StereoFrame(*noisy, k / 10, "floor"))
            holes += int(g.mask("hole").sum())
            assert g.mask("too_near")[-1].all()          # the bottom row sees only the first half metre
    assert holes == 0


def test_walking_toward_a_pole_in_stereo_never_chooses_its_side(tmp_path, run_cli):
    """A pole 9 degrees left at 2 m (lateral -0.32 m: in the body's corridor), approached from 4 m at
    1 m/s, each frame rendered as a stereo pair: varde-belt never sends the walker to the pole's
    side (a careful guide passes it on the free side), measured on the belt CSV mid-frame."""
    import math

    from e2e.walktools import away_from, mid_frames, pole, side_of

    x = -2.0 * math.tan(math.radians(9.0))
    scene = Scene.from_table(tomllib.loads(camera(3.0, "pole-walk") + pole(x, 4.0, speed=1.0)))
    d = tmp_path / "walk"
    d.mkdir()
    fps = 10
    for k in range(int(3.0 * fps)):
        r = render_stereo(scene, 640, 480, t=k / fps, seed=k, texture_seed=900)
        cv2.imwrite(str(d / f"{k:03d}_left.png"), r.left)
        cv2.imwrite(str(d / f"{k:03d}_right.png"), r.right)
    r.calibration.save(tmp_path / "calib.json")
    out = tmp_path / "w.wav"
    code, _, err = run_cli("render", d, "--calib", tmp_path / "calib.json", "--fps", str(fps), "-o", out,
                           "--preset", "varde-belt", "--belt", tmp_path / "w.belt.csv")
    assert code == 0, err
    sched = BeltSchedule.read_csv(tmp_path / "w.belt.csv")
    sides = [side_of(sched.duty_at(t)) for t in mid_frames(3.0, fps)]
    pole_side = "left" if x < 0 else "right"
    assert sides.count(pole_side) == 0 and sides.count("all") == 0, sides
    assert sides.count(away_from(x)) >= len(sides) - 2, sides   # steered round it nearly all the way


@pytest.mark.parametrize("preset", ["nearest", "visual-system"])
def test_an_open_street_stays_silent_with_equalisation_on(tmp_path, run_cli, preset):
    """`frontend.equalize = true` (the Varde seed's chain): one contrast-limited table from the
    left view for both views. Equalising each view by its own plain histogram sounded phantoms on
    this street (nearest -35 dBFS, visual-system -32 dBFS); so did a clip at 3x the mean bin."""
    scene = Scene.from_table(tomllib.loads(camera(3.0, "open")))
    pairs, calib = pairs_dir(tmp_path, scene, 0, frames=30)
    out = tmp_path / f"{preset}.wav"
    code, _, err = run_cli("render", pairs, "--calib", calib, "--fps", "10", "-o", out, "--preset", preset,
                           "--set", "frontend.equalize=true")
    assert code == 0, err
    x, _ = sf.read(out)
    assert np.abs(x).max() == 0.0


def test_a_barrier_arm_is_an_obstacle_all_the_way_and_never_a_hole(tmp_path, run_cli):
    """A 6 cm bar 0.94-1.0 m high across the path, approached from 4 m at 1 m/s in stereo: every
    frame from 3.95 m to 1.3 m reports the bar's nearest distance no farther than 5 % and no nearer
    than 6 % (measured -5.1 % to +2.9 % on 15x16), no cell is a hole, and no preset fires `hole` (7 presets fired it at
    1.38 m when a gap in the matches under the bar read as a drop)."""
    from e2e.walktools import box

    from sonify.params import build
    from sonify.stereo.frontend import FrontEnd, FrontEndParams
    from sonify.stereo.sources import StereoFrame

    fps, duration = 10, 2.8
    scene = Scene.from_table(tomllib.loads(camera(duration, "barrier") + box(0.0, 4.0, 3.0, 0.06, 0.06, base=0.94,
                                                                             speed=1.0)))
    d = tmp_path / "walk"
    d.mkdir()
    fe = None
    for k in range(int(duration * fps)):
        t = k / fps
        r = render_stereo(scene, 640, 480, t=t, seed=k, texture_seed=321)
        cv2.imwrite(str(d / f"{k:03d}_left.png"), r.left)
        cv2.imwrite(str(d / f"{k:03d}_right.png"), r.right)
        if fe is None:
            fe = FrontEnd(build(FrontEndParams, {}, "test"), r.calibration, 15, 16, 1.2, 10.0)
        g = fe.process(StereoFrame(r.left, r.right, t, "barrier"))
        truth = float(np.nanmin(np.where(np.isfinite(scene.grid(15, 16, t).distance), scene.grid(15, 16, t).distance, np.nan)))
        near = float(np.min(g.distance[np.isfinite(g.distance)], initial=np.inf))
        assert -0.06 <= near / truth - 1 <= 0.05, (t, near, truth)
        assert not g.mask("hole").any(), t
    r.calibration.save(tmp_path / "calib.json")
    for preset in ("visual-system", "varde-belt", "nearest"):
        out = tmp_path / f"{preset}.wav"
        code, _, err = run_cli("render", d, "--calib", tmp_path / "calib.json", "--fps", str(fps), "-o", out,
                               "--preset", preset)
        assert code == 0, err
        events = json.loads(out.with_suffix(".json").read_text())["events"]
        assert not [e for e in events if e["name"] == "hole"], (preset, events)
