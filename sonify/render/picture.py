"""Pictures of what was heard and felt: each snapshot's depth grid beside its cues, drawn with cv2.

Each snapshot is a band under its caption (the lines of
:func:`sonify.render.snapshot_facts.caption_lines`: time, voices, belt duties, bleeps, events).
Left panel: the grid, near = bright, free = black, unknown = hatched (a pattern, not a colour, so
it reads in greyscale and for colour-blind eyes), holes marked with an "H"; beside it the distance
scale of that shading, ticked in metres. Middle panel: one disc per sounding voice at its
(azimuth, pitch) place, its size growing with level, the pitch of each row written beside it; a
ring "B" for each bleep heard up to then. Right panel (belt presets): a bar per motor whose filled
height is its duty. Text carries the meaning; colour only helps.
"""

from __future__ import annotations

import math
from typing import Sequence

import cv2
import numpy as np

from sonify.cues import Cues
from sonify.grid import DepthGrid
from sonify.render.picture_parts import (CELL, FONT, body_height, distance_scale, duty_panel,  # noqa: F401
                                         grey_of, text_band)
from sonify.render.snapshot_facts import note_name, snapshot_facts  # noqa: F401  (note_name: re-exported)




def _hatch_tile() -> np.ndarray:
    tile = np.full((CELL, CELL, 3), 60, np.uint8)
    for k in range(0, 2 * CELL, 6):  # diagonal hatching marks unknown cells
        cv2.line(tile, (k, 0), (0, k), (160, 160, 160), 1)
    return tile


_HATCH = _hatch_tile()
#: Colour of a bleep's ring (BGR; the voices' discs are red, the duty bars orange).
BLEEP_BGR = (200, 90, 0)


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
                v = grey_of(d, grid.max_range_m)
                img[y0:y0 + CELL, x0:x0 + CELL] = (v, v, v)
                if hole[r, c]:
                    cv2.putText(img, "H", (x0 + 6, y0 + 17), FONT, 0.5, (0, 0, 255), 2)
    for r in range(rows + 1):
        cv2.line(img, (0, r * CELL), (cols * CELL, r * CELL), (90, 90, 90), 1)
    for c in range(cols + 1):
        cv2.line(img, (c * CELL, 0), (c * CELL, rows * CELL), (90, 90, 90), 1)
    return img


def _cue_panel(grid: DepthGrid, cues: Cues, row_freqs: Sequence[float] | None, bleeps: Sequence[dict] = ()) -> np.ndarray:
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
    for b in bleeps:  # a ring at its direction, on the row of its pitch (the middle row without rows' pitches)
        c = int(np.clip(round((b["azimuth_deg"] / (grid.hfov_deg / 2) + 1) / 2 * cols - 0.5), 0, cols - 1))
        r = rows // 2 if row_freqs is None else int(np.argmin([abs(math.log2(f / b["pitch_hz"])) for f in row_freqs]))
        centre = (label_w + c * CELL + CELL // 2, r * CELL + CELL // 2)
        cv2.circle(img, centre, CELL // 2 - 1, BLEEP_BGR, 2)
        cv2.putText(img, "B", (centre[0] - 4, centre[1] + 5), FONT, 0.4, BLEEP_BGR, 1)
    cv2.rectangle(img, (label_w, 0), (img.shape[1] - 1, img.shape[0] - 1), (160, 160, 160), 1)  # the field of view
    if row_freqs is not None:
        for r, f in enumerate(row_freqs):
            cv2.putText(img, note_name(f), (2, r * CELL + 16), FONT, 0.4, (0, 0, 0), 1)
    return img


def _pad_to(img: np.ndarray, height: int) -> np.ndarray:
    return np.pad(img, ((0, height - img.shape[0]), (0, 0), (0, 0)), constant_values=255)


def _band(grid: DepthGrid, cues: Cues, facts: dict, row_freqs: Sequence[float] | None) -> np.ndarray:
    """One snapshot: caption lines over grid | distance scale | cue map | belt duty bars."""
    height = body_height(grid.rows)
    parts = [_grid_panel(grid), _gap(6), distance_scale(grid.rows * CELL, grid.max_range_m), _gap(10),
             _cue_panel(grid, cues, row_freqs, facts.get("bleeps", ()))]
    if facts.get("motors"):
        parts += [_gap(12), duty_panel([m["duty"] for m in facts["motors"]], height)]
    body = np.concatenate([_pad_to(p if p.shape[0] > 1 else np.full((height, p.shape[1], 3), 255, np.uint8), height)
                           for p in parts], axis=1)
    head = text_band(facts["caption"], max(body.shape[1], 480))
    body = np.pad(body, ((0, 0), (0, head.shape[1] - body.shape[1]), (0, 0)), constant_values=255)
    return np.concatenate([head, body], axis=0)


def _gap(w: int) -> np.ndarray:
    return np.full((1, w, 3), 255, np.uint8)


def draw_snapshots(snapshots: Sequence[tuple[DepthGrid, Cues]], row_freqs: Sequence[float] | None = None,
                   title: str = "", facts: Sequence[dict] | None = None) -> np.ndarray:
    """One BGR image: a band per snapshot (its caption, grid, distance scale, cue map and, for a
    belt, duty bars), then the legend. ``facts``: each snapshot's
    :func:`sonify.render.snapshot_facts.snapshot_facts` (what the caption says; made from the
    frame alone when not given)."""
    if not snapshots:
        raise ValueError("draw_snapshots needs at least one (grid, cues) pair")
    if facts is None:
        facts = [snapshot_facts(g, c) for g, c in snapshots]
    bands = [_band(g, c, f, row_freqs) for (g, c), f in zip(snapshots, facts)]
    width = max(b.shape[1] for b in bands)
    bands = [np.pad(b, ((0, 8), (0, width - b.shape[1]), (0, 0)), constant_values=255) for b in bands]
    legend = text_band(LEGEND, width, 0.4)
    parts = []
    if title:
        parts.append(text_band([title], width, 0.5, 20))
    return np.concatenate(parts + bands + [legend], axis=0)


#: The legend under every snapshot picture.
LEGEND = ("left: depth grid (bright = near, black = free, hatched = unknown, H = hole); "
          "beside it the distance scale of its shading, in metres",
          "middle: voices (filled disc at its direction and pitch row, size = level; left side = left ear); "
          "ring B = a bleep heard up to then",
          "right (belt presets): one bar per motor, filled height = duty (0-100 %), motor name under it")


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
