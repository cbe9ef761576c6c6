"""Live benchmark: ``sonify live`` on a paced JACK dummy server and on the bare ALSA null device.

Each run is the real command (``python -m sonify live --source scene:... --stats ...``) in a child
process, on a busy street scene (walls both sides, poles, boxes, a person walking up; 15x16 grid)
at 30 fps, 48 kHz, 256-frame blocks. Reported from the run's own stats:

- callback load p50/p99 (callback time / block period), against the target p99 <= 10 %;
- frame-to-sound latency p50/p99 (frame capture → the output block that first reflects it, at the
  DAC), against the target p99 <= one frame interval + two blocks (33.3 + 10.7 = 44 ms);
- underruns (reported, never asserted), also per minute, beside the floor: the same server's
  underruns under a client that does nothing (:mod:`sonify.bench.live_floor`), quiet and loaded.

The JACK server is our own (a unique name, 48000 Hz, 256-frame periods), started and stopped
here. The ALSA null device runs unpaced (hundreds of times real time): its latency and load say
how the code behaves flat out, not what a walker hears. The children run without
OPENBLAS_CORETYPE/OPENBLAS_L2_SIZE (they slow numpy's BLAS 3-4x on these machines) and say so.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from sonify.bench.env import clean_env
from sonify.bench.live_floor import floor_run
from sonify.bench.live_pairs import HEIGHT, WIDTH, cpu_hogs, make_pairs

FPS = 30.0
SR = 48000
BLOCK = 256
#: Seconds of each floor run (a do-nothing client: the machine's own underruns), at most.
FLOOR_S = 30.0

BENCH_SCENE = """
[scene]
name = "live bench street"
duration_s = 3600.0
[camera]
height_m = 1.2
pitch_deg = 10.0
max_range_m = 8.0
[[object]]
kind = "wall"
start_m = [-2.2, 0.5]
end_m = [-2.2, 14.0]
height_m = 2.5
[[object]]
kind = "wall"
start_m = [2.4, 0.5]
end_m = [2.4, 14.0]
height_m = 1.2
[[object]]
kind = "pole"
x_m = -0.9
y_m = 3.0
radius_m = 0.1
height_m = 3.0
[[object]]
kind = "box"
x_m = 1.0
y_m = 5.0
width_m = 0.8
length_m = 0.5
height_m = 1.0
[[object]]
kind = "person"
x_m = 0.2
y_m = 40.0
velocity_mps = [0.0, -0.6]
"""


def _child_env(**extra: str) -> tuple[dict[str, str], list[str]]:
    """The children's environment: without the BLAS-slowing variables, this package first on the path."""
    return clean_env(pythonpath=True, **extra)


def _run(source: list[str], seconds: float, device: str, env: dict[str, str], tmp: Path, name: str) -> dict[str, Any]:
    """One ``sonify live`` child with ``source`` (its --source and --calib arguments); its stats."""
    stats = tmp / f"{name}.json"
    cmd = [sys.executable, "-m", "sonify", "live", *source, "--device", device,
           "--fps", str(FPS), "--block", str(BLOCK), "--duration", str(seconds), "--stats", str(stats),
           "--allow-unpaced"]  # (the ALSA null device is measured on purpose)
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=seconds + 120)
    if r.returncode != 0:
        return {"error": (r.stderr.strip().splitlines() or ["exit %d" % r.returncode])[-1]}
    return json.loads(stats.read_text())


def _summary(st: dict[str, Any]) -> dict[str, Any]:
    """The run's figures against its targets: load p99 <= 10 %; latency p99 <= one frame interval
    + two blocks + the device's own output latency (as the stream reports it)."""
    if "error" in st:
        return st
    load, lat, fr = st["callback_load"], st["latency_s"], st["frames"]
    out_ms = 1000 * float(st.get("output_latency_s") or 0.0)
    target_ms = 1000 * (1 / FPS + 2 * BLOCK / SR) + out_ms
    pct = lambda v: None if v is None else round(100 * v, 2)
    ms = lambda v: None if v is None else round(1000 * v, 2)
    return {
        "device": st["device"], "wall_s": st["wall_s"], "audio_s": st["audio_s"], "callbacks": st["callbacks"],
        "underruns": st["underruns"],
        "underruns_per_min": round(60 * st["underruns"] / st["wall_s"], 2) if st["wall_s"] else None,
        "callback_load_p50_pct": pct(load["p50"]), "callback_load_p99_pct": pct(load["p99"]),
        "callback_load_max_pct": pct(load["max"]), "callback_load_target_p99_pct": 10.0,
        "output_latency_ms": round(out_ms, 2),
        "latency_p50_ms": ms(lat["p50"]), "latency_p99_ms": ms(lat["p99"]), "latency_max_ms": ms(lat["max"]),
        "latency_target_p99_ms": round(target_ms, 2),
        "frames_source": fr["source"], "frames_applied": fr["applied"],
        "frames_dropped": fr.get("dropped", fr.get("dropped_at_source", 0)),
        "frames_dropped_stale": fr.get("dropped_stale", 0),
        "frames_replaced_before_played": fr["replaced_before_played"],
        "sensor_lost": st["sensor_lost"], "pipeline_errors": st["errors"]["pipeline"],
        "meets_load_target": load["p99"] is not None and load["p99"] <= 0.10,
        "meets_latency_target": lat["p99"] is not None and 1000 * lat["p99"] <= target_ms,
    }


def _loaded(summary: dict[str, Any], quiet_target_ms: float | None) -> dict[str, Any]:
    """A loaded run's summary judged against twice the quiet target (issue 21)."""
    if "error" in summary or quiet_target_ms is None:
        return summary
    summary["latency_target_p99_ms"] = round(2 * quiet_target_ms, 2)
    p99 = summary["latency_p99_ms"]
    summary["meets_latency_target"] = p99 is not None and p99 <= 2 * quiet_target_ms
    return summary


@contextlib.contextmanager
def _jack_server():
    """Our own JACK dummy server (a unique name, SR Hz, BLOCK-frame periods); yields its name."""
    name = f"sonify-bench-{os.getpid()}"
    jack = subprocess.Popen(["jackd", "-t", "2000", "-n", name, "-d", "dummy", "-r", str(SR), "-p", str(BLOCK)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        if shutil.which("jack_wait"):
            subprocess.run(["jack_wait", "-s", name, "-w", "-t", "10"], capture_output=True, timeout=20)
        else:
            time.sleep(2.0)
        yield name
    finally:
        jack.terminate()
        try:
            jack.wait(timeout=5)
        except subprocess.TimeoutExpired:
            jack.kill()


def bench_live(seconds: float = 60.0, stereo: bool = True) -> dict[str, Any]:
    """Run the live benchmark (``seconds`` per run); returns the results (see module doc)."""
    out: dict[str, Any] = {"setup": f"scene source at {FPS:g} fps (15x16 grid, visual-system), {SR} Hz, "
                                    f"{BLOCK}-frame blocks, {seconds:g} s per run"}
    with tempfile.TemporaryDirectory(prefix="sonify-bench-live-") as tmpdir:
        tmp = Path(tmpdir)
        scene = tmp / "street.toml"
        scene.write_text(BENCH_SCENE)
        scene_src = ["--source", f"scene:{scene}"]
        # 1. paced: our own JACK dummy server; the scene, then stereo pairs quiet and loaded
        if shutil.which("jackd") is None:
            out["jack_dummy"] = {"error": "jackd not installed (apt-get install jackd2)"}
        else:
            with _jack_server() as name:
                env, unset = _child_env(JACK_DEFAULT_SERVER=name, JACK_NO_START_SERVER="1")
                out["jack_dummy"] = _summary(_run(scene_src, seconds, "JACK", env, tmp, "jack"))
                if stereo:
                    calib = make_pairs(tmp / "pairs", seconds + 5, FPS)
                    pairs = ["--source", f"pairs:{tmp / 'pairs'}", "--calib", str(calib)]
                    quiet = out["jack_dummy_pairs"] = _summary(_run(pairs, seconds, "JACK", env, tmp, "pairs"))
                    with cpu_hogs() as pids:
                        loaded = _summary(_run(pairs, seconds, "JACK", env, tmp, "pairs-loaded"))
                    loaded["cpu_hogs"] = len(pids)
                    out["jack_dummy_pairs_loaded"] = _loaded(loaded, quiet.get("latency_target_p99_ms"))
                floor_s = min(seconds, FLOOR_S)
                out["jack_dummy_floor"] = floor_run(floor_s, env)
                with cpu_hogs():
                    out["jack_dummy_floor_loaded"] = floor_run(floor_s, env)
        # 2. unpaced: the ALSA null device through a private ~/.asoundrc
        home = tmp / "home"
        home.mkdir()
        (home / ".asoundrc").write_text("pcm.!default {\n  type null\n}\nctl.!default {\n  type hw\n  card 0\n}\n")
        env, unset = _child_env(HOME=str(home), JACK_NO_START_SERVER="1")
        out["alsa_null"] = _summary(_run(scene_src, seconds, "default", env, tmp, "alsa"))
        out["alsa_null"]["note"] = "unpaced (runs flat out): load and latency are not what a walker hears"
    if stereo:
        out["stereo_setup"] = (f"pairs:DIR {WIDTH}x{HEIGHT} at {FPS:g} fps (PNG pairs decoded and matched every "
                               f"frame, visual-system's front end); loaded = one CPU hog process per core")
    out["environment"] = {"unset_for_this_run": " and ".join(unset)}
    return out


if __name__ == "__main__":  # python -m sonify.bench.live [SECONDS]
    print(json.dumps(bench_live(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0), indent=2))
