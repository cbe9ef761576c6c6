"""manifest.csv, checked against what it describes: the trial table's conditions and the files on disk."""

import csv
import hashlib
import json

import numpy as np
import pytest
import soundfile as sf

from sonify.experiments.batch import run_batch
from sonify.experiments.manifest import manifest_row, write_manifest
from sonify.experiments.prepare import Options, prepare

from experiments.stimtools import SR, manifest, table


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
    assert row["sha256"] == hashlib.sha256((tmp_path / "o" / "a.wav").read_bytes()).hexdigest()
    assert float(row["duration_s"]) == 1.0 and float(row["peak_dbfs"]) < -6


def test_manifest_rows_are_the_tables_conditions_and_the_files_on_disk(tmp_path):
    """Every column checked against what it describes, known independently of the manifest code:
    the table's conditions (literals here), the cells the angles fall in (worked out by hand for the
    60 x 45 deg view in 16 x 15 cells), and each WAV's hash, length, rate and levels read back."""
    trials = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m,duration_s,seed,meta.block\n"
                             "near,visual-system,-20,10,0.5,0.5,3,A\n"
                             "far,visual-system,12,-5,2.5,0.75,,B\n")
    out = tmp_path / "o"
    run_batch(trials, Options(out_dir=out), progress="none")
    header = (out / "manifest.csv").read_text().splitlines()[0]
    assert header.startswith("trial_id,row,file,sha256,duration_s,sample_rate,peak_dbfs,rms_dbfs,")
    rows = manifest(out)
    # tan(20)/tan(30) = 0.630: column floor((1 - 0.630) / 2 * 16) = 2; tan(10)/tan(22.5) = 0.426: row
    # floor((1 - 0.426) / 2 * 15) = 4; tan(12)/tan(30) = 0.368: column 10; tan(5)/tan(22.5) = 0.211: row 9
    want = [("near", "1", -20.0, 10.0, 0.5, 0.5, "3", {"block": "A"}, (4, 2)),
            ("far", "2", 12.0, -5.0, 2.5, 0.75, "", {"block": "B"}, (9, 10))]
    assert len(rows) == len(want)
    for r, (tid, n, az, el, d, dur, seed, meta, cell) in zip(rows, want):
        assert (r["trial_id"], r["row"], r["kind"], r["preset"], r["encoder"], r["seed"]) == \
            (tid, n, "object", "visual-system", "tonal", seed)
        assert (float(r["azimuth_deg"]), float(r["elevation_deg"]), float(r["distance_m"])) == (az, el, d)
        assert (int(r["cell_row"]), int(r["cell_col"])) == cell
        assert json.loads(r["meta"]) == meta and r["overrides"] == "" and r["input"] == ""
        assert float(r["reference_dbfs"]) == -12.0 and float(r["ramp_ms"]) == 10.0
        assert r["belt_csv"] == r["belt_wav"] == r["png"] == "" and r["lafmax_left_db"] == r["lzfmax_db"] == ""
        wav = out / r["file"]
        assert r["file"] == f"{tid}.wav"
        assert r["sha256"] == hashlib.sha256(wav.read_bytes()).hexdigest()
        x, sr = sf.read(str(wav), dtype="float64")
        assert int(r["sample_rate"]) == sr == SR and x.shape == (round(dur * SR), 2)
        assert float(r["duration_s"]) == pytest.approx(len(x) / sr, abs=1e-9)
        # levels in dBFS, recorded to 3 decimals
        assert float(r["peak_dbfs"]) == pytest.approx(20 * np.log10(np.abs(x).max()), abs=5e-4)
        assert float(r["rms_dbfs"]) == pytest.approx(10 * np.log10(np.mean(x ** 2)), abs=5e-4)
        assert float(r["left_rms_dbfs"]) == pytest.approx(10 * np.log10(np.mean(x[:, 0] ** 2)), abs=5e-4)
        assert float(r["right_rms_dbfs"]) == pytest.approx(10 * np.log10(np.mean(x[:, 1] ** 2)), abs=5e-4)
        # left of centre is louder on the left, right of centre on the right
        assert (float(r["left_rms_dbfs"]) > float(r["right_rms_dbfs"])) == (az < 0)
        side = json.loads((out / f"{tid}.json").read_text())
        assert r["spec_sha256"] == side["spec_sha256"] and len(r["spec_sha256"]) == 64
        assert int(r["limited_blocks"]) == 0
    assert rows[0]["spec_sha256"] != rows[1]["spec_sha256"]


def test_write_manifest_writes_empty_cells_for_missing_values_and_the_header_once(tmp_path):
    (t,) = table(tmp_path, "trial_id,preset,azimuth_deg,elevation_deg,distance_m\na,visual-system,2,0,1\n")
    p = prepare(t, Options(out_dir=tmp_path))
    wav = tmp_path / "a.wav"
    sf.write(str(wav), np.zeros((480, 2), np.float32), SR, subtype="FLOAT")
    side = {"duration_s": 0.01, "sample_rate": SR, "peak_dbfs": None, "rms_dbfs": None, "limited_blocks": 0,
            "encoder": "tonal", "preset": {"parameters": {"grid": {"rows": 15}}}}
    row = manifest_row(p, wav, side)
    write_manifest(tmp_path / "m.csv", [row, row])
    lines = (tmp_path / "m.csv").read_text().splitlines()
    assert len(lines) == 3 and lines[0].startswith("trial_id,") and lines[1] == lines[2]
    with open(tmp_path / "m.csv") as f:
        got = next(csv.DictReader(f))
    assert got["peak_dbfs"] == "" and got["rms_dbfs"] == "" and got["lafmax_db"] == ""
    assert got["sha256"] == hashlib.sha256(wav.read_bytes()).hexdigest() and got["cell_col"] == "8"
    assert json.loads(got["parameters"]) == {"grid": {"rows": 15}}
