"""The facts a snapshot picture shows, as JSON-ready dicts: the same words drawn in the picture's
caption and written to the sidecar (``sidecar["pictures"]``), so a screen reader gets all that
the picture shows.

A snapshot's facts: the time it stands for (s from the render's start) and its frame's, the
voices sounding (pitch Hz and note, level dB re the engine's reference, direction deg with
negative = left), the belt motors' duties (0..1, shown as %: what the belt schedule, i.e. the
``--belt`` CSV, held at that time, and what the encoder asked for), the bleeps heard up to then
(rate in bleeps per second, pitch), the events played in the :data:`EVENT_WINDOW_S` before it, and
the grid's unknown cells.

Dependency direction: -> the contracts only (Cues, DepthGrid).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from sonify.cues import Cues
from sonify.grid import DepthGrid

#: Seconds before a snapshot whose events it lists (an earcon lasts well under this).
EVENT_WINDOW_S = 2.0
#: Voices listed one by one per snapshot in the sidecar (a tonal preset may sound hundreds: the
#: rest are counted, and drawn).
MAX_LISTED_VOICES = 48


def note_name(freq_hz: float) -> str:
    """'C4'-style name of the equal-tempered note nearest ``freq_hz`` (A4 = 440 Hz): a row's label."""
    n = round(12 * math.log2(max(freq_hz, 1e-3) / 440.0)) + 57
    return ["C", "C#", "D", "D#", "E", "F", "F#", "G", "G#", "A", "A#", "B"][n % 12] + str(n // 12)


def side(az_deg: float) -> str:
    """A direction in words: '20 deg left', 'ahead' (within 2 deg), '35 deg right'."""
    if abs(az_deg) < 2:
        return "ahead"
    return f"{abs(az_deg):.0f} deg {'left' if az_deg < 0 else 'right'}"


def motor_name(m: int, n: int, layout: str) -> str:
    """Motor ``m`` of ``n`` in words (docs/architecture.md numbering): a linear belt counts from
    the left, a ring clockwise from straight ahead."""
    if layout == "ring":
        return f"m{m} ({360.0 * m / n:.0f} deg clockwise)"
    where = "left" if m == 0 else "right" if m == n - 1 else f"{m + 1} of {n} from left"
    return f"m{m} ({where})"


def voice_facts(cues: Cues) -> list[dict]:
    """Every voice of the frame, loudest first."""
    bank = cues.bank
    out = []
    for i in np.argsort(-np.asarray(bank.gain, float), kind="stable"):
        f, g = float(bank.freq_hz[i]), float(bank.gain[i])
        out.append({"pitch_hz": round(f, 2), "note": note_name(f), "level_db": round(20 * math.log10(max(g, 1e-6)), 1),
                    "azimuth_deg": round(float(bank.azimuth_deg[i]), 1),
                    "elevation_deg": round(float(bank.elevation_deg[i]), 1)})
    return out


def motor_facts(cues: Cues, belt_duty: Sequence[float] | None, layout: str | None) -> list[dict]:
    """One entry per motor: ``duty`` (what the belt held, else the cue's), ``cue_duty`` (the
    encoder's request, None when the frame had no haptic part)."""
    hap = cues.haptic
    cue = list(hap.duty) if hap is not None else None
    n = len(belt_duty) if belt_duty is not None else (len(cue) if cue is not None else 0)
    lay = layout or (hap.layout if hap is not None else "linear")
    out = []
    for m in range(n):
        d = float(belt_duty[m]) if belt_duty is not None else float(cue[m])
        out.append({"motor": m, "name": motor_name(m, n, lay), "duty": round(d, 4),
                    "cue_duty": None if cue is None or m >= len(cue) else round(float(cue[m]), 4)})
    return out


def snapshot_facts(grid: DepthGrid, cues: Cues, info: dict | None = None, events: Sequence[dict] = (),
                   belt_duty: Sequence[float] | None = None, layout: str | None = None) -> dict[str, Any]:
    """The facts of one snapshot. ``info``: its entry of ``Rendered.snapshot_info`` (times and
    bleeps; without it the frame's own time and no bleeps); ``events``: the render's events
    (sidecar entries, ``t`` in s from the start); ``belt_duty``: the belt schedule's duties then."""
    info = info or {"t_s": round(cues.t, 6), "frame_t_s": round(cues.t, 6), "bleeps": []}
    t = info["t_s"]
    voices = voice_facts(cues)
    facts = {"t_s": t, "frame_t_s": info["frame_t_s"], "voices_count": len(voices),
             "voices": voices[:MAX_LISTED_VOICES], "motors": motor_facts(cues, belt_duty, layout),
             "bleeps": [dict(b, note=note_name(b["pitch_hz"])) for b in info["bleeps"]],
             "events": [{"t_s": e["t"], "name": e["name"]} for e in events
                        if t - EVENT_WINDOW_S - 1e-9 <= e["t"] <= t + 1e-9],
             "unknown_cells": int(np.count_nonzero(grid.unknown))}
    facts["caption"] = caption_lines(facts)
    return facts


def caption_lines(f: dict) -> list[str]:
    """The lines drawn above a snapshot (and kept in the sidecar as its ``caption``)."""
    lines = [f"t = {f['t_s']:.2f} s (frame at {f['frame_t_s']:.2f} s)   voices: {f['voices_count']}   "
             f"unknown cells: {f['unknown_cells']}"]
    if f["voices"]:
        v = f["voices"][0]
        lines.append(f"loudest voice: {v['note']} ({v['pitch_hz']:.0f} Hz) {v['level_db']:.0f} dB {side(v['azimuth_deg'])}")
    if f["motors"]:
        lines.append("belt duty: " + ", ".join(f"{m['name']} {100 * m['duty']:.0f}%" for m in f["motors"]))
    if f["bleeps"]:
        lines.append("bleeps: " + ", ".join(
            f"{b['voice']} {b['rate_hz']:.1f} per s at {b['note']} ({b['pitch_hz']:.0f} Hz) {side(b['azimuth_deg'])}"
            for b in f["bleeps"]))
    else:
        lines.append("bleeps: none")
    if f["events"]:
        lines.append(f"events in the last {EVENT_WINDOW_S:g} s: "
                     + ", ".join(f"{e['name']} at {e['t_s']:.2f} s" for e in f["events"]))
    else:
        lines.append(f"events in the last {EVENT_WINDOW_S:g} s: none")
    return lines
