"""``sonify render --png`` for every kind of preset (issue 24 item 3): the snapshots show belt
duties, bleeps and events (read in the sidecar's ``pictures`` and measured in the pixels),
``--png-times`` chooses them, the timeline picture is written beside the PNG under the output
guard, and ``sonify grid --depth --png`` draws the fused grid."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from sonify.haptics.schedule import BeltSchedule
from sonify.render.picture import BLEEP_BGR
from sonify.render.picture_parts import DUTY_BGR, bar_height, body_height

from fusiontools import write_blank_wall, write_depth_dir

ROOT = Path(__file__).resolve().parents[2]
CAMERA = (ROOT / "samples/scenes/belt/free-centre.toml").read_text().split("[[object]]")[0]


def wall(name, x0, x1, y):
    return (f'[[object]]\nkind = "wall"\nname = "{name}"\nstart_m = [{x0}, {y}]\nend_m = [{x1}, {y}]\n'
            'thickness_m = 0.02\nheight_m = 3.0\n')


#: a pit ahead-right and a wall on the left, 3 s, camera pitched down 20 deg so the pit is seen:
#: the bleepers bleep and the "hole" earcon sounds (at 0 s and again 2 s later)
HOLE_SCENE = """[scene]
name = "hole-and-wall"
duration_s = 3.0
[camera]
height_m = 1.0
pitch_deg = 20.0
hfov_deg = 54.0
vfov_deg = 42.0
max_range_m = 10.0
[[hole]]
x_m = 0.8
y_m = 2.5
depth_m = 0.5
width_m = 1.5
length_m = 2.0
""" + wall("left", -3.0, -0.4, 2.0)


def filled_bars(img):
    """Connected regions of the duty bars' fill colour: (x, y top, height) each, by band then x."""
    mask = np.all(img == np.array(DUTY_BGR, np.uint8), axis=2).astype(np.uint8)
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=4)
    boxes = [(int(s[0]), int(s[1]), int(s[3])) for s in stats[1:]]
    return sorted(boxes, key=lambda b: (b[1] + b[2], b[0]))  # same band = same bottom row


@pytest.mark.parametrize("preset, scene", [
    ("varde-belt", "free-left"), ("varde-belt", "right-2m-centre-5m"), ("ring-belt", "ring-poles")])
def test_belt_snapshots_draw_the_duty_the_belt_csv_holds(tmp_path, run_cli, preset, scene):
    if scene == "right-2m-centre-5m":  # the left motors at 25 % (test_belt_cli)
        path = tmp_path / f"{scene}.toml"
        path.write_text(CAMERA + wall("right", 0.41, 2.0, 2.0) + wall("far", -0.9, 0.9, 5.0))
    else:
        path = ROOT / f"samples/scenes/belt/{scene}.toml"
    code, _, err = run_cli("render", path, "--preset", preset, "-o", tmp_path / "a.wav", "--png", tmp_path / "a.png",
                           "--belt", tmp_path / "b.csv", "--png-times", "0.3,0.7")
    assert code == 0, err
    side = json.loads((tmp_path / "a.json").read_text())
    sched = BeltSchedule.read_csv(tmp_path / "b.csv")
    snaps = side["pictures"]["snapshots"]
    assert [s["t_s"] for s in snaps] == [0.3, 0.7]
    img = cv2.imread(str(tmp_path / "a.png"))
    bars = filled_bars(img)
    from sonify.api import resolve_preset

    full = bar_height(body_height(resolve_preset(preset, []).grid.rows))  # the bar of duty 1, px
    expected = []
    for s in snaps:
        csv_duty = sched.duty_at(s["t_s"])
        duties = [m["duty"] for m in s["motors"]]
        assert np.allclose(duties, csv_duty, atol=1e-4), (duties, csv_duty)
        line = next(c for c in s["caption"] if c.startswith("belt duty: "))
        for m in s["motors"]:
            assert f"{m['name']} {100 * m['duty']:.0f}%" in line
        expected += [d for d in csv_duty if round(d * full) > 0]
    assert any(d > 0 for d in expected)  # the scene drives the belt
    assert len(bars) == len(expected), (bars, expected)  # one filled bar per driven motor, none for 0 %
    for (_, _, h), d in zip(bars, expected):
        assert abs(h - d * full) <= 2, (h, d * full)
    if scene == "free-left":  # the head-height alert at 0 s, named in the snapshot and the timeline
        assert [e["name"] for e in snaps[0]["events"]] == ["head_height"]
        assert side["pictures"]["timeline"]["events"] == [{"t_s": e["t"], "name": e["name"]} for e in side["events"]]
        assert "head_height" in [e["name"] for e in side["pictures"]["timeline"]["events"]]


@pytest.mark.parametrize("preset, voice", [("nearest", "nearest"), ("freespace", "beacon")])
def test_bleeper_snapshots_name_their_bleeps_and_events(tmp_path, run_cli, preset, voice):
    scene = tmp_path / "hole.toml"
    scene.write_text(HOLE_SCENE)
    code, out, err = run_cli("render", scene, "--preset", preset, "-o", tmp_path / "a.wav",
                             "--png", tmp_path / "a.png", "--png-times", "2.5,1")
    assert code == 0, err
    assert f"wrote {tmp_path / 'a.timeline.png'} (timeline picture)" in out
    side = json.loads((tmp_path / "a.json").read_text())
    pics = side["pictures"]
    assert pics["png"] == "a.png" and pics["timeline_png"] == "a.timeline.png"
    assert [s["t_s"] for s in pics["snapshots"]] == [1.0, 2.5]  # exactly the times asked for, in order
    for s in pics["snapshots"]:
        assert s["frame_t_s"] <= s["t_s"] < s["frame_t_s"] + 1 / 15 + 1e-6  # the frame in effect then
        (b,) = s["bleeps"]
        assert b["voice"] == voice and 1.0 <= b["rate_hz"] <= 6.0  # the presets' rate range
        assert any(c.startswith(f"bleeps: {voice} {b['rate_hz']:.1f} per s at {b['note']}") for c in s["caption"])
        assert "hole" in [e["name"] for e in s["events"]]
        assert any(c.startswith("events in the last 2 s: hole at") for c in s["caption"])
        assert not s["motors"]
    tl = pics["timeline"]
    assert [e["name"] for e in tl["events"]] == ["hole", "hole"] and tl["events"][1]["t_s"] == pytest.approx(2.0)
    assert tl["voice_groups"] and tl["motors"] == 0
    img = cv2.imread(str(tmp_path / "a.png"))
    assert np.all(img == np.array(BLEEP_BGR, np.uint8), axis=2).sum() > 50  # the bleep's ring is drawn
    timeline = cv2.imread(str(tmp_path / "a.timeline.png"))
    assert timeline is not None and timeline.shape[1] >= 400
    red = np.all(timeline == np.array((0, 0, 220), np.uint8), axis=2)
    assert len(np.unique(np.flatnonzero(red.any(axis=0)))) >= 2  # the two events' lines


def test_default_snapshots_are_four_evenly_spaced_and_a_tonal_preset_lists_voices(tmp_path, run_cli):
    code, _, err = run_cli("render", "samples/scenes/belt/free-left.toml", "-o", tmp_path / "a.wav",
                           "--png", tmp_path / "a.png")
    assert code == 0, err
    snaps = json.loads((tmp_path / "a.json").read_text())["pictures"]["snapshots"]
    # visual-system at 15 fps over 1 s: the first frames at or after 0.125, 0.375, 0.625, 0.875 s
    assert [s["t_s"] for s in snaps] == pytest.approx([2 / 15, 6 / 15, 10 / 15, 14 / 15], abs=1e-6)
    assert all(s["voices_count"] > 0 and s["voices"][0]["note"] for s in snaps)
    assert (tmp_path / "a.timeline.png").is_file()


@pytest.mark.parametrize("extra, message", [
    (["--png", "{d}/a.png", "--png-times", "0.5,1.5"], "--png-times: 1.5 s is outside the render"),
    (["--png", "{d}/a.png", "--png-times", "0.5,0.5"], "--png-times: 0.5 s is given twice"),
    (["--png-times", "0.5"], "--png-times needs --png"),
])
def test_png_times_refused(tmp_path, run_cli, extra, message):
    code, _, err = run_cli("render", "samples/scenes/belt/free-left.toml", "-o", tmp_path / "a.wav",
                           *[e.format(d=tmp_path) for e in extra])
    assert code == 2 and message in err, err
    assert not list(tmp_path.iterdir())  # nothing written


def test_png_times_not_numbers_is_a_usage_error(tmp_path, capsys):
    from sonify.cli.main import main

    with pytest.raises(SystemExit) as e:
        main(["render", "samples/scenes/belt/free-left.toml", "-o", str(tmp_path / "a.wav"), "--png",
              str(tmp_path / "a.png"), "--png-times", "0.5,x"])
    assert e.value.code == 2 and "--png-times '0.5,x': give seconds separated by commas" in capsys.readouterr().err


def test_timeline_picture_is_declared_up_front(tmp_path, run_cli):
    """OUT.timeline.png is an output like the others: it may not replace an input, and then
    nothing at all is written."""
    victim = tmp_path / "a.timeline.png"
    victim.write_bytes(b"keep")
    code, _, err = run_cli("render", "samples/scenes/belt/free-left.toml", "-o", tmp_path / "a.wav",
                           "--png", tmp_path / "a.png", "--calib", victim)
    assert code == 2 and "the timeline picture of --png" in err, err
    assert victim.read_bytes() == b"keep" and sorted(p.name for p in tmp_path.iterdir()) == ["a.timeline.png"]


def grid_panel_cell(img, rows, cols, r, c, w=320, h=240):
    """The upper quarter of cell (r, c) of the grid panel (the rightmost, above the 46 px legend)
    of :func:`sonify.stereo.visualize.render_panels` (scale 2 for a 320 px wide input)."""
    scale = max(1, round(640 / w))
    pw, ph = w * scale, h * scale
    x0, y0 = img.shape[1] - pw, img.shape[0] - 46 - ph
    cw, ch = pw / cols, ph / rows
    return img[int(y0 + r * ch) + 3:int(y0 + r * ch + ch / 4), int(x0 + c * cw) + 3:int(x0 + (c + 1) * cw) - 3]


def test_grid_depth_png_draws_the_fused_grid(tmp_path, run_cli):
    w = write_blank_wall(tmp_path / "wall")
    depth = write_depth_dir(tmp_path / "depth", {"f0": w["depth"]}, {"f0": 0.0})
    stereo = ["--left", w["left"], "--right", w["right"], "--calib", w["calib"]]
    assert run_cli("grid", *stereo, "-o", tmp_path / "s.npz", "--png", tmp_path / "s.png")[0] == 0
    code, _, err = run_cli("grid", *stereo, "--depth", depth, "-o", tmp_path / "g.npz", "--png", tmp_path / "g.png")
    assert code == 0, err
    from sonify.grid import load_grids

    s, g = load_grids(tmp_path / "s.npz")[0], load_grids(tmp_path / "g.npz")[0]
    cells = [(r, c) for r in range(g.rows) for c in range(g.cols)
             if np.isnan(s.distance[r, c]) and np.isfinite(g.distance[r, c])]
    assert len(cells) >= 20  # fusion filled cells stereo left unknown
    si, gi = cv2.imread(str(tmp_path / "s.png")), cv2.imread(str(tmp_path / "g.png"))

    def coloured(patch):  # unknown cells are grey hatching; measured ones a JET colour
        p = patch.astype(int)
        return float(np.mean((p.max(axis=2) - p.min(axis=2)) > 30))

    for r, c in cells:
        assert coloured(grid_panel_cell(si, *g.shape, r, c)) < 0.05, (r, c)
        assert coloured(grid_panel_cell(gi, *g.shape, r, c)) > 0.9, (r, c)
