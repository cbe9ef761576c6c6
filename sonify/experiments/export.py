"""Conditions files for experiment builders: ``sonify trials export --psychopy``.

PsychoPy's ``importConditions`` refuses a header that is not a valid variable name, and trial
tables have dotted ones (``meta.rep``, ``set.audio.pan_law``). The export writes one row per trial
with every column of the table under a plain name — each character other than an ASCII letter,
digit or underscore becomes ``_`` (``meta.rep`` -> ``meta_rep``, ``set.audio.pan_law`` ->
``set_audio_pan_law``) — plus ``sound_file``: the trial's WAV, as a path relative to the
conditions file's folder with ``/`` separators (PsychoPy and jsPsych resolve it from the
experiment's folder, so keep the conditions file there). Names must then be unique and must not
start with a digit (:func:`plain_header`); the WAVs must exist (render the table first).
"""

from __future__ import annotations

import csv
import io
import os
import re
from pathlib import Path
from typing import Sequence

from sonify.csvcells import safe_row
from sonify.errors import InputError

SOUND_COLUMN = "sound_file"
_PLAIN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def plain_name(column: str) -> str:
    """``column`` with every character but ASCII letters, digits and ``_`` replaced by ``_``."""
    return re.sub(r"[^A-Za-z0-9_]", "_", column)


def plain_header(header: Sequence[str], name: str) -> list[str]:
    """The plain names of ``header`` (+ ``sound_file``), checked: valid and unique, else one line
    naming both columns."""
    out: dict[str, str] = {SOUND_COLUMN: "the WAV column"}
    for h in header:
        p = plain_name(h)
        if not _PLAIN.fullmatch(p):
            raise InputError(f"{name}: column {h!r} becomes {p!r}, which starts with a digit; rename it "
                             "(a conditions header is letters, digits and _, not starting with a digit)")
        if p in out:
            raise InputError(f"{name}: columns {h!r} and {out[p]!r} would both be {p!r} in the conditions file; "
                             "rename one")
        out[p] = repr(h)
    return [plain_name(h) for h in header] + [SOUND_COLUMN]


def conditions_csv(table: Path, rows: Sequence[dict[str, str]], header: Sequence[str], stimuli: Path,
                   out: Path) -> str:
    """The conditions file's text: ``rows`` of ``table`` (as read, in table order) under plain
    names, with each trial's ``stimuli/ID.wav`` relative to ``out``'s folder."""
    names = plain_header(header, str(table))
    base = out.resolve().parent
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(names)
    for i, r in enumerate(rows, start=1):
        wav = stimuli / f"{r['trial_id']}.wav"
        if not wav.is_file():
            raise InputError(f"{table} row {i} (trial {r['trial_id']}): {wav}: no such stimulus; render the table "
                             f"first (sonify stimuli {table} -o {stimuli})")
        rel = Path(os.path.relpath(wav.resolve(), base)).as_posix()
        cells = safe_row({**{plain_name(h): r[h] for h in header}, SOUND_COLUMN: rel})
        w.writerow([cells[n] for n in names])
    return buf.getvalue()
