"""The front end's PNG: left image | disparity | ground & holes | grid, side by side, with a legend.

Readable at a glance and not by colour alone: each panel has a title; the disparity panel has a
labelled depth scale; unknown pixels/cells are hatched and cells carry their distance as text
("?" unknown, "-" free, "H" hole).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import cv2
import numpy as np

from sonify.stereo.frontend import FrontEndResult

FONT = cv2.FONT_HERSHEY_SIMPLEX


def _hatch(img: np.ndarray, mask: np.ndarray, colour=(90, 90, 90), step: int = 6) -> None:
    h, w = mask.shape
    yy, xx = np.mgrid[0:h, 0:w]
    lines = ((xx + yy) % step) == 0
    img[mask & lines] = colour


def _title(panel: np.ndarray, text: str) -> np.ndarray:
    bar = np.full((26, panel.shape[1], 3), 255, np.uint8)
    cv2.putText(bar, text, (4, 18), FONT, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([bar, panel])


def render_panels(res: FrontEndResult, scale: int = 0) -> np.ndarray:
    """The whole picture as a BGR uint8 array."""
    g = res.grid
    h, w = res.left.shape
    if scale <= 0:
        scale = max(1, round(640 / w)) if w < 480 else 1     # cells big enough for their numbers
    geo = res.geometry
    left = cv2.cvtColor(res.left, cv2.COLOR_GRAY2BGR)

    # disparity → depth colour (near = red/white, far = blue), unknown hatched on black
    z = geo.depth(res.disparity)
    zmax = g.max_range_m
    with np.errstate(invalid="ignore", divide="ignore"):
        inv = np.clip((1.0 / np.maximum(z, 1e-3) - 1.0 / zmax) / (1.0 / 0.5 - 1.0 / zmax), 0, 1)
    inv = np.nan_to_num(inv, nan=0.0)
    disp = cv2.applyColorMap((inv * 255).astype(np.uint8), cv2.COLORMAP_JET)
    unknown = ~res.valid
    disp[unknown] = 0
    _hatch(disp, unknown, (110, 110, 110))

    # ground (green tint), holes (magenta), obstacles (orange) over the grey image
    seg = (left * 0.5).astype(np.uint8)
    seg[res.ground.ground] = (seg[res.ground.ground] * 0.5 + np.array([0, 160, 0]) * 0.5).astype(np.uint8)
    seg[res.obstacle] = (seg[res.obstacle] * 0.4 + np.array([0, 140, 255]) * 0.6).astype(np.uint8)
    seg[res.ground.hole] = (255, 0, 255)
    _hatch(seg, unknown, (40, 40, 40))

    # grid cells with numbers
    rows, cols = g.shape
    cw, ch = w * scale / cols, h * scale / rows
    grid_img = np.full((h * scale, w * scale, 3), 255, np.uint8)
    for r in range(rows):
        for c in range(cols):
            x0, y0, x1, y1 = int(c * cw), int(r * ch), int((c + 1) * cw), int((r + 1) * ch)
            d = float(g.distance[r, c])
            ink = (0, 0, 0)
            if math.isnan(d):
                cell = grid_img[y0:y1, x0:x1]
                cell[:] = 200
                _hatch(cell, np.ones(cell.shape[:2], bool), (120, 120, 120), 5)
                txt = "?"
            elif math.isinf(d):
                cell_colour = (235, 250, 235)
                cv2.rectangle(grid_img, (x0, y0), (x1, y1), cell_colour, -1)
                txt = "-"
            else:
                t = float(np.clip((1 / d - 1 / zmax) / (1 / 0.5 - 1 / zmax), 0, 1))
                colour = cv2.applyColorMap(np.array([[int(t * 255)]], np.uint8), cv2.COLORMAP_JET)[0, 0].tolist()
                cv2.rectangle(grid_img, (x0, y0), (x1, y1), colour, -1)
                txt = f"{d:.1f}"
                ink = (255, 255, 255) if (0.114 * colour[0] + 0.587 * colour[1] + 0.299 * colour[2]) < 110 else (0, 0, 0)
            if g.mask("hole")[r, c]:
                cv2.rectangle(grid_img, (x0 + 1, y0 + 1), (x1 - 2, y1 - 2), (255, 0, 255), 2)
                txt = "H" + txt
            fs = min(0.5, 0.018 * cw)
            cv2.putText(grid_img, txt, (x0 + 3, y0 + int(ch / 2) + 5), FONT, fs, ink, 1, cv2.LINE_AA)
            cv2.rectangle(grid_img, (x0, y0), (x1, y1), (0, 0, 0), 1)

    def up(img):
        return cv2.resize(img, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST) if scale != 1 else img

    panels = [_title(up(left), "left (rectified, matched)"),
              _title(up(disp), "depth: red near, blue far, hatched = no match"),
              _title(up(seg), "green ground, orange obstacle, magenta hole"),
              _title(grid_img, f"grid {rows}x{cols} m: '-' free, '?' unknown, H hole")]
    gap = np.full((panels[0].shape[0], 6, 3), 255, np.uint8)
    row = np.hstack([p for pair in zip(panels, [gap] * 4) for p in pair][:-1])

    # legend: depth scale with metre labels + ground info
    lg = np.full((46, row.shape[1], 3), 255, np.uint8)
    bar_w = min(300, row.shape[1] - 20)
    ramp = cv2.applyColorMap(np.linspace(0, 255, bar_w).astype(np.uint8)[None, :].repeat(12, 0), cv2.COLORMAP_JET)
    lg[6:18, 10:10 + bar_w] = ramp
    for zt in (zmax, 4.0, 2.0, 1.0, 0.5):
        if zt > zmax:
            continue
        t = (1 / zt - 1 / zmax) / (1 / 0.5 - 1 / zmax)
        x = 10 + int(t * (bar_w - 1))
        cv2.line(lg, (x, 18), (x, 22), (0, 0, 0), 1)
        cv2.putText(lg, f"{zt:g} m", (max(0, x - 10), 34), FONT, 0.35, (0, 0, 0), 1, cv2.LINE_AA)
    gr = res.ground
    info = (f"t={g.t:.2f}s  ground: {gr.source}"
            + (f" h={gr.height_m:.2f}m pitch={gr.pitch_deg:.1f} roll={gr.roll_deg:.1f}deg" if gr.plane is not None else "")
            + f"  valid {res.valid.mean() * 100:.0f}%  max range {zmax:g} m")
    cv2.putText(lg, info, (20 + bar_w, 16), FONT, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([row, lg])


def save_png(res: FrontEndResult, path: str | os.PathLike) -> None:
    """Write :func:`render_panels` to ``path`` atomically."""
    path = Path(path)
    img = render_panels(res)
    ok, buf = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover
        raise OSError(f"{path}: PNG encoding failed")
    from sonify.files import atomic_paths  # a unique temporary, renamed into place (or removed)

    with atomic_paths(path) as (tmp,):
        tmp.write_bytes(buf.tobytes())
