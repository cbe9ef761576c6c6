"""A synthetic stereo pair whose obstacle is texture-less (stereo leaves it unknown) and the exact
depth frame of the same view (what a registered depth camera would see), for the fusion tests."""

import json
from pathlib import Path

import cv2
import numpy as np

from sonify.scene import Scene
from sonify.stereo.synthetic import render_stereo

SCENE = """[scene]
name = "blank-wall"
duration_s = 1.0
[camera]
height_m = 1.2
pitch_deg = 10.0
hfov_deg = 60.0
vfov_deg = 46.8264
max_range_m = 8.0
[[object]]
kind = "box"
x_m = 0.0
y_m = 2.5
width_m = 1.6
height_m = 2.0
"""
W, H, BASELINE = 320, 240, 0.063


def write_blank_wall(folder: Path) -> dict:
    """scene.toml, L.png, R.png (the box painted flat grey in both views), calib.json, and the
    exact left-view depth ``depth`` (metres, +inf = nothing hit), its ``label`` and world ``height``
    (m above the ground) per pixel; returns the paths and arrays."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scene.toml").write_text(SCENE)
    sc = Scene.load(folder / "scene.toml")
    r = render_stereo(sc, W, H, seed=7, baseline_m=BASELINE)
    cal = r.calibration
    intr = (cal.focal_px, cal.focal_px, cal.cx + 0.5, cal.cy + 0.5)
    left, right = r.left.copy(), r.right.copy()
    left[sc.cast(W, H, intrinsics=intr).label == 1] = 128
    right[sc.cast(W, H, intrinsics=intr, offset_m=BASELINE).label == 1] = 128
    cv2.imwrite(str(folder / "L.png"), left)
    cv2.imwrite(str(folder / "R.png"), right)
    (folder / "calib.json").write_text(json.dumps({"focal_px": cal.focal_px, "baseline_m": BASELINE, "cx": cal.cx,
                                                  "cy": cal.cy, "doffs": 0.0, "image_size": [W, H]}))
    return {"scene": sc, "left": folder / "L.png", "right": folder / "R.png", "calib": folder / "calib.json",
            "depth": r.depth, "label": r.label, "height": r.height_m}


def depth_png(depth_m: np.ndarray) -> np.ndarray:
    """Metres -> a 16-bit PNG frame in millimetres (0 = no reading, as nothing within 65 m)."""
    return np.where(np.isfinite(depth_m) & (depth_m < 65), np.rint(depth_m * 1000), 0).astype(np.uint16)


def write_depth_dir(folder: Path, frames: dict[str, np.ndarray], times: dict[str, float] | None = None) -> Path:
    """A depth directory: each frame as <stem>.png (16-bit mm), timestamps.csv when ``times``."""
    folder.mkdir(parents=True, exist_ok=True)
    for stem, z in frames.items():
        cv2.imwrite(str(folder / f"{stem}.png"), depth_png(z))
    if times is not None:
        (folder / "timestamps.csv").write_text("stem,t_s\n" + "".join(f"{s},{t}\n" for s, t in times.items()))
    return folder


def write_range_csv(path: Path, rows: list[tuple]) -> Path:
    """A range CSV of (t_s, range_m or None, azimuth_deg, elevation_deg, beam_deg) rows."""
    lines = ["t_s,range_m,azimuth_deg,elevation_deg,beam_deg"]
    lines += [",".join("" if v is None else str(v) for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return path
