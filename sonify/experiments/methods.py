"""What a methods section needs, per stimuli folder: ``methods.json`` and a short ``methods.md``.

Built at the end of every batch from the sidecars of the rows in the manifest (so trials left
unchanged by a re-run count too): the software and encoder versions, the sample rate and WAV
format, the headphone calibration and reference levels (dBFS and dB SPL), the ceiling, the onset
and offset ramps (shape, ms), the pan law with its interaural time difference (ITD) and level
difference (ILD) models, each encoder's distance law, and per stimulus where it plays and its
tones (frequency in Hz, level per ear in dBFS, ILD in dB) as the sidecar's ``tones`` records them.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

METHODS_JSON, METHODS_MD = "methods.json", "methods.md"

PAN_MODELS = {
    "equal_power": "constant-power amplitude panning (L = cos, R = sin of (x + 1) pi/4, x = azimuth / pan span); no ITD",
    "linear": "linear amplitude panning (L = (1 - x)/2, R = (1 + x)/2, x = azimuth / pan span); no ITD",
    "itd_ild": "binaural: ITD of a rigid sphere (Woodworth, head radius 8.75 cm, c = 343 m/s), applied to the fine "
               "structure and the onset; ILD of Brown & Duda's (1998) head-shadow model, 1/sqrt(2) per ear ahead",
    "itd_ild_phase": "binaural: Woodworth ITD as a phase of the fine structure only (no onset delay); ILD of "
                     "Brown & Duda's (1998) head-shadow model",
}


def tones(resolved, timeline, reference_dbfs: float, limit: int = 16) -> list[dict[str, Any]]:
    """The ``limit`` loudest voices of the stimulus's first frame as it plays (``resolved`` is the
    placed preset, sonify.experiments.placement): frequency (Hz), azimuth (deg, as played), peak
    level per ear (dBFS: reference + the voice's gain + the pan gain's magnitude, before the
    ramps) and ILD (dB, right minus left: positive = louder right)."""
    from sonify.audio.pan import pan_gains

    from sonify.experiments.placement import first_cues

    first = first_cues(resolved, timeline)
    if first is None:
        return []
    bank = first.bank
    if not len(bank):
        return []
    order = [i for i in np.argsort(-bank.gain, kind="stable")[:limit] if bank.gain[i] > 0]
    if not order:
        return []
    gl, gr = pan_gains(resolved.audio, bank.azimuth_deg[order], bank.freq_hz[order])
    out = []
    for j, i in enumerate(order):
        lv = 20 * math.log10(float(bank.gain[i])) + reference_dbfs
        left, right = (20 * math.log10(max(abs(complex(g[j])), 1e-12)) for g in (gl, gr))
        out.append({"freq_hz": round(float(bank.freq_hz[i]), 3), "azimuth_deg": round(float(bank.azimuth_deg[i]), 4),
                    "left_dbfs": round(lv + left, 2), "right_dbfs": round(lv + right, 2),
                    "ild_db": round(right - left, 2)})
    return out


def _unique(values) -> list:
    return sorted({v for v in values if v is not None}, key=str)


def methods(out: Path, rows: Sequence[dict[str, Any]], opts) -> dict[str, Any]:
    """The methods record of the folder ``out`` whose manifest rows are ``rows``."""
    import sonify

    sides = []
    for r in rows:
        try:
            sides.append(json.loads((out / f"{r['trial_id']}.json").read_text(encoding="utf-8")))
        except (OSError, ValueError):
            continue
    laws = _unique(s["preset"]["parameters"].get("audio", {}).get("pan_law") for s in sides)
    cal = opts.calibration
    return {
        "software": {"sonify": sonify.__version__,
                     "encoders": {s["encoder"]: f"{s['encoder_package']['name']} {s['encoder_package']['version']}"
                                  for s in sides}},
        "stimuli_count": len(sides),
        "sample_rate_hz": _unique(s["sample_rate"] for s in sides),
        "wav_subtype": opts.subtype,
        "calibration": None if cal is None else cal.as_json(),
        "reference_dbfs": _unique(s.get("reference_dbfs") for s in sides),
        "reference_spl": _unique(s.get("reference_spl") for s in sides),
        "reference": sides[0]["level_law"]["reference"] if sides else None,
        "ceiling_lafmax_db": opts.ceiling_spl if cal is not None else None,
        "level_definition": sides[0].get("level_definition") if sides else None,
        "ramp": {"shape": "raised cosine (0.5 - 0.5 cos(pi k / n)), onset and offset", "ms": _unique(s.get("ramp_ms") for s in sides)},
        "pan_laws": {law: PAN_MODELS.get(law, law) for law in laws},
        "distance_laws": _unique(s["level_law"].get("distance_law") for s in sides),
        "stimuli": [{"trial_id": s["trial"]["trial_id"], "file": f"{s['trial']['trial_id']}.wav",
                     "stimulus_sha256": s.get("stimulus_sha256"), "duration_s": s["duration_s"],
                     "azimuth_deg": s.get("placed_azimuth_deg"), "elevation_deg": s.get("placed_elevation_deg"),
                     "distance_m": (s.get("input") or {}).get("distance_m") if isinstance(s.get("input"), dict) else None,
                     "onset_delay_us": s.get("onset_delay_us"), "tones": s.get("tones")} for s in sides],
    }


def methods_text(m: dict[str, Any]) -> str:
    """``methods.md``: the record in sentences (a draft for a methods section)."""
    sw = ", ".join(f"{k} ({v})" for k, v in m["software"]["encoders"].items())
    lines = [f"# Stimuli: methods", "",
             f"{m['stimuli_count']} stimuli were rendered with sonify {m['software']['sonify']} (encoders: {sw}) "
             f"at {', '.join(map(str, m['sample_rate_hz']))} Hz as {m['wav_subtype']} WAV files.", ""]
    if m["calibration"]:
        c = m["calibration"]
        lines.append(f"Headphones: {c['headphone'] or 'unnamed'}, {c['db_spl_at_0dbfs']['left']:g} / "
                     f"{c['db_spl_at_0dbfs']['right']:g} dB SPL at 0 dBFS (left / right), the louder channel trimmed "
                     f"to the quieter. Reference levels: {', '.join(f'{v:g}' for v in m['reference_spl'])} dB SPL. "
                     f"Ceiling: LAFmax {m['ceiling_lafmax_db']:.2f} dB(A) per ear.")
    else:
        lines.append(f"Uncalibrated: reference levels {', '.join(f'{v:g}' for v in m['reference_dbfs'])} dBFS.")
    lines += ["", f"Reference: {m['reference']}.", "",
              f"Ramps: {m['ramp']['shape']}, {', '.join(f'{v:g}' for v in m['ramp']['ms'])} ms.", ""]
    lines += [f"Spatialisation ({law}): {text}." for law, text in m["pan_laws"].items()] + [""]
    lines += [f"Distance: {law}." for law in m["distance_laws"]] + [""]
    lines.append("| trial | azimuth (deg) | elevation (deg) | tones (Hz) | ILD (dB) |")
    lines.append("|---|---|---|---|---|")
    for s in m["stimuli"]:
        t = s["tones"] or []
        freqs = ", ".join(f"{x['freq_hz']:g}" for x in t) or "none"
        ilds = ", ".join(f"{x['ild_db']:+.2f}" for x in t) or "-"
        lines.append(f"| {s['trial_id']} | {_n(s['azimuth_deg'])} | {_n(s['elevation_deg'])} | {freqs} | {ilds} |")
    return "\n".join(lines) + "\n"


def _n(x) -> str:
    return "-" if x is None else f"{x:g}"


def write_methods(out: Path, rows: Sequence[dict[str, Any]], opts) -> None:
    """``out/methods.json`` and ``out/methods.md``, together (atomically); left as they are when
    already so (a re-run that renders nothing changes no file but the manifest)."""
    from sonify.files import atomic_paths

    m = methods(out, rows, opts)
    text_j, text_m = json.dumps(m, indent=2, allow_nan=False) + "\n", methods_text(m)
    try:
        if (out / METHODS_JSON).read_text(encoding="utf-8") == text_j and \
                (out / METHODS_MD).read_text(encoding="utf-8") == text_m:
            return
    except (OSError, UnicodeDecodeError):
        pass
    with atomic_paths(out / METHODS_JSON, out / METHODS_MD) as (tj, tm):
        tj.write_text(text_j, encoding="utf-8")
        tm.write_text(text_m, encoding="utf-8")
