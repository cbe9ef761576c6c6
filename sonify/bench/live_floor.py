"""The floor of the live benchmark's underrun counts: a sounddevice output stream whose callback
only writes zeros (no other thread, no GIL contention, no sonify at all), on the same JACK dummy
server, quiet and with the CPU hogs. On these VMs it underruns too (measured: 6 in 30 s quiet,
14 loaded; JACK's own C example client ``jack_metro`` 1-2 in 30 s): what ``sonify live`` shows
beyond this floor is ours, what it shows within it is the machine's.

Run as a child (``python -m sonify.bench.live_floor SECONDS``, JACK_DEFAULT_SERVER set); prints
one JSON line: callbacks, underruns, underrun_at_s (the first 16), seconds.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from typing import Any


def _play(seconds: float) -> dict[str, Any]:
    import sounddevice as sd

    n = {"callbacks": 0, "underruns": 0}
    at: list[float] = []
    t0: list[float] = []

    def callback(outdata, frames, time_info, status) -> None:
        t = time.perf_counter()
        if not t0:
            t0.append(t)
        if status.output_underflow:
            n["underruns"] += 1
            if len(at) < 16:
                at.append(round(t - t0[0], 3))
        outdata.fill(0.0)
        n["callbacks"] += 1

    jack = [h["name"] for h in sd.query_hostapis()].index("JACK Audio Connection Kit")
    device = sd.query_hostapis()[jack]["default_output_device"]
    with sd.OutputStream(samplerate=48000, blocksize=256, channels=2, dtype="float32", callback=callback,
                         latency="low", device=device):
        time.sleep(seconds)
    return {**n, "underrun_at_s": at, "seconds": seconds}


def floor_run(seconds: float, env: dict[str, str]) -> dict[str, Any]:
    """One do-nothing client for ``seconds`` in a child with ``env``; its counts (or ``error``)."""
    r = subprocess.run([sys.executable, "-m", "sonify.bench.live_floor", str(seconds)], env=env,
                       capture_output=True, text=True, timeout=seconds + 60)
    if r.returncode != 0:
        return {"error": (r.stderr.strip().splitlines() or ["exit %d" % r.returncode])[-1]}
    out = json.loads(r.stdout.strip().splitlines()[-1])
    out["underruns_per_min"] = round(60 * out["underruns"] / seconds, 2)
    return out


if __name__ == "__main__":
    print(json.dumps(_play(float(sys.argv[1]))))
