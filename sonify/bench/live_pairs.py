"""What the live benchmark's stereo runs need: a directory of stereo pairs and CPU hogs.

- :func:`make_pairs` renders a few distinct 320x240 pairs of a street (the synthetic stereo renderer,
  about 0.5 s a pair here) and names them, by symbolic links, as ``seconds x fps`` stems: the
  source then decodes a PNG pair and runs the front end on every frame, as it would on a camera,
  without the benchmark rendering thousands of pairs first.
- :func:`cpu_hogs` starts one busy-looping process per core (``os.cpu_count()``) and stops them
  (by their own process ids) when the block ends: the "loaded" condition of issue 21.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Iterator

#: Size of the benchmark's pairs (pixels): the issue's 320x240.
WIDTH, HEIGHT = 320, 240
#: Distinct pairs rendered (the person moves between them); the stems cycle through them.
DISTINCT = 8

PAIRS_SCENE = """
[scene]
name = "live bench stereo street"
duration_s = 8.0
[camera]
height_m = 1.2
pitch_deg = 10.0
hfov_deg = 60.0
vfov_deg = 46.8264
max_range_m = 8.0
[[object]]
kind = "box"
x_m = -0.6
y_m = 2.2
width_m = 0.6
height_m = 1.0
[[object]]
kind = "pole"
x_m = 0.4
y_m = 3.5
radius_m = 0.06
height_m = 2.2
[[object]]
kind = "person"
x_m = 1.4
y_m = 6.0
velocity_mps = [0.0, -0.5]
"""


def make_pairs(directory: Path, seconds: float, fps: float, distinct: int = DISTINCT) -> Path:
    """Fill ``directory`` with ``ceil(seconds * fps)`` stems ``f000000_left.png``/``_right.png``
    (links to ``distinct`` rendered pairs, in order, cycling) and write ``calib.json`` beside
    them; returns the calibration's path."""
    import math

    import cv2

    from sonify.scene import Scene
    from sonify.stereo.synthetic import render_stereo

    directory.mkdir(parents=True, exist_ok=True)
    store = directory.parent / (directory.name + "-rendered")
    store.mkdir(exist_ok=True)
    src = store / "scene.toml"
    src.write_text(PAIRS_SCENE)
    scene = Scene.load(src)
    cal = None
    for k in range(distinct):
        r = render_stereo(scene, WIDTH, HEIGHT, t=k * 8.0 / distinct, seed=k + 1)
        cv2.imwrite(str(store / f"r{k}_left.png"), r.left)
        cv2.imwrite(str(store / f"r{k}_right.png"), r.right)
        cal = r.calibration
    for i in range(int(math.ceil(seconds * fps))):
        k = i % distinct
        for side in ("left", "right"):
            (directory / f"f{i:06d}_{side}.png").symlink_to(store / f"r{k}_{side}.png")
    calib = directory.parent / "calib.json"
    cal.save(calib)
    return calib


@contextlib.contextmanager
def cpu_hogs(n: int | None = None) -> Iterator[list[int]]:
    """``n`` (default: one per core) busy-looping Python processes for the duration of the block;
    yields their process ids. Each is stopped by its own id (SIGKILL after SIGTERM is ignored)."""
    n = (os.cpu_count() or 1) if n is None else n
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"], stdin=subprocess.DEVNULL,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for _ in range(n)]
    try:
        yield [p.pid for p in procs]
    finally:
        for p in procs:
            p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
