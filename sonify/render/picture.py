"""Pictures of what was heard: each snapshot's depth grid beside its cue map, drawn with cv2.

Left panel: the grid, near = bright, free = black, unknown = hatched (a pattern, not a colour, so
it reads in greyscale and for colour-blind eyes), holes marked with an "H". Right panel: one disc
per sounding voice at its (azimuth, pitch) place, its size growing with level; the pitch of each
row is written beside it and "L"/"R" mark the sides. Text carries the meaning; colour only helps.
"""

from __future__ import annotations

import math
from typing import Sequence

import cv2
import numpy as np

from sonify.cues import Cues
from sonify.grid import DepthGrid

CELL = 24
FONT = cv2.FONT_HERSHEY_SIMPLEX


def note_name(freq_hz: float) -> str:
    """'C4'-style name of the equal-tempered note nearest ``freq_hz`` (A4 = 440 Hz): a row's label."""
    n = round(12 * math.log2(freq_hz / 440.0)) + 57
    return ["C", "C#", "D", "D#", "E", "F", "F#", "G", "G#", "A", "A#", "B"][n % 12] + str(n // 12)


def _hatch_tile() -> np.ndarray:
    tile = np.full((CELL, CELL, 3), 60, np.uint8)
    for k in range(0, 2 * CELL, 6):  # diagonal hatching marks unknown cells
        cv2.line(tile, (k, 0), (0, k), (160, 160, 160), 1)
    return tile


_HATCH = _hatch_tile()


def _grid_panel(grid: DepthGrid) -> np.ndarray:
    rows, cols = grid.shape
    img = np.zeros((rows * CELL, cols * CELL, 3), np.uint8)
    hole = grid.mask("hole")
    for r in range(rows):
        for c in range(cols):
            d = float(grid.distance[r, c])
            y0, x0 = r * CELL, c * CELL
            if math.isnan(d):
                img[y0:y0 + CELL, x0:x0 + CELL] = _HATCH
            elif math.isfinite(d):
                v = int(255 * (1 - min(d, grid.max_range_m) / grid.max_range_m) * 0.85 + 38)
                img[y0:y0 + CELL, x0:x0 + CELL] = (v, v, v)
                if hole[r, c]:
                    cv2.putText(img, "H", (x0 + 6, y0 + 17), FONT, 0.5, (0, 0, 255), 2)
    for r in range(rows + 1):
        cv2.line(img, (0, r * CELL), (cols * CELL, r * CELL), (90, 90, 90), 1)
    for c in range(cols + 1):
        cv2.line(img, (c * CELL, 0), (c * CELL, rows * CELL), (90, 90, 90), 1)
    return img


def _cue_panel(grid: DepthGrid, cues: Cues, row_freqs: Sequence[float] | None) -> np.ndarray:
    rows, cols = grid.shape
    label_w = 44
    img = np.full((rows * CELL, cols * CELL + label_w, 3), 255, np.uint8)
    bank = cues.bank
    gains = bank.gain
    for i, key in enumerate(bank.keys):
        if isinstance(key, tuple) and len(key) == 3 and key[0] == "cell":
            r, c = key[1], key[2]
        else:  # voice not tied to a cell: place by its angles
            c = int(np.clip(round((bank.azimuth_deg[i] / (grid.hfov_deg / 2) + 1) / 2 * cols - 0.5), 0, cols - 1))
            r = int(np.clip(round((1 - (bank.elevation_deg[i] / (grid.vfov_deg / 2) + 1) / 2) * rows - 0.5), 0, rows - 1))
        level_db = 20 * math.log10(max(gains[i], 1e-6))
        radius = int(np.clip((level_db + 40) / 40 * (CELL / 2 - 2), 2, CELL / 2 - 1))
        centre = (label_w + c * CELL + CELL // 2, r * CELL + CELL // 2)
        cv2.circle(img, centre, radius, (40, 40, 200), -1)
        cv2.circle(img, centre, radius, (0, 0, 0), 1)
    if row_freqs is not None:
        for r, f in enumerate(row_freqs):
            cv2.putText(img, note_name(f), (2, r * CELL + 16), FONT, 0.4, (0, 0, 0), 1)
    return img


def draw_snapshots(snapshots: Sequence[tuple[DepthGrid, Cues]], row_freqs: Sequence[float] | None = None,
                   title: str = "") -> np.ndarray:
    """One BGR image: a row per snapshot, grid on the left, cue map on the right, times and legend."""
    if not snapshots:
        raise ValueError("draw_snapshots needs at least one (grid, cues) pair")
    bands = []
    for grid, cues in snapshots:
        left, right = _grid_panel(grid), _cue_panel(grid, cues, row_freqs)
        gap = np.full((left.shape[0], 16, 3), 255, np.uint8)
        body = np.concatenate([left, gap, right], axis=1)
        head = np.full((22, body.shape[1], 3), 255, np.uint8)
        n_unknown = int(np.count_nonzero(grid.unknown))
        text = f"t = {grid.t:5.2f} s   voices: {len(cues.bank)}   unknown cells: {n_unknown}"
        if cues.events:
            text += "   events: " + ", ".join(e.name for e in cues.events)
        cv2.putText(head, text, (4, 16), FONT, 0.45, (0, 0, 0), 1)
        bands.append(np.concatenate([head, body], axis=0))
    width = max(b.shape[1] for b in bands)
    bands = [np.pad(b, ((0, 8), (0, width - b.shape[1]), (0, 0)), constant_values=255) for b in bands]
    legend = np.full((40, width, 3), 255, np.uint8)
    cv2.putText(legend, "left: depth grid (bright = near, black = free, hatched = unknown, H = hole)",
                (4, 15), FONT, 0.4, (0, 0, 0), 1)
    cv2.putText(legend, "right: voices (disc size = level, row label = pitch; left side = left ear)",
                (4, 32), FONT, 0.4, (0, 0, 0), 1)
    parts = []
    if title:
        top = np.full((26, width, 3), 255, np.uint8)
        cv2.putText(top, title, (4, 18), FONT, 0.55, (0, 0, 0), 1)
        parts.append(top)
    return np.concatenate(parts + bands + [legend], axis=0)


def encode_png(image: np.ndarray) -> bytes:
    """The PNG file's bytes of ``image``."""
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise ValueError("PNG encoding failed")
    return buf.tobytes()


def write_png(path, image: np.ndarray) -> None:
    """Encode and write atomically (the PNG appears whole or not at all)."""
    from sonify.files import atomic_paths

    data = encode_png(image)
    with atomic_paths(path) as (tmp,):
        tmp.write_bytes(data)
