"""manifest.csv, checked against what it describes: the trial table's conditions and the files on disk."""

import json

from sonify.experiments.batch import run_batch
from sonify.experiments.prepare import Options

from experiments.stimtools import manifest, table


def test_sidecar_and_manifest_record_the_resolved_trial(tmp_path):
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,seed,set.encoder.max_distance_m,meta.c\n"
                             "a,visual-system,2,0,1,42,4,near\n")
    run_batch(trials, Options(out_dir=tmp_path / "o"), progress="none")
    side = json.loads((tmp_path / "o" / "a.json").read_text())
    (row,) = manifest(tmp_path / "o")
    assert side["seed"] == 42 and side["trial"]["meta"] == {"c": "near"}
    assert side["preset"]["parameters"]["encoder"]["max_distance_m"] == 4.0
    assert side["input"]["cell"] == [7, 8] and side["ramp_ms"] == 10.0
    assert json.loads(row["parameters"])["encoder"]["max_distance_m"] == 4.0
    assert row["overrides"] == "encoder.max_distance_m=4" and row["spec_sha256"] == side["spec_sha256"]
    from sonify.files import sha256_file
    assert row["sha256"] == sha256_file(tmp_path / "o" / "a.wav")
    assert float(row["duration_s"]) == 1.0 and float(row["peak_dbfs"]) < -6
