"""Pieces of the render pictures, drawn with cv2: the grid's grey shading and its distance scale,
and the belt's duty bars. Sizes are pixels; distances metres; duties 0..1.

The duty bars are drawn so that a bar's filled height is ``round(duty * bar_height(h))`` pixels
exactly (orange, :data:`DUTY_BGR`, used nowhere else in a snapshot), from the bottom of a black
frame: a sighted reader compares heights, a test can measure them.
"""

from __future__ import annotations

import math
from typing import Sequence

import cv2
import numpy as np

#: Pixels a grid cell takes in the snapshot panels.
CELL = 24
FONT = cv2.FONT_HERSHEY_SIMPLEX
#: Lowest body of a snapshot band, px: room for the duty bars and their labels with small grids.
MIN_BODY_PX = 140
#: Fill colour of the duty bars (BGR orange).
DUTY_BGR = (0, 110, 230)
#: Width of one duty bar and the space between bars, px; room above (the % label) and below
#: (the motor label) the bar, px.
BAR_W, BAR_GAP, BAR_TOP, BAR_BOTTOM = 18, 10, 18, 20
#: Width of the distance scale (its bar and metre labels), px.
SCALE_W = 56


def body_height(rows: int) -> int:
    """Height of a snapshot band's panels, px: the grid's, or :data:`MIN_BODY_PX` when smaller."""
    return max(rows * CELL, MIN_BODY_PX)


def grey_of(distance_m: float, max_range_m: float) -> int:
    """The grey (0..255) a cell ``distance_m`` away is drawn in: 255·0.85 + 38 = 255 at 0 m,
    falling linearly to 38 at ``max_range_m`` and beyond (free cells are black, 0)."""
    return int(255 * (1 - min(distance_m, max_range_m) / max_range_m) * 0.85 + 38)


def scale_ticks(max_range_m: float) -> list[float]:
    """Metre ticks of the distance scale: every 1, 2 or 5 m (or a tenth of those), at most 8."""
    for step in (0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100):
        if max_range_m / step <= 8:
            break
    return [round(k * step, 3) for k in range(int(math.floor(max_range_m / step + 1e-9)) + 1)]


def distance_scale(height: int, max_range_m: float) -> np.ndarray:
    """A vertical bar ``height`` px tall with the grid's shading, 0 m at the top to
    ``max_range_m`` at the bottom, ticked and labelled in metres (:func:`scale_ticks`)."""
    img = np.full((height, SCALE_W, 3), 255, np.uint8)
    for y in range(height):
        v = grey_of(max_range_m * y / max(height - 1, 1), max_range_m)
        img[y, 2:14] = (v, v, v)
    cv2.rectangle(img, (2, 0), (13, height - 1), (0, 0, 0), 1)
    for d in scale_ticks(max_range_m):
        y = int(round(d / max_range_m * (height - 1)))
        cv2.line(img, (14, y), (18, y), (0, 0, 0), 1)
        cv2.putText(img, f"{d:g} m", (20, min(max(y + 4, 9), height - 2)), FONT, 0.33, (0, 0, 0), 1)
    return img


def bar_height(height: int) -> int:
    """The full height of a duty bar (duty 1) in a panel ``height`` px tall, px."""
    return height - BAR_TOP - BAR_BOTTOM


def duty_panel(duties: Sequence[float], height: int) -> np.ndarray:
    """A bar per motor, left to right in motor order: black frame :func:`bar_height` px tall,
    filled from the bottom ``round(duty * bar_height)`` px in :data:`DUTY_BGR`; the duty in % above,
    the motor number (m0, m1, ...: the --belt CSV's motor column) under it."""
    n = len(duties)
    img = np.full((height, n * (BAR_W + BAR_GAP) + BAR_GAP, 3), 255, np.uint8)
    full = bar_height(height)
    y1 = BAR_TOP + full  # one below the bar's last row
    for m, d in enumerate(duties):
        x0 = BAR_GAP + m * (BAR_W + BAR_GAP)
        fill = int(round(float(np.clip(d, 0, 1)) * full))
        if fill:
            img[y1 - fill:y1, x0:x0 + BAR_W] = DUTY_BGR
        cv2.rectangle(img, (x0 - 1, BAR_TOP - 1), (x0 + BAR_W, y1), (0, 0, 0), 1)
        cv2.putText(img, f"{100 * d:.0f}%", (x0 - 4, BAR_TOP - 5), FONT, 0.3, (0, 0, 0), 1)
        cv2.putText(img, f"m{m}", (x0, y1 + 14), FONT, 0.35, (0, 0, 0), 1)
    return img


def wrap(text: str, width_px: int, scale: float = 0.42) -> list[str]:
    """``text`` cut at spaces into lines no wider than ``width_px`` in :data:`FONT` at ``scale``."""
    words, lines, cur = text.split(" "), [], ""
    for w in words:
        cand = w if not cur else cur + " " + w
        if cur and cv2.getTextSize(cand, FONT, scale, 1)[0][0] > width_px:
            lines.append(cur)
            cur = w
        else:
            cur = cand
    return lines + [cur]


def text_band(lines: Sequence[str], width: int, scale: float = 0.42, step: int = 16) -> np.ndarray:
    """White band ``width`` px wide with ``lines`` in black, each wrapped to fit (cv2's font)."""
    wrapped = [w for line in lines for w in wrap(line, width - 8, scale)]
    img = np.full((step * len(wrapped) + 6, width, 3), 255, np.uint8)
    for i, line in enumerate(wrapped):
        cv2.putText(img, line, (4, step * (i + 1)), FONT, scale, (0, 0, 0), 1)
    return img
