"""Object stimuli played at the requested azimuth, not at the grid cell's centre.

A grid encoder sounds a cell at the cell's centre azimuth, so a requested 0 deg on a 16-column
grid would play at column 8's +2.07 deg. For an object trial, :func:`place` measures where the
first frame's voices sit (their power-weighted mean azimuth, gain² weights: the cell centre for
the one-cell plate of an object without ``size_m``) and shifts every voice's azimuth by the
difference, so the stimulus plays at exactly the requested azimuth under every pan law (a moving
object keeps that offset). The encoder's other cues stay the grid's: the pitch of the tonal
encoders is per row, so the elevation a stimulus encodes is its row's centre; that one is reported
as ``placed_elevation_deg`` (and a batch warns once per moved factor level, batch.py).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from sonify.cues import Cues, VoiceArrays, VoiceLayout

PLACE_TOL_DEG = 0.01  # a placement this close to the request counts as exact (deg)


def _weighted(values: np.ndarray, gain: np.ndarray) -> float:
    w = np.square(gain)
    return float(np.sum(w * values) / np.sum(w))


class _Shifted:
    """``resolved.encode`` with every voice's azimuth moved by ``shift_deg`` (layouts shifted once each)."""

    def __init__(self, encode, shift_deg: float) -> None:
        self._encode, self.shift = encode, float(shift_deg)
        self._layouts: dict[int, tuple[VoiceLayout, VoiceLayout]] = {}

    def _layout(self, layout: VoiceLayout) -> VoiceLayout:
        hit = self._layouts.get(id(layout))
        if hit is None or hit[0] is not layout:
            moved = VoiceLayout(layout.keys, layout.freq_hz, np.clip(layout.azimuth_deg + self.shift, -180, 180),
                                layout.elevation_deg, layout.timbre)
            hit = self._layouts[id(layout)] = (layout, moved)
        return hit[1]

    def __call__(self, grid, state, budget_s=None) -> Cues:
        return self.moved(self._encode(grid, state, budget_s))

    def many(self, encode_many):
        """``resolved.encode_many`` (a chunk of frames, the same cues as ``encode``) shifted alike."""
        return lambda grids, state, budget_s=None: [self.moved(c) for c in encode_many(grids, state, budget_s)]

    def moved(self, cues: Cues) -> Cues:
        bank = cues.bank
        if not len(bank):
            return cues
        if bank.layout is not None:
            moved = VoiceArrays.from_layout(self._layout(bank.layout), bank.index, bank.gain)
        else:
            moved = VoiceArrays(bank.keys, bank.freq_hz, bank.gain, np.clip(bank.azimuth_deg + self.shift, -180, 180),
                                bank.elevation_deg, bank.timbre)
        return Cues(cues.t, moved, cues.haptic, cues.events)


def first_cues(resolved, timeline) -> Cues | None:
    """The cues of the timeline's first frame, encoded with a fresh encoder state (None without
    frames): what placement, the onset delays, the methods' tones and the engine's pre-roll each
    read of a stimulus. Encoding is deterministic, so it is done once per (timeline, preset) and
    kept on the timeline (the callers only read the cues; the state is thrown away)."""
    memo = timeline.__dict__.setdefault("_first_cues", [])
    for grids, r, cues in memo:
        if r is resolved and grids is timeline.grids:
            return cues
    grid = next(iter(timeline.grids()), None)
    cues = None if grid is None else resolved.encode(grid, resolved.new_encoder_state())
    memo.append((timeline.grids, resolved, cues))
    return cues


def place(prep, timeline) -> tuple[Any, dict[str, float | None]]:
    """(the resolved preset to render with, {"placed_azimuth_deg", "placed_elevation_deg"}).

    Object trials get the azimuth shift described above; other trials are rendered as they are and
    report no placement (None)."""
    r, t = prep.resolved, prep.trial
    none = {"placed_azimuth_deg": None, "placed_elevation_deg": None}
    if t.kind != "object":
        return r, none
    first = first_cues(r, timeline)
    if first is None:
        return r, none
    bank = first.bank
    if not len(bank) or not np.any(bank.gain > 0):
        return r, none
    az = _weighted(bank.azimuth_deg, bank.gain)
    el = _weighted(bank.elevation_deg, bank.gain)
    shift = float(t.azimuth_deg) - az
    placed = {"placed_azimuth_deg": round(az + shift, 4), "placed_elevation_deg": round(el, 4)}
    if abs(shift) < 1e-9:
        return r, placed
    moved = copy.copy(r)
    moved.encode = _Shifted(r.encode, shift)
    moved.encode_many = moved.encode.many(r.encode_many)
    return moved, placed


def moved_levels(rows: list[dict[str, Any]]) -> list[str]:
    """One warning line per factor level (a requested azimuth or elevation value) that some
    stimulus plays elsewhere than requested, with where it plays."""
    seen: dict[tuple[str, float], set] = {}
    for row in rows:
        for factor in ("azimuth_deg", "elevation_deg"):
            want, got = row.get(factor), row.get(f"placed_{factor}")
            if want is None or got is None or want == "" or got == "":
                continue
            if abs(float(got) - float(want)) > PLACE_TOL_DEG:
                seen.setdefault((factor, float(want)), set()).add(round(float(got), 2))
    lines = []
    for (factor, want), got in sorted(seen.items()):
        why = " (the grid row's centre: the encoder's pitch is per row)" if factor == "elevation_deg" else ""
        lines.append(f"warning: {factor} = {want:g} is played at {', '.join(f'{g:g}' for g in sorted(got))} deg"
                     f"{why}; the manifest's placed_{factor} says so")
    return lines
