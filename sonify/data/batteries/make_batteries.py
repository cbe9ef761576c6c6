"""Regenerates the battery tables here: PYTHONPATH=. python sonify/data/batteries/make_batteries.py"""
from sonify.experiments.trials import make_trials, rows_to_csv
from sonify.grid import cell_angles_deg
az = [round(float(a), 3) for a in cell_angles_deg(16, 60.0)]
el = [round(float(-a), 3) + 0.0 for a in cell_angles_deg(15, 45.0)]  # row 0 (top) first
A8, E7 = az[8], el[7]
common = [("ramp_ms", "10")]
def write(name, factors, consts, prefix, reps=1, order="blocked", preset="visual-system", seed=0, silent=None):
    h, rows = make_trials(factors, reps=reps, seed=seed, order=order, constants=consts, preset=preset, prefix=prefix)
    if silent is not None:  # rows whose stimulus is meant to be silent and still (e.g. "go straight on")
        h = h + ["expect_silence"]
        for r in rows:
            r["expect_silence"] = "true" if silent(r) else "false"
    open(f"sonify/data/batteries/{name}.csv", "w").write(rows_to_csv(h, rows))
    print(name, len(rows))
s = lambda xs: [f"{x:g}" for x in xs]
write("visual-system-distance", [("distance_m", s([0.3, 0.5, 0.75, 1, 1.5, 2, 2.5, 3]))],
      [("azimuth_deg", f"{A8:g}"), ("elevation_deg", f"{E7:g}"), ("duration_s", "1")] + common, "dist-")
write("visual-system-vertical", [("elevation_deg", s(el))],
      [("azimuth_deg", f"{A8:g}"), ("distance_m", "1"), ("duration_s", "1")] + common, "vert-")
write("visual-system-horizontal", [("azimuth_deg", s(az))],
      [("elevation_deg", f"{E7:g}"), ("distance_m", "1"), ("duration_s", "1")] + common, "horiz-")
write("visual-system-combined", [("distance_m", s([0.5, 1.5, 3])), ("elevation_deg", s([el[i] for i in (1, 4, 7, 10, 13)])),
      ("azimuth_deg", s([az[i] for i in (1, 4, 8, 11, 14)]))], [("duration_s", "2")] + common, "comb-")
write("varde-belt-training", [("belt_pattern", ["left", "centre", "right", "blocked"]), ("distance_m", ["1.2", "2.5", "4.5"])],
      [("duration_s", "2")] + common, "belt-", reps=3, order="shuffled", preset="varde-belt", seed=4,
      silent=lambda r: r["belt_pattern"] == "centre" or (r["belt_pattern"] == "blocked" and float(r["distance_m"]) > 2.6))
#   (centre free, or blocked beyond the no-free-path distance: straight on, the belt still, nothing sounds)
