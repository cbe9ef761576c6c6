"""``manifest.csv``: one row per rendered trial, in table order, rebuilt at the end of every batch.

Each row joins what the table asked for (trial id and row, kind, preset, angles in degrees,
distance in metres, belt pattern, input, seed, overrides, ``meta.*`` as JSON) with what was
written and measured (the WAV's name, sha256, duration in s, sample rate in Hz, peak and RMS in
dBFS, LZFmax and LAFmax in dB SPL per ear and binaural when calibrated (sonify.experiments.levels),
where an object actually plays (``placed_*``, sonify.experiments.placement), limited blocks, the
side files) and the spec hash
a re-run compares (:func:`done_row`).
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any, Sequence

from sonify.csvcells import safe_row

from sonify.experiments.levels import LEVEL_COLUMNS
from sonify.experiments.prepare import Options, Prepared
from sonify.files import atomic_paths, sha256_file, sidecar_path

MANIFEST = "manifest.csv"
MANIFEST_COLUMNS = (
    "trial_id", "row", "file", "sha256", "duration_s", "sample_rate", "peak_dbfs", "rms_dbfs",
    "left_rms_dbfs", "right_rms_dbfs", *LEVEL_COLUMNS, "reference_dbfs", "ramp_ms", "limited_blocks",
    "kind", "preset", "encoder", "azimuth_deg", "elevation_deg", "placed_azimuth_deg", "placed_elevation_deg",
    "distance_m", "cell_row", "cell_col",
    "belt_pattern", "input", "seed", "overrides", "belt_csv", "belt_wav", "png", "spec_sha256", "meta",
    "parameters",
)



def manifest_row(prep: Prepared, wav: Path, side: dict[str, Any]) -> dict[str, Any]:
    """The manifest row of a trial from its table row, the WAV on disk (hashed here) and its sidecar."""
    t = prep.trial
    spl = side.get("levels") or {}
    outputs = side.get("outputs", {})
    return {
        "trial_id": t.trial_id, "row": t.row, "file": wav.name,
        "sha256": side.get("files", {}).get(wav.name, {}).get("sha256") or sha256_file(wav),
        "duration_s": side["duration_s"], "sample_rate": side["sample_rate"], "peak_dbfs": side["peak_dbfs"],
        "rms_dbfs": side["rms_dbfs"], "left_rms_dbfs": side.get("left_rms_dbfs"),
        "right_rms_dbfs": side.get("right_rms_dbfs"),
        **{k: spl.get(k) for k in LEVEL_COLUMNS}, "reference_dbfs": prep.reference_dbfs,
        "ramp_ms": t.ramp_ms, "limited_blocks": side["limited_blocks"], "kind": t.kind, "preset": t.preset,
        "encoder": side["encoder"], "azimuth_deg": t.azimuth_deg, "elevation_deg": t.elevation_deg,
        "placed_azimuth_deg": side.get("placed_azimuth_deg"), "placed_elevation_deg": side.get("placed_elevation_deg"),
        "distance_m": t.distance_m, "cell_row": None if prep.cell is None else prep.cell[0],
        "cell_col": None if prep.cell is None else prep.cell[1], "belt_pattern": t.belt_pattern,
        "input": next((getattr(t, k) for k in ("scene", "grid", "left") if getattr(t, k)), ""),
        "seed": t.seed, "overrides": ";".join(t.overrides), "belt_csv": outputs.get("belt_csv", ""),
        "belt_wav": outputs.get("belt_wav", ""), "png": outputs.get("png", ""), "spec_sha256": prep.spec_sha256,
        "meta": json.dumps(dict(t.meta), sort_keys=True) if t.meta else "",
        "parameters": json.dumps(side["preset"]["parameters"], sort_keys=True, separators=(",", ":")),
    }


def write_manifest(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    """``rows`` as CSV with the MANIFEST_COLUMNS header (None as an empty cell), written atomically."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(MANIFEST_COLUMNS), lineterminator="\n")
    w.writeheader()
    for r in rows:  # text cells such as a trial id "=x" are written '=x (sonify.csvcells)
        w.writerow(safe_row({k: ("" if r.get(k) is None else r.get(k)) for k in MANIFEST_COLUMNS}))
    with atomic_paths(path) as (tmp,):
        tmp.write_text(buf.getvalue(), encoding="utf-8")


def _file_record(path: Path) -> dict[str, Any]:
    """What :func:`seal` records of a file: its length in bytes and its sha256."""
    return {"bytes": path.stat().st_size, "sha256": sha256_file(path)}


def seal(wav: Path, side: dict[str, Any], written: dict[str, Path]) -> None:
    """Record in ``side`` (as ``files``: name -> bytes, sha256) the WAV and each side file of the
    trial, from ``written`` (final name -> the file holding its bytes: the trial's temporaries,
    before they are published with this sidecar): a re-run calls the trial unchanged only when
    every file still has that length and hash (:func:`done_row`). A sidecar without ``files`` (an
    older sonify) means "render again"."""
    names = [wav.name] + [n for n in side.get("outputs", {}).values()]
    side["files"] = {n: _file_record(written[n]) for n in names}


def _files_match(out: Path, files: dict[str, Any]) -> bool:
    """Every recorded file is there with its recorded length (checked first: cheap) and sha256."""
    for name, rec in files.items():
        path = out / name
        try:
            if not path.is_file() or path.stat().st_size != rec.get("bytes"):
                return False
            if sha256_file(path) != rec.get("sha256"):
                return False
        except (OSError, AttributeError):
            return False
    return True


def done_row(prep: Prepared, opts: Options) -> dict[str, Any] | None:
    """The manifest row of a trial already rendered with the same spec, its WAV and side files
    all present with the length and sha256 its sidecar records (:func:`seal`), else None."""
    if opts.force:
        return None
    wav = opts.out_dir / f"{prep.stem}.wav"
    side_path = sidecar_path(wav)
    if not (wav.is_file() and side_path.is_file()):
        return None
    try:
        side = json.loads(side_path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    if side.get("spec_sha256") != prep.spec_sha256:
        return None
    outputs = side.get("outputs", {})
    if opts.png and not outputs.get("png"):
        return None
    if any(not (opts.out_dir / name).is_file() for name in outputs.values()):
        return None
    files = side.get("files")
    if not isinstance(files, dict) or wav.name not in files or not set(outputs.values()) <= set(files):
        return None
    if not _files_match(opts.out_dir, files):
        return None
    return manifest_row(prep, wav, side)
