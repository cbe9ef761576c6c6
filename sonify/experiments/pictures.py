"""Pictures of a trial: its depth grid and cue map (sonify.render.picture) with the loudest voices as text.

A PNG per trial (``--png``) and one contact sheet per batch (``--sheet``). The text band says in
words what the panels show (pitch, side, level), so nothing depends on reading colour.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from sonify.errors import ParameterError
from sonify.experiments.prepare import Prepared
from sonify.experiments.scenes import timeline_for


def voice_lines(prep: Prepared, cues, limit: int = 10) -> list[str]:
    """The cue map as text: the belt's duties and the events, then for the ``limit`` loudest
    voices their cell, note name and frequency (Hz), azimuth (deg, as played: the cues are the
    placed ones, :func:`middle_snapshot`) with the pan law's left and right gain magnitudes, and its level per ear as in the sidecar's vocabulary: the peak, in dBFS, of that
    voice's sine in the left and right channel (reference level + the voice's gain + the pan
    gain), before the onset ramp."""
    from sonify.audio.pan import pan_gains
    from sonify.render.picture import note_name

    bank = cues.bank
    head = []
    if cues.haptic is not None:
        head.append(f"belt ({cues.haptic.layout}): " + ", ".join(
            f"motor {m} {100 * d:.0f} %" for m, d in enumerate(cues.haptic.duty)))
    if cues.events:
        head.append("events: " + ", ".join(e.name for e in cues.events))
    if not len(bank):
        return head + ["no voices"]
    order = np.argsort(-bank.gain, kind="stable")[:limit]
    gl, gr = pan_gains(prep.resolved.audio, bank.azimuth_deg[order], bank.freq_hz[order])
    lines = []
    for j, i in enumerate(order):
        key = bank.keys[i]
        where = f"cell {key[1]},{key[2]}" if isinstance(key, tuple) and len(key) == 3 else str(key)
        lv = 20 * math.log10(max(bank.gain[i], 1e-9)) + prep.reference_dbfs
        el, er = (lv + 20 * math.log10(max(abs(g[j]), 1e-9)) for g in (gl, gr))
        lines.append(f"{where}: {note_name(bank.freq_hz[i])} {bank.freq_hz[i]:.1f} Hz, "
                     f"azimuth {bank.azimuth_deg[i]:+.1f} deg (L {abs(gl[j]):.2f} R {abs(gr[j]):.2f}), "
                     f"peak L {el:.1f} R {er:.1f} dBFS")
    if len(bank) > limit:
        lines.append(f"... and {len(bank) - limit} more voices")
    return head + lines


def _text_band(lines: Sequence[str], width: int):
    import cv2

    band = np.full((16 * len(lines) + 8, width, 3), 255, np.uint8)
    for i, line in enumerate(lines):
        cv2.putText(band, line, (4, 16 * i + 16), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    return band


def trial_image(prep: Prepared, snapshots: list, title: str | None = None):
    """The trial's picture (uint8 BGR): the snapshots' grid and cue panels over the text band of
    the last snapshot's voices; rows are labelled with the encoder's row pitches, if it has any."""
    from sonify.render.picture import draw_snapshots

    grid, cues = snapshots[-1]
    img = draw_snapshots(snapshots, prep.resolved.encoder.row_frequencies_hz(grid.rows),
                         title=title or f"trial {prep.trial.trial_id} - preset {prep.resolved.preset.name}")
    band = _text_band(voice_lines(prep, cues), img.shape[1])
    return np.concatenate([img, band], axis=0)


def write_trial_png(prep: Prepared, snapshots: list, path: Path) -> None:
    """``path`` (PNG) from the snapshots kept while rendering, or the middle one when none were."""
    from sonify.render.picture import write_png

    if not snapshots:
        snapshots = middle_snapshot(prep)
    write_png(path, trial_image(prep, snapshots))


def middle_snapshot(prep: Prepared) -> list:
    """(grid, cues) at the middle of the trial as it plays, without rendering audio: an object's
    voices at the azimuth the stimulus is placed at (sonify.experiments.placement), not at its
    cell's centre, so a caption gives the sound's actual azimuth, pan gains and levels."""
    from sonify import guard
    from sonify.experiments.placement import place

    tl = timeline_for(prep)
    resolved, _ = place(prep, tl)
    mid = tl.t0 + tl.duration_s / 2
    last, state = None, resolved.new_encoder_state()
    for raw in tl.grids():  # resolved.encode: the placed encoder (modifiers, then the shifted voices)
        grid, c = resolved.modify(raw), resolved.encode(raw, state, guard.offline_budget_s())
        last = (grid, c)
        if grid.t >= mid - 1e-9:
            break
    return [last] if last else []


SHEET_PAGE = 25  # trials per contact-sheet page: a 4-column page stays a few thousand pixels tall


def sheet_pages(path: Path, n_trials: int, per_page: int = SHEET_PAGE) -> list[Path]:
    """The files of a contact sheet of ``n_trials``: ``path`` itself when one page holds them all,
    else ``STEM-p01.png``, ``STEM-p02.png``, ... next to it (``per_page`` trials each)."""
    pages = max(1, -(-n_trials // per_page))
    if pages == 1:
        return [path]
    width = max(2, len(str(pages)))
    return [path.with_name(f"{path.stem}-p{k:0{width}d}{path.suffix}") for k in range(1, pages + 1)]


def all_sheet_pages(path: Path, n_trials: int, per_page: int = SHEET_PAGE) -> list[Path]:
    """Every file a contact sheet of up to ``n_trials`` may be written to (trials that fail make
    it shorter): ``path`` itself and the pages of each possible page count, for declaring them
    before the batch starts (a page must not replace an input)."""
    most = max(1, -(-n_trials // per_page))
    found = {path: None}
    for pages in sorted({min(most, 10 ** w - 1) for w in range(2, len(str(most)) + 1)} | {most}):
        for p in sheet_pages(path, pages * per_page, per_page):
            found[p] = None
    return list(found)


def write_sheet(preps: Sequence[Prepared], path: Path, title: str, columns: int = 4,
                per_page: int = SHEET_PAGE) -> list[Path]:
    """The contact sheet: a tile per trial (its grid and cue map at the middle, the loudest voices
    as text), ``columns`` tiles a row, in table order, at most ``per_page`` trials a page
    (:func:`sheet_pages` names the pages). Returns the pages written."""
    pages = sheet_pages(path, len(preps), per_page)
    if len(pages) == 1:
        _write_sheet_page(preps, path, title, columns)
        return pages
    for k, page in enumerate(pages):
        chunk = preps[k * per_page:(k + 1) * per_page]
        _write_sheet_page(chunk, page, f"{title} - page {k + 1} of {len(pages)}", columns)
    return pages


def _write_sheet_page(preps: Sequence[Prepared], path: Path, title: str, columns: int) -> None:
    import cv2

    from sonify.render.picture import write_png

    tiles = []
    for p in preps:
        snaps = middle_snapshot(p)
        if not snaps:
            continue
        img = trial_image(p, snaps, title=f"{p.trial.trial_id} (row {p.trial.row})")
        scale = 480 / img.shape[1]
        tiles.append(cv2.resize(img, (480, max(1, int(round(img.shape[0] * scale)))), interpolation=cv2.INTER_AREA))
    if not tiles:
        raise ParameterError(f"{path}: no trials to draw")
    h = max(t.shape[0] for t in tiles)
    tiles = [np.pad(t, ((0, h - t.shape[0] + 6), (3, 3), (0, 0)), constant_values=255) for t in tiles]
    blank = np.full_like(tiles[0], 255)
    while len(tiles) % columns:
        tiles.append(blank)
    rows = [np.concatenate(tiles[i:i + columns], axis=1) for i in range(0, len(tiles), columns)]
    sheet = np.concatenate(rows, axis=0)
    head = _text_band([title], sheet.shape[1])
    write_png(path, np.concatenate([head, sheet], axis=0))
