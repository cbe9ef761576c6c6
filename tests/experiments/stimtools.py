"""Helpers shared by the stimulus tests: run a batch, read its manifest and WAVs back from disk.

Imported as ``experiments.stimtools`` (``tests`` is on the pytest pythonpath)."""

import csv
import json

import numpy as np
import soundfile as sf

from sonify.experiments.batch import load_trials, run_batch
from sonify.experiments.levels import load_calibration
from sonify.experiments.prepare import Options
from sonify.experiments.trials import parse_table

SR = 48000
CEILING = 10 ** (-6 / 20)  # the shipped presets' limiter ceiling, -6 dBFS, as a linear peak


def battery(tmp_path, name, limit=None, **kw):
    """Render a shipped battery into ``tmp_path/name``; every WAV peaks within the ceiling and
    starts and ends at zero (its ramps)."""
    trials, _ = load_trials(None, name, limit)
    res = run_batch(trials, Options(out_dir=tmp_path / name, **kw), progress="none")
    assert not res.failures
    rows = manifest(tmp_path / name)
    for r in rows:
        x = read(tmp_path / name, r)
        assert np.abs(x).max() <= CEILING + 1e-7 and not x[0].any() and not x[-1].any()
    return res, rows


def manifest(out):
    with open(out / "manifest.csv") as f:
        return list(csv.DictReader(f))


def read(out, row):
    x, sr = sf.read(str(out / row["file"]), dtype="float64")
    assert sr == SR
    return x


def steady(x, ms=50):
    """``x`` without its first and last ``ms`` milliseconds (the ramps)."""
    n = int(ms * 1e-3 * SR)
    return x[n:-n]


def table(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return parse_table(p)


def cal_file(tmp_path, left=100.0, right=102.0):
    p = tmp_path / "cal.json"
    p.write_text(json.dumps({"headphone": "test phones", "db_spl_at_0dbfs": {"left": left, "right": right}}))
    return load_calibration(p)
