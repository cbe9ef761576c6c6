"""Encoder benchmark: per-frame encode time of every built-in audio encoder (objects included) on
15x16 and 30x40 grids of a moving street, side by side with the tonal encoder in the same run.
Called by ``sonify bench`` (section ``encoders``).

Ratios against the tonal encoder timed on the same grids in the same run carry the result; the
microseconds are the best of 5 passes over the same frames (the machine's noise only slows a pass).
"""

from __future__ import annotations

import time
from typing import Any

from sonify.bench.belt import street_scene


def bench_encoders(frames: int = 60, shapes: tuple[tuple[int, int], ...] = ((15, 16), (30, 40)),
                   fps: float = 15.0, repeats: int = 5) -> dict[str, Any]:
    """{"15x16": {"tonal_us": ..., "objects_us": ..., "objects_x_tonal": ...}, ...}: µs per frame."""
    from sonify.encoders.freespace import FreeSpaceEncoder
    from sonify.encoders.nearest import NearestEncoder
    from sonify.encoders.objects import ObjectsEncoder
    from sonify.encoders.scan import ScanEncoder
    from sonify.encoders.tonal import TonalEncoder

    scene = street_scene()
    encoders = {"tonal": TonalEncoder(), "objects": ObjectsEncoder(), "freespace": FreeSpaceEncoder(),
                "scan": ScanEncoder(), "nearest": NearestEncoder()}
    out: dict[str, Any] = {"frames": frames}
    for rows, cols in shapes:
        grids = [scene.grid(rows, cols, t=k / fps) for k in range(frames)]
        row: dict[str, float] = {}
        for name, enc in encoders.items():
            best = float("inf")
            for _ in range(repeats):
                state = enc.new_state()
                t0 = time.perf_counter()
                for g in grids:
                    enc.encode(g, state)
                best = min(best, time.perf_counter() - t0)
            row[f"{name}_us"] = best / frames * 1e6
        for name in encoders:
            if name != "tonal":
                row[f"{name}_x_tonal"] = row[f"{name}_us"] / row["tonal_us"]
        out[f"{rows}x{cols}"] = row
    return out


if __name__ == "__main__":  # python -m sonify.bench.encoders
    import json

    print(json.dumps(bench_encoders(), indent=1))
