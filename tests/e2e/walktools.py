"""Scenes of a walk and what a careful guide would say about them, from their geometry alone.

Imported as ``e2e.walktools``. Every truth here is computed from the scene's objects (positions,
sizes, the walker's body width), never by running an encoder on an exact grid. The camera is the
walking issue's chest camera: 1.2 m high, pitched 10 degrees down, a 640x480 view with f = 550 px.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from sonify.haptics.schedule import BeltSchedule

F_PX = 550.0
HFOV = 2 * math.degrees(math.atan(320 / F_PX))
VFOV = 2 * math.degrees(math.atan(240 / F_PX))
BODY_M = 0.6


def camera(duration: float, name: str = "walk", height: float = 1.2, pitch: float = 10.0) -> str:
    return (f'[scene]\nname = "{name}"\nduration_s = {duration}\n\n[camera]\nheight_m = {height}\n'
            f'pitch_deg = {pitch}\nhfov_deg = {HFOV:.4f}\nvfov_deg = {VFOV:.4f}\nmax_range_m = 10.0\n')


def _v(speed: float) -> str:
    return f"velocity_mps = [0.0, {-speed}]\n" if speed else ""


def pole(x: float, y: float, radius: float = 0.04, height: float = 2.5, speed: float = 0.0) -> str:
    return (f'[[object]]\nkind = "pole"\nx_m = {x}\ny_m = {y}\nradius_m = {radius}\nheight_m = {height}\n'
            + _v(speed))


def box(x: float, y: float, width: float, height: float, length: float = 0.3, base: float = 0.0,
        speed: float = 0.0) -> str:
    return (f'[[object]]\nkind = "box"\nx_m = {x}\ny_m = {y}\nwidth_m = {width}\nlength_m = {length}\n'
            f'height_m = {height}\nbase_m = {base}\n' + _v(speed))


def wall(x0: float, x1: float, y: float, height: float = 2.5, speed: float = 0.0) -> str:
    return (f'[[object]]\nkind = "wall"\nstart_m = [{x0}, {y}]\nend_m = [{x1}, {y}]\nthickness_m = 0.05\n'
            f'height_m = {height}\n' + _v(speed))


def door(centre: float, width: float, y: float, half_span: float = 4.0) -> str:
    """A wall across the path at ``y`` with an opening ``width`` wide centred at ``centre``."""
    return wall(-half_span, centre - width / 2, y) + wall(centre + width / 2, half_span, y)


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


def render(run_cli, tmp_path: Path, scene: Path, preset: str, *extra, belt: bool = True):
    """(belt schedule or None, events without the preset announcement, sidecar) of a render."""
    tag = Path(preset).stem
    out = tmp_path / f"{scene.stem}-{tag}.wav"
    args = ["render", scene, "-o", out, "--preset", preset, *extra]
    if belt:
        args += ["--belt", tmp_path / f"{scene.stem}-{tag}.belt.csv"]
    code, _, err = run_cli(*args)
    assert code == 0, err
    side = json.loads(out.with_suffix(".json").read_text())
    events = [e for e in side["events"] if e["name"] != "preset"]
    sched = BeltSchedule.read_csv(tmp_path / f"{scene.stem}-{tag}.belt.csv") if belt else None
    return sched, events, side


def mid_frames(duration: float, fps: float = 15.0):
    """The middle of every frame of a render (where a belt's duty is its frame's)."""
    n = int(round(duration * fps))
    return [(k + 0.5) / fps for k in range(n)]


def side_of(duty) -> str:
    """'left', 'right', 'none' or 'all' from a 4-motor belt's duties (0, 1 = left; 2, 3 = right)."""
    left, right = duty[0] > 0 or duty[1] > 0, duty[2] > 0 or duty[3] > 0
    return "all" if left and right else "left" if left else "right" if right else "none"


def away_from(x_obstacle: float) -> str:
    """The side a careful guide sends the walker to pass an obstacle whose centre is at lateral x."""
    return "right" if x_obstacle < 0 else "left"


def corridor_blocked(x_lo: float, x_hi: float, width: float = BODY_M) -> bool:
    """Whether an obstacle spanning lateral [x_lo, x_hi] stands in the straight corridor."""
    return x_hi > -width / 2 and x_lo < width / 2


# --- the truth of a scene, from its objects ------------------------------------------------------

def footprints_of(scene, t: float = 0.0, step_m: float = 0.05):
    """Each object's footprint on the ground at time ``t`` as short segments (lateral lo, lateral
    hi, ahead, bottom, top), metres: a box or person by its near face, a pole by its front, a wall
    sampled every ``step_m`` along its near side. Objects behind the walker are left out."""
    out = []
    for o in scene.objects:
        x, y = scene.at(o, t)
        lo_h = o.base_m
        if o.kind == "pole":
            out.append((x - o.radius_m, x + o.radius_m, y - o.radius_m, lo_h, lo_h + o.height_m))
        elif o.kind == "person":
            out.append((x - 0.25, x + 0.25, y - 0.25, 0.0, 1.75))
        elif o.kind == "box":
            assert abs(o.yaw_deg) < 1e-9, "footprints_of: yawed boxes are not modelled"
            out.append((x - o.width_m / 2, x + o.width_m / 2, y - o.length_m / 2, lo_h, lo_h + o.height_m))
        elif o.kind == "wall":
            dx, dy = x - o.x_m, y - o.y_m  # a moving wall moves its ends too
            (x0, y0), (x1, y1) = (o.start_m[0] + dx, o.start_m[1] + dy), (o.end_m[0] + dx, o.end_m[1] + dy)
            n = max(2, int(math.hypot(x1 - x0, y1 - y0) / step_m) + 1)
            for k in range(n - 1):
                a, b = k / (n - 1), (k + 1) / (n - 1)
                xa, xb = x0 + a * (x1 - x0), x0 + b * (x1 - x0)
                ya, yb = y0 + a * (y1 - y0), y0 + b * (y1 - y0)
                out.append((min(xa, xb), max(xa, xb), min(ya, yb) - o.thickness_m / 2, lo_h, lo_h + o.height_m))
    return [f for f in out if f[2] > 0]


def lane_free_m(feet, offset: float = 0.0, width: float = BODY_M, band=(0.15, 2.0), max_m: float = 10.0) -> float:
    """How far ahead a lane ``width`` wide, its centre ``offset`` m to the right, is free of every
    footprint whose height span overlaps ``band`` (the truth of the walker's corridor)."""
    near = [f[2] for f in feet if f[1] > offset - width / 2 and f[0] < offset + width / 2
            and f[4] > band[0] and f[3] < band[1]]
    return min([max_m] + near)
