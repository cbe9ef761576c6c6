"""The views and walks :func:`sonify.testing.check_encoder` feeds an encoder, and a comparable
form of Cues. Deterministic: the same calls give the same grids. Distances in metres, fields of
view in degrees, times in seconds."""

from __future__ import annotations

import json

import numpy as np

from sonify.cues import Cues
from sonify.grid import DepthGrid

#: Grid shapes an encoder must always encode, and odd ones it may refuse with a ParameterError.
STANDARD_SHAPES = ((15, 16), (32, 40))
ODD_SHAPES = ((1, 1), (1, 16), (15, 1), (7, 3))
#: (horizontal, vertical) fields of view tried, degrees.
FOVS = ((60.0, 45.0), (120.0, 90.0), (10.0, 8.0))
#: Frame rate of the walks (frames per second).
FPS = 15.0


def grid(distance: np.ndarray, fov: tuple[float, float] = FOVS[0], t: float = 0.0, masks=None) -> DepthGrid:
    """A DepthGrid of these distances (m): confidence 1 where measured, 0 where unknown (NaN)."""
    d = np.asarray(distance, dtype=np.float32)
    conf = np.where(np.isnan(d), 0.0, 1.0).astype(np.float32)
    return DepthGrid(d, conf, fov[0], fov[1], t=t, max_range_m=10.0, masks=masks or {})


def content_grids(shape: tuple[int, int], fov: tuple[float, float], t: float = 0.0) -> dict[str, DepthGrid]:
    """The test views of one shape and field of view, by name (deterministic)."""
    rows, cols = shape
    c0, c1 = cols // 3, max(cols // 3 + 1, (2 * cols + 2) // 3)
    pole = np.full(shape, np.inf)
    pole[:, c0:c1] = 0.5
    ramp = np.repeat(np.linspace(12.0, 1.5, rows)[:, None], cols, axis=1)
    ramp[: rows // 3] = np.inf
    rng = np.random.default_rng(rows * 1000 + cols)
    mixed = rng.uniform(0.2, 12.0, shape)
    pick = rng.integers(0, 3, shape)
    mixed[pick == 0] = np.nan
    mixed[pick == 1] = np.inf
    hole_mask = np.zeros(shape, dtype=bool)
    hole_mask[rows - max(1, rows // 4):, c0:c1] = True
    holed = mixed.copy()
    holed[hole_mask] = 2.0
    out = {"unknown": np.full(shape, np.nan), "free": np.full(shape, np.inf), "wall-1m": np.full(shape, 1.0),
           "pole-0.5m": pole, "ground": ramp, "mixed": mixed, "far": np.full(shape, 50.0),
           "tiny": np.full(shape, 0.01)}
    out.update(unknown_beside(shape))
    grids = {k: grid(v, fov, t) for k, v in out.items()}
    conf = rng.uniform(0.0, 1.0, shape).astype(np.float32)
    conf[np.isnan(mixed)] = 0.0
    grids["mixed-confidence"] = DepthGrid(mixed.astype(np.float32), conf, fov[0], fov[1], t=t)
    grids["hole"] = grid(holed, fov, t, {"hole": hole_mask})
    return grids


def unknown_beside(shape: tuple[int, int]) -> dict[str, np.ndarray]:
    """Near obstacles with unknown (NaN) cells beside them, as a stereo front end leaves them (the
    blind strip left of a near object, a texture-less patch): a wall at 1 m with its centre cell
    unknown, and a pole at 0.5 m with unknown columns either side (the rest free). Unknown is
    never free, and never hides a near obstacle: an encoder that takes ``np.argmin`` (or ``min``)
    over distances with NaN in them gets NaN and goes silent here. A 1-cell grid keeps its wall
    (one unknown cell would make it all unknown); distances in metres."""
    rows, cols = shape
    wall = np.full(shape, 1.0)
    if rows * cols > 1:
        wall[rows // 2, cols // 2] = np.nan
    c0, c1 = cols // 3, max(cols // 3 + 1, (2 * cols + 2) // 3)
    pole = np.full(shape, np.inf)
    pole[:, c0:c1] = 0.5
    pole[:, max(0, c0 - 1):c0] = np.nan
    pole[:, c1:c1 + 1] = np.nan
    return {"wall-1m-one-unknown": wall, "pole-0.5m-unknown-beside": pole}


def stream(n: int = 60, shape: tuple[int, int] = (15, 16), seed: int = 0) -> list[DepthGrid]:
    """A 15 fps walk: an obstacle ahead approaching from 6 m to 0.4 m, then unknown, free, mixed."""
    rows, cols = shape
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        phase = i * 4 // n
        if phase == 0:
            d = np.full(shape, np.inf)
            d[rows // 4:, cols // 3:(2 * cols) // 3] = 6.0 - 5.6 * i / max(1, n // 4 - 1)
        elif phase == 1:
            d = np.full(shape, np.nan)
        elif phase == 2:
            d = np.full(shape, np.inf)
        else:
            d = rng.uniform(0.3, 9.0, shape)
            d[rng.random(shape) < 0.3] = np.nan
        out.append(grid(d, t=i / FPS))
    return out


def canonical(cues: Cues, with_time: bool = True) -> tuple:
    """Cues as plain, comparable values (voices sorted by key)."""
    b = cues.bank
    voices = sorted((repr(k), float(f), float(g), float(a), float(e), b.timbre_of(i))
                    for i, (k, f, g, a, e) in enumerate(zip(b.keys, b.freq_hz, b.gain, b.azimuth_deg,
                                                            b.elevation_deg)))
    h = cues.haptic
    haptic = None if h is None else (h.duty, h.pulse_hz, h.layout)
    events = tuple((e.name, float(e.t) if with_time else 0.0,
                    json.dumps(dict(e.data), sort_keys=True, default=repr)) for e in cues.events)
    return (cues.t if with_time else 0.0, tuple(voices), haptic, events)


def audible(cues: Cues) -> bool:
    return bool(len(cues.bank) and np.any(cues.bank.gain > 0)) or bool(
        cues.haptic is not None and any(x > 0 for x in cues.haptic.duty)) or bool(cues.events)
