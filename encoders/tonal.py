"""The Visual System tonal encoder: every near cell sounds at once (no scan).

After the Visual System (docs/architecture.md, Reference behaviours): column -> stereo position (the
cell's azimuth), row -> pitch on a ladder of scale degrees across octaves (default Do, Mi, Sol over
octaves 2..6, C2 = 65.4 Hz ... G6 = 1568 Hz, top row highest, A4 = 440 Hz equal temperament),
nearness -> loudness (louder = nearer).

Level law (dB re the engine's reference level): ``level_near_db`` at ``min_distance_m`` (and
nearer), falling linearly in dB to ``level_far_db`` at ``max_distance_m``; silent beyond.

Loudness per object (``loudness = "object"``, the default): the law is the level of an *object*,
not of a cell. The grid's cells are grouped into objects (:mod:`sonify.objects`: connected cells
at similar distance, tolerances ``object_rel_tol`` and ``object_abs_tol_m``); within an object
each cell keeps its own law level relative to the others (its near parts louder), and the object
as a whole is scaled so that its summed power equals one voice at the law's level for the
object's *nearest* distance. So a 40-cell wall and a one-cell pole at the same distance are
equally loud, a person approaching rises by the law whatever the cells it covers, and a busy view
adds up to a few voices' worth rather than hundreds (the limiter stays the exception). The power
counts the cells that share a pitch (one row, or rows mapped to the same pitch) as adding in
amplitude, since the engine sounds them as one oscillator, and the pitches as adding in power.
``loudness = "cell"`` is the plain per-cell law (every cell at its own level: bigger = louder).
A voice cap (``max_voices``) chooses by object, not by loudness (:func:`cap_by_object`): objects
nearest first, every chosen one sounds, sharing the cap by size.
The amplitude is then weighted by the cell's confidence.

Unknown is never silence where it blocks the way (silence means "clear" to a walker). On grids
with ground evidence and a pose, the walkable-space model (:mod:`sonify.walkable`) says what an
unknown cell means: sky, out of view or nothing in the body's height band [``unknown_min_height_m``,
``unknown_head_height_m``] stay silent; an unknown where the ground is seen clear only up to G (a
blank wall, a fence whose stripes cannot be matched) sounds at G, and one without any evidence
at the nearest depth something could stand there unseen. Such a cell sounds like an obstacle at
that depth (its row's pitch, its column's direction, the level law, per object) but with the
*unknown timbre*: its pitch and a second tone a quarter tone above (×2^(1/24), never a pitch of
any 12-tone ladder), at equal level, beating at about 3 % of the pitch (6 Hz at 200 Hz) - a rough
sound no measured surface makes. Cells a modifier hid stay silent (the modifier chose that).
``unknown_sounds = false`` turns it off. On grids without evidence unknown cells stay silent but
counted: when the unknown fraction reaches ``no_depth_fraction`` a ``no_depth`` event is raised
(on entering that condition and every ``no_depth_repeat_s`` while it lasts), so an all-unknown
view is never silence alone. Cells the front end flags as a hole (``masks["hole"]``: ground expected but far
deeper) sound like obstacles at the hole's distance and also raise a ``hole`` event (a falling
earcon, placed at the hole's azimuth).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from sonify.encoders._unknown import UNKNOWN_RATIO, UNKNOWN_SPLIT, unknown_depths, unknown_grid  # noqa: F401
from sonify.encoders._haptic import entering_alert
from sonify.encoders._tonal_many import cap_many, object_gains_many
from sonify.encoders._voices import per_object_gains
from sonify.encoders.base import Encoder
from sonify.cues import Cues, Event, VoiceArrays, VoiceLayout
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.objects import ObjectParams, label_objects
from sonify.objects_many import geometry, label_objects_many
from sonify.params import param

NAMED_SCALES = {
    "do-mi-sol": (0, 4, 7),
    "major": (0, 2, 4, 5, 7, 9, 11),
    "pentatonic": (0, 2, 4, 7, 9),
    "chromatic": tuple(range(12)),
}
#: The seed's list of output frequencies (Hz): A4 up to G5, one octave of a natural scale.
SEED_FREQUENCIES_HZ = (440.0, 494.0, 523.0, 587.0, 659.0, 698.0, 784.0)
_JUST_RATIOS = {0: 1.0, 2: 9 / 8, 4: 5 / 4, 5: 4 / 3, 7: 3 / 2, 9: 5 / 3, 11: 15 / 8}



def check_ladder_and_law(p) -> None:
    """The checks every encoder with a pitch ladder and a distance -> level law shares: the octave
    range, the distance range (m) and the level range (dB) must each run the right way round."""
    if p.octave_high < p.octave_low:
        raise ParameterError(f"octave_high = {p.octave_high} is not allowed: must be >= octave_low = {p.octave_low}")
    if p.max_distance_m <= p.min_distance_m:
        raise ParameterError(f"max_distance_m = {p.max_distance_m} is not allowed: must be > min_distance_m = {p.min_distance_m}")
    if p.level_far_db > p.level_near_db:
        raise ParameterError(f"level_far_db = {p.level_far_db} is not allowed: must be <= level_near_db = {p.level_near_db}")

@dataclass(frozen=True)
class TonalParams:
    scale: str = param("do-mi-sol", choices=tuple(NAMED_SCALES) + ("seed-list", "custom"),
                       doc="scale degrees per octave; seed-list = the seed's 440..784 Hz; custom = frequencies_hz")
    octave_low: int = param(2, min=1, max=9, doc="lowest octave (scientific pitch notation, C4 = middle C; C0 is below 20 Hz)")
    octave_high: int = param(6, min=0, max=9, doc="highest octave")
    a4_hz: float = param(440.0, min=400.0, max=480.0, doc="tuning reference")
    tuning: str = param("equal", choices=("equal", "just"), doc="equal temperament or just ratios on C")
    frequencies_hz: tuple[float, ...] = param((), min=20, max=20000, doc="the ladder, low to high (scale = custom)")
    min_distance_m: float = param(0.3, gt=0, max=100, doc="nearest distance: level_near_db here and nearer")
    max_distance_m: float = param(5.0, gt=0, max=100, doc="farthest distance that sounds")
    level_near_db: float = param(0.0, min=-60, max=0, doc="level at min_distance_m, dB re reference")
    level_far_db: float = param(-30.0, min=-90, max=0, doc="level at max_distance_m, dB re reference")
    confidence_weight: bool = param(True, doc="scale each cell's amplitude by its confidence")
    loudness: str = param("object", choices=("object", "cell"),
                          doc="object = each object's summed power follows the law for its nearest distance; cell = per cell")
    object_rel_tol: float = param(0.25, min=0, max=2, doc="neighbouring cells whose distances differ by at most this fraction (plus object_abs_tol_m) are one object")
    object_abs_tol_m: float = param(0.15, min=0, max=5, doc="absolute part of that distance tolerance, m")
    object_ground_gap_m: float = param(0.6, min=0.1, max=5, doc="neighbouring cells whose ground points are farther apart than this are separate objects (unless one straight surface runs on), m: about a body width")
    max_voices: int = param(0, min=0, max=10000,
                            doc="at most this many voices, chosen by object, nearest first (0 = all)")
    timbre: str = param("sine", choices=("sine", "harmonic", "square", "triangle"), doc="the voices' waveform")
    no_depth_fraction: float = param(1.0, gt=0, max=1, doc="unknown fraction that raises a no_depth event")
    no_depth_repeat_s: float = param(2.0, gt=0, max=60, doc="repeat the no_depth event while it lasts")
    hole_alert: bool = param(True, doc="a 'hole' event when the grid flags a negative obstacle (kerb down, pit)")
    hole_repeat_s: float = param(2.0, gt=0, max=60, doc="repeat the hole event while it lasts")
    unknown_sounds: bool = param(True, doc="unknown that blocks the way sounds, with the unknown timbre")
    unknown_min_height_m: float = param(0.15, min=0, max=3,
                                        doc="an unknown sounds only where something this high (m) could stand unseen")
    unknown_head_height_m: float = param(2.0, gt=0, max=5, doc="... and no higher than this, m")

    def validate(self) -> None:
        check_ladder_and_law(self)
        if self.unknown_head_height_m <= self.unknown_min_height_m:
            raise ParameterError(f"unknown_head_height_m = {self.unknown_head_height_m} is not allowed: must be > "
                                 f"unknown_min_height_m = {self.unknown_min_height_m}")
        if self.scale == "custom" and len(self.frequencies_hz) < 1:
            raise ParameterError("scale = 'custom' needs frequencies_hz = [..] (low to high)")
        if self.frequencies_hz and list(self.frequencies_hz) != sorted(set(self.frequencies_hz)):
            raise ParameterError(f"frequencies_hz = {list(self.frequencies_hz)} is not allowed: must increase strictly")


def pitch_ladder(p: TonalParams) -> np.ndarray:
    """The pitches rows map onto, low to high, in Hz."""
    if p.scale == "custom":
        return np.array(p.frequencies_hz, dtype=np.float64)
    if p.scale == "seed-list":
        return np.array(SEED_FREQUENCIES_HZ, dtype=np.float64)
    degrees = NAMED_SCALES[p.scale]
    out = []
    for octave in range(p.octave_low, p.octave_high + 1):
        c = p.a4_hz * 2.0 ** ((12 * (octave - 4) - 9) / 12.0)  # C of that octave
        for deg in degrees:
            if p.tuning == "just" and deg in _JUST_RATIOS:
                out.append(c * _JUST_RATIOS[deg])
            else:
                out.append(c * 2.0 ** (deg / 12.0))
    return np.array(out, dtype=np.float64)


def row_frequencies(p: TonalParams, rows: int) -> np.ndarray:
    """Frequency for each grid row (row 0 = top = highest); other row counts map proportionally."""
    ladder = pitch_ladder(p)
    n = len(ladder)
    if rows == 1:
        idx = np.array([n // 2])
    else:
        idx = np.rint((rows - 1 - np.arange(rows)) * (n - 1) / (rows - 1)).astype(int)
    return ladder[idx]


def level_db(p: TonalParams, distance_m: np.ndarray) -> np.ndarray:
    """Level in dB re reference for each distance; -inf where silent (beyond max, free, unknown)."""
    d = np.asarray(distance_m, dtype=np.float64)
    frac = (np.clip(d, p.min_distance_m, p.max_distance_m) - p.min_distance_m) / (p.max_distance_m - p.min_distance_m)
    lv = p.level_near_db + frac * (p.level_far_db - p.level_near_db)
    with np.errstate(invalid="ignore"):
        sounding = np.isfinite(d) & (d <= p.max_distance_m)
    return np.where(sounding, lv, -np.inf)


class TonalEncoder(Encoder):
    name = "tonal"
    description = "Visual System: all near cells at once; column -> stereo, row -> Do-Mi-Sol pitch, nearness -> loudness"
    Params = TonalParams

    def __init__(self, params: TonalParams | None = None) -> None:
        super().__init__(params)
        self._layout: tuple | None = None
        p = self.params
        self._objects = ObjectParams(rel_tol=p.object_rel_tol, abs_tol_m=p.object_abs_tol_m, ground_gap_m=p.object_ground_gap_m)
        self._walk_cache: dict = {}

    def _cells(self, grid: DepthGrid) -> VoiceLayout:
        """Three possible voices per cell, cached per geometry: the cell as measured (frequency by
        row, direction by cell), then the two tones of the unknown timbre (the row's pitch and a
        quarter tone above); flat index i, N + i and 2N + i for cell i of N."""
        geometry = (grid.shape, grid.hfov_deg, grid.vfov_deg)
        if self._layout is None or self._layout[0] != geometry:
            rows, cols = grid.shape
            f = np.repeat(row_frequencies(self.params, rows), cols)
            az, el = np.tile(grid.azimuths_deg(), rows), np.repeat(grid.elevations_deg(), cols)
            keys = [(kind, r, c) for kind in ("cell", "unknown", "unknown+") for r in range(rows) for c in range(cols)]
            freq = np.concatenate([f, f, f * UNKNOWN_RATIO])
            layout = VoiceLayout(keys, freq, np.tile(az, 3), np.tile(el, 3), self.params.timbre)
            _, pitch = np.unique(freq, return_inverse=True)
            self._layout = (geometry, layout, pitch.astype(np.int64), int(pitch.max()) + 1)
        return self._layout[1]

    def _per_object(self, distance: np.ndarray, labels: np.ndarray, n: int, amp: np.ndarray,
                    on: np.ndarray, law: np.ndarray) -> np.ndarray:
        """Gains of the sounding voices ``on`` (flat layout indices, amplitudes ``amp[on]``, law
        amplitudes before the unknown split ``law[on]``) scaled so that each object (``labels``/``n``
        over the grid's cells, at ``distance``) sums to one voice at the law's level for its nearest
        distance (:func:`per_object_gains`)."""
        cells = on % labels.size
        return per_object_gains(labels.reshape(-1)[cells], self._layout[2][on], self._layout[3], amp[on],
                                distance[cells], n, law_amp=law[on])

    def unknown_depths(self, grid: DepthGrid, state: dict | None = None) -> np.ndarray:
        """Per cell (flat): the depth (m) at which an unknown cell sounds, NaN where it does not
        (:func:`sonify.encoders._unknown.unknown_depths`)."""
        p = self.params
        if not p.unknown_sounds:
            return np.full(grid.distance.size, np.nan)
        return unknown_depths(grid, p.unknown_min_height_m, p.unknown_head_height_m, self._walk_cache, state)

    def _labels(self, grid: DepthGrid, du: np.ndarray) -> tuple[np.ndarray, int]:
        """Object labels of the grid's cells: measured objects as :func:`label_objects` finds
        them, and the sounding unknown cells as objects of their own (never joined to a surface)."""
        labels, n = label_objects(grid, self._objects)
        if np.isnan(du).all():
            return labels, n
        ulab, un = label_objects(unknown_grid(grid, du), self._objects)
        out = labels.reshape(-1).copy()
        cells = np.flatnonzero(~np.isnan(du))
        out[cells] = n + ulab.reshape(-1)[cells]
        return out.reshape(grid.shape), n + un

    def row_frequencies_hz(self, rows: int) -> list[float]:
        return [float(f) for f in row_frequencies(self.params, rows)]

    def encode(self, grid: DepthGrid, state: dict) -> Cues:
        p = self.params
        layout = self._cells(grid)
        n = grid.distance.size
        d = grid.distance.reshape(-1).astype(np.float64)
        du = self.unknown_depths(grid, state)
        depth = np.where(np.isnan(du), d, du)                         # each cell's sounding depth
        law = 10.0 ** (level_db(p, np.concatenate([d, du])) / 20.0)   # the law, once per frame
        law = np.concatenate([law, law[n:]])                            # cell, unknown, unknown+
        amp = law.copy()
        amp[n:] *= UNKNOWN_SPLIT                                        # the pair's power is one voice's
        on = np.flatnonzero(amp > 0)
        capped = bool(p.max_voices and on.size > p.max_voices)
        if (p.loudness == "object" or capped) and on.size:
            labels, nobj = self._labels(grid, du)
        if capped:
            keep = cap_by_object(on, amp, depth, labels.reshape(-1), p.max_voices)
            on = on[keep]
        gain = self._per_object(depth, labels, nobj, amp, on, law) if p.loudness == "object" and on.size else amp[on]
        if p.confidence_weight:  # (an unknown cell has no measurement to weigh)
            gain = gain * np.where(on < n, grid.confidence.reshape(-1)[on % n], 1.0)
        keep = gain > 0
        on, gain = on[keep], gain[keep]
        events = self._events(grid, state, int(np.count_nonzero(grid.unknown)))
        return Cues(grid.t, VoiceArrays.from_layout(layout, on, gain), None, events)

    def _events(self, grid: DepthGrid, state: dict, unknown_cells: int) -> list:
        """The frame's events (no_depth, hole), its alerts' state updated; ``unknown_cells``: how
        many of its cells are unknown."""
        p = self.params
        events: list = []
        unknown = unknown_cells / grid.distance.size                    # (= np.mean of the mask, exactly)
        if "no_depth" not in state:  # the alerts are made once per stream, not built every frame
            state["no_depth"] = entering_alert("no_depth", p.no_depth_repeat_s)
        if "hole" not in state:
            state["hole"] = entering_alert("hole", p.hole_repeat_s)
        state["no_depth"].update(unknown >= p.no_depth_fraction, grid.t, {"unknown_fraction": round(unknown, 3)},
                                 events)
        state["unknown_cells"] = unknown_cells
        hole = grid.masks.get("hole")
        alert = state["hole"]
        if p.hole_alert and hole is not None and hole.any():
            r, c = np.nonzero(hole)
            near = float(np.nanmin(grid.distance[hole])) if np.isfinite(grid.distance[hole]).any() else None
            alert.update(True, grid.t, {"cells": int(hole.sum()), "distance_m": near,
                                        "azimuth_deg": round(float(np.mean(grid.azimuths_deg()[c])), 1)}, events)
        else:
            alert.update(False, grid.t, {}, events)
        return events

    def encode_many(self, grids: Sequence[DepthGrid], state: dict) -> list[Cues]:
        """:meth:`encode` of each grid in turn, ``state`` carried as frame by frame, and the same
        Cues bit for bit (docs/encoders.md, ``encode_many``): the level law, the segmentation
        (:func:`sonify.objects_many.label_objects_many`), the voice cap and the loudness per object
        run once over each run of frames of one geometry; what keeps memory (the unknown's
        confirmation over frames, the alerts) runs frame by frame, in order."""
        grids = list(grids)
        out: list[Cues] = []
        i = 0
        while i < len(grids):
            key, j = geometry(grids[i]), i + 1
            while j < len(grids) and geometry(grids[j]) == key:
                j += 1
            out.extend(self._encode_run(grids[i:j], state))
            i = j
        return out

    def _encode_run(self, grids: list[DepthGrid], state: dict) -> list[Cues]:
        p = self.params
        layout = self._cells(grids[0])
        pitch, npitch = self._layout[2], self._layout[3]
        nf, n = len(grids), grids[0].distance.size
        d = np.stack([g.distance.reshape(-1) for g in grids]).astype(np.float64)
        du = np.stack([self.unknown_depths(g, state) for g in grids])  # (its memory: frame by frame)
        depth = np.where(np.isnan(du), d, du)
        lv = level_db(p, np.concatenate([d, du], axis=1))
        sounding = lv > -np.inf                                        # (10 ** -inf is 0: skipped)
        law = np.zeros(lv.shape)
        law[sounding] = 10.0 ** (lv[sounding] / 20.0)
        law = np.concatenate([law, law[:, n:]], axis=1)
        amp = law.copy()
        amp[:, n:] *= UNKNOWN_SPLIT
        frame, on = np.nonzero(amp > 0)                                # frame by frame, ascending
        count = np.bincount(frame, minlength=nf)
        capped = (count > p.max_voices) if p.max_voices else np.zeros(nf, bool)
        cells = on % n
        if on.size and (p.loudness == "object" or capped.any()):
            labels, nobj = self._labels_many(grids, du)
            lab = labels[frame, cells]
        if capped.any():
            sel = capped[frame]
            keep = np.ones(on.size, bool)
            keep[sel] = cap_many(frame[sel], amp[frame[sel], on[sel]], depth[frame[sel], cells[sel]], lab[sel],
                                 p.max_voices, nf)
            frame, on, cells, lab = frame[keep], on[keep], cells[keep], lab[keep]
        a = amp[frame, on]
        if p.loudness == "object" and on.size:
            gain = object_gains_many(frame, lab, nobj, pitch[on], npitch, a, depth[frame, cells], law[frame, on])
        else:
            gain = a
        if p.confidence_weight:
            conf = np.stack([g.confidence.reshape(-1) for g in grids])
            gain = gain * np.where(on < n, conf[frame, cells], 1.0)
        keep = gain > 0
        frame, on, gain = frame[keep], on[keep], gain[keep]
        banks = VoiceArrays.many_from_layout(layout, np.searchsorted(frame, np.arange(nf + 1)), on, gain)
        unknown = np.count_nonzero(np.isnan(d), axis=1).tolist()
        return [Cues(g.t, bank, None, self._events(g, state, u)) for g, bank, u in zip(grids, banks, unknown)]

    def _labels_many(self, grids: list[DepthGrid], du: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_labels` of each grid (flat labels (frames, cells), object counts (frames,))."""
        labels, nobj = label_objects_many(grids, self._objects)
        labels = labels.reshape(len(grids), -1)
        for f in np.flatnonzero(~np.isnan(du).all(axis=1)):
            ulab, un = label_objects(unknown_grid(grids[f], du[f]), self._objects)
            cells = np.flatnonzero(~np.isnan(du[f]))
            labels[f, cells] = nobj[f] + ulab.reshape(-1)[cells]
            nobj[f] += un
        return labels, nobj


def cap_by_object(on: np.ndarray, amp: np.ndarray, depth: np.ndarray, labels: np.ndarray, cap: int) -> np.ndarray:
    """Which of the sounding voices ``on`` (flat layout indices; ``amp`` their law amplitudes) to
    keep under a cap of ``cap`` voices, chosen by object, not by loudness: objects nearest first
    (the larger first at the same distance) while each can have a voice; the cap is shared among
    the chosen objects in proportion to their voices (at least one each), and each keeps its
    nearest (loudest by the law) voices. So every chosen object sounds, and a cap never silences
    the larger of two objects at the same distance (per-object loudness would make the smaller
    one's voices louder, and a loudest-K cut kept only those). Returns indices into ``on``."""
    n = labels.size
    lab = labels[on % n]
    # the objects present, ascending, each voice's index among them and their voice counts (what
    # np.unique gives, from a count per label: labels are small non-negative integers)
    per_label = np.bincount(lab)
    objs = np.flatnonzero(per_label)
    inv = (np.cumsum(per_label > 0) - 1)[lab]
    size = per_label[objs]
    near = np.full(objs.size, np.inf)
    np.minimum.at(near, inv, depth[on % n])
    order = np.lexsort((-size, near))[:cap]
    chosen = np.zeros(objs.size, bool)
    chosen[order] = True
    quota = np.zeros(objs.size, np.int64)
    share = size[order] / size[order].sum() * cap
    quota[order] = np.maximum(1, np.floor(share)).astype(np.int64)
    spare = cap - int(quota.sum())
    for k in order[np.argsort(-(share - np.floor(share)), kind="stable")]:
        if spare <= 0:
            break
        if quota[k] < size[k]:
            quota[k] += 1
            spare -= 1
    quota = np.minimum(quota, size)
    rank = np.empty(on.size, np.int64)
    by = np.lexsort((-amp[on], inv))                       # per object, loudest (nearest) first
    starts = np.r_[0, np.cumsum(np.bincount(inv, minlength=objs.size))[:-1]]
    rank[by] = np.arange(on.size) - starts[inv[by]]
    return np.flatnonzero(chosen[inv] & (rank < quota[inv]))


def nearest_octave_name(freq_hz: float, a4_hz: float = 440.0) -> str:
    """'C4'-style name of the nearest equal-tempered note: for pictures and printouts."""
    n = round(12 * math.log2(freq_hz / a4_hz)) + 57
    return ["C", "C#", "D", "D#", "E", "F", "F#", "G", "G#", "A", "A#", "B"][n % 12] + str(n // 12)
