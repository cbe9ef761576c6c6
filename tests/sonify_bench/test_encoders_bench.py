"""The encoder benchmark's section: every audio encoder, objects included, timed on 15x16 and 30x40
grids beside the tonal encoder of the same run (no wall time asserted)."""

from sonify.bench.encoders import bench_encoders


def test_every_encoder_on_both_grids_beside_tonal():
    r = bench_encoders(frames=3, repeats=1)
    for shape in ("15x16", "30x40"):
        row = r[shape]
        for name in ("objects", "freespace", "scan", "nearest"):
            assert row[f"{name}_us"] > 0
            assert row[f"{name}_x_tonal"] == row[f"{name}_us"] / row["tonal_us"]
