"""Benchmark (not collected by default): whole front end vs the bare OpenCV matcher, one thread.

    python tests/bench/bench_frontend.py [--frames N] [--json]

Reports ratios against the baseline measured in the same run; asserts nothing about wall time.
"""

import argparse
import json

from sonify.stereo.bench import bench_frontend, format_report


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=15)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a [frontend] override")
    a = ap.parse_args()
    over = {}
    for kv in a.set:
        k, v = kv.split("=", 1)
        over[k] = int(v) if v.lstrip("-").isdigit() else (float(v) if v.replace(".", "", 1).isdigit() else
                                                           {"true": True, "false": False}.get(v, v))
    rep = bench_frontend(frames=a.frames, overrides=over)
    print(json.dumps(rep, indent=1) if a.json else format_report(rep))


def test_bench_runs():  # collected only when tests/bench is asked for explicitly
    rep = bench_frontend(frames=2, sizes=((320, 240),))
    assert all(r["ratio"] > 0 for r in rep["results"])


if __name__ == "__main__":
    main()
