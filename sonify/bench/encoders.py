"""Encoder benchmark: per-frame encode time of every built-in encoder (objects and the belts
included) on 15x16 and 30x40 grids of a moving street, side by side with the tonal encoder in the
same run, and the walkable-space model alone (``walkable``: footprints, memory and the corridor
layer the guidance encoders decide from; its share of each guidance encoder is ``walkable_in_<name>``).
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
    from sonify.encoders.lechal import LeChalEncoder
    from sonify.encoders.nearest import NearestEncoder
    from sonify.encoders.objects import ObjectsEncoder
    from sonify.encoders.ring_belt import RingBeltEncoder
    from sonify.encoders.scan import ScanEncoder
    from sonify.encoders.tonal import TonalEncoder
    from sonify.encoders.varde_belt import VardeBeltEncoder

    scene = street_scene()
    encoders = {"tonal": TonalEncoder(), "objects": ObjectsEncoder(), "freespace": FreeSpaceEncoder(),
                "scan": ScanEncoder(), "nearest": NearestEncoder(), "varde-belt": VardeBeltEncoder(),
                "ring-belt": RingBeltEncoder(), "lechal": LeChalEncoder(), "walkable": _WalkableOnly()}
    guidance = ("freespace", "nearest", "varde-belt", "ring-belt", "lechal")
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
        for name in guidance:
            row[f"walkable_in_{name}"] = row["walkable_us"] / row[f"{name}_us"]
        out[f"{rows}x{cols}"] = row
    return out


class _WalkableOnly:
    """The walkable-space model as the guidance encoders call it (default body, with memory)."""

    def new_state(self) -> dict:
        from sonify.walkable import Memory

        return {"memory": Memory(), "cache": {}}

    def encode(self, grid, state):
        from sonify.walkable import Body, walkable

        return walkable(grid, Body(), state["memory"], state["cache"])


if __name__ == "__main__":  # python -m sonify.bench.encoders
    import json

    print(json.dumps(bench_encoders(), indent=1))
