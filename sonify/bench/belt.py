"""Belt benchmark: encoding + schedule rendering per frame against the tonal encoder on the same grids,
and the time to write a 10-minute 8-motor belt WAV. Called by ``sonify bench``.

Everything is relative to baselines measured in the same run (the tonal encoder on the same grids;
real time for the WAV): no wall time is asserted anywhere. This module does not touch the
OPENBLAS_* variables; it reports them so a reader knows the conditions.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

from sonify.haptics.params import BeltParams
from sonify.haptics.renderer import BeltRenderer
from sonify.scene import Camera, Scene, SceneObject


def street_scene() -> Scene:
    """A waist camera walking a pavement: people coming and crossing, poles, a wall, a parked box."""
    objs = (
        SceneObject(kind="person", name="oncoming", x_m=0.3, y_m=9.0, velocity_mps=(0.0, -1.2)),
        SceneObject(kind="person", name="crossing", x_m=-3.0, y_m=4.0, velocity_mps=(0.8, 0.0)),
        SceneObject(kind="pole", name="lamp", x_m=-0.9, y_m=3.0, radius_m=0.08, height_m=4.0, velocity_mps=(0.0, -1.0)),
        SceneObject(kind="pole", name="sign", x_m=1.1, y_m=6.0, radius_m=0.05, height_m=2.5, velocity_mps=(0.0, -1.0)),
        SceneObject(kind="box", name="van", x_m=2.2, y_m=7.0, width_m=1.8, length_m=4.5, height_m=2.2,
                    velocity_mps=(0.0, -1.0)),
        SceneObject(kind="wall", name="shopfront", start_m=(-1.8, 0.0), end_m=(-1.8, 30.0), height_m=3.0),
    )
    return Scene(camera=Camera(height_m=1.0, pitch_deg=10.0, hfov_deg=60.0, vfov_deg=45.0, max_range_m=10.0),
                 objects=objs, name="bench-street", duration_s=8.0)


def _per_frame(fn: Callable[[], Any], frames: int, repeats: int = 5) -> float:
    """Best of ``repeats`` runs of ``fn`` (which processes ``frames`` frames), in seconds per frame."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best / frames


def bench_belt(frames: int = 200, shape: tuple[int, int] = (12, 16), fps: float = 10.0,
               wav_seconds: float = 600.0, wav_motors: int = 8,
               sample_rates: tuple[int, ...] = (8000,)) -> dict:
    """Per-frame costs (µs) and ratios vs the tonal encoder; 10-minute belt WAV seconds and × real time."""
    from sonify.encoders.lechal import LeChalEncoder
    from sonify.encoders.ring_belt import RingBeltEncoder, RingBeltParams
    from sonify.encoders.tonal import TonalEncoder
    from sonify.encoders.varde_belt import VardeBeltEncoder, VardeBeltParams

    scene = street_scene()
    grids = [scene.grid(*shape, t=k / fps) for k in range(frames)]
    encoders = {
        "tonal": TonalEncoder(),
        "varde-belt (mode)": VardeBeltEncoder(VardeBeltParams(statistic="mode")),
        "varde-belt (p90)": VardeBeltEncoder(VardeBeltParams(statistic="p90")),
        "ring-belt (8)": RingBeltEncoder(RingBeltParams(motors=8)),
        "ring-belt (16, pulse)": RingBeltEncoder(RingBeltParams(motors=16, max_on=4, mode="pulse")),
        "lechal": LeChalEncoder(),
    }

    def encode_only(enc):
        def go():
            state = enc.new_state()
            for g in grids:
                enc.encode(g, state)
        return go

    def encode_schedule(enc):
        def go():
            state = enc.new_state()
            r = BeltRenderer(BeltParams(kick_ms=20.0))
            for g in grids:
                r.feed_cues(enc.encode(g, state))
            r.finish()
        return go

    per_frame: dict[str, dict[str, float]] = {}
    for name, enc in encoders.items():
        row = {"encode_us": _per_frame(encode_only(enc), frames) * 1e6}
        if name != "tonal":
            row["encode_schedule_us"] = _per_frame(encode_schedule(enc), frames) * 1e6
        per_frame[name] = row
    base = per_frame["tonal"]["encode_us"]
    for name, row in per_frame.items():
        row["x_tonal_encode"] = (row.get("encode_schedule_us", row["encode_us"])) / base

    # a 10-minute 8-motor schedule from the ring encoder over the street, cycled (t keeps growing)
    ring = RingBeltEncoder(RingBeltParams(motors=wav_motors, max_on=3))
    state = ring.new_state()
    renderer = BeltRenderer(BeltParams(kick_ms=20.0))
    n = int(round(wav_seconds * fps))
    t0 = time.perf_counter()
    for k in range(n):
        renderer.feed_cues(ring.encode(grids[k % frames].at_time(k / fps), state))
    sched = renderer.finish(n / fps)
    schedule_s = time.perf_counter() - t0
    wav: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory(prefix="sonify-bench-belt-") as tmp:
        for sr in sample_rates:
            for mode in ("pwm", "carrier"):
                path = Path(tmp) / f"belt-{mode}-{sr}.wav"
                s = sched.__class__(sched.t_s, sched.motor, sched.duty, sched.motors, sched.layout,
                                    sched.start_s, sched.end_s, BeltParams(sample_rate=sr))
                t0 = time.perf_counter()
                s.write_wav(path, mode=mode)
                dt = time.perf_counter() - t0
                wav[f"{mode}_{sr}hz"] = {"seconds": dt, "x_realtime": sched.end_s / dt,
                                         "bytes": path.stat().st_size}
                path.unlink()
    return {
        "grid": list(shape), "frames": frames, "fps": fps,
        "per_frame": per_frame,
        "schedule_10min": {"frames": n, "rows": len(sched), "seconds": schedule_s,
                           "x_realtime": sched.end_s / schedule_s},
        "wav_10min": {"motors": sched.motors, "duration_s": sched.end_s, "subtype": "PCM_16", **wav},
        "env": {k: os.environ.get(k) for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "OPENBLAS_NUM_THREADS")},
    }


def format_report(r: dict) -> str:
    """A few human lines for ``sonify bench``."""
    lines = [f"belt encoders, {r['grid'][0]}x{r['grid'][1]} grids, {r['frames']} frames (best of 5):"]
    for name, row in r["per_frame"].items():
        extra = f", +schedule {row['encode_schedule_us']:.0f} us" if "encode_schedule_us" in row else ""
        lines.append(f"  {name:24s} encode {row['encode_us']:7.0f} us/frame{extra}  ({row['x_tonal_encode']:.2f}x tonal)")
    s = r["schedule_10min"]
    lines.append(f"  10-min schedule (ring, 8 motors): {s['frames']} frames, {s['rows']} rows, {s['seconds']:.2f} s "
                 f"({s['x_realtime']:.0f}x real time)")
    for k, v in r["wav_10min"].items():
        if isinstance(v, dict):
            lines.append(f"  10-min {r['wav_10min']['motors']}-motor WAV {k}: {v['seconds']:.2f} s "
                         f"({v['x_realtime']:.0f}x real time, {v['bytes'] / 1e6:.0f} MB)")
    return "\n".join(lines)


if __name__ == "__main__":  # python -m sonify.bench.belt
    import json
    import sys

    result = bench_belt()
    print(json.dumps(result, indent=1) if "--json" in sys.argv else format_report(result))
