"""scan: the view played column by column over a scan period (after The vOICe's left-to-right scan).

Each scan lasts ``period_s`` seconds (default 1 s) and begins with a click (a short ``click_hz``
tone from the side the scan starts on). Column c of C sounds during the c-th C-th of the scan
(``direction`` left-to-right, or right-to-left): time in the scan tells the direction. Within the
sounding column, rows -> the tonal encoder's pitch ladder (top row highest; the same ``scale``,
``octave_low``..``octave_high`` parameters and the same ladder function), nearness -> loudness by
the tonal level law (``level_near_db`` at ``min_distance_m`` falling linearly in dB to
``level_far_db`` at ``max_distance_m``; silent beyond), each cell placed at its own azimuth.

Loudness per object (``loudness = "object"``, the default): the cells of one object (connected
cells at similar distance, :mod:`sonify.objects`) within the sounding column are scaled together
so that their summed power is one voice at the law's level for their nearest distance, so a tall
wall's column is as loud as a pole's at the same distance; ``"cell"``: every cell at its own level.

Timing: cues are set once per frame, so a column is heard from the first frame that starts inside
its slot; a column whose whole slot falls between two frames (frames longer than a slot) sounds in
the frame before it, so no column is skipped. The scan's times are measured from the stream's
first frame (``grid.t``), so each stream (and each visit through the remote) starts a fresh scan.
Unknown that blocks the way in the sounding column (:mod:`sonify.encoders._unknown`: ground seen
clear only up to it, a blank wall, a fence the matcher cannot read) sounds at that depth with the
unknown timbre (each cell's pitch and a quarter tone above, beating), the column's unknown cells
as one object. Events: ``no_depth`` (unknown fraction >= ``no_depth_fraction``), ``hole`` (its own
earcon) when the grid flags a negative obstacle; hole cells also sound, at their distance, like
obstacles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sonify.cues import Cues, VoiceArrays, VoiceLayout
from sonify.encoders._haptic import entering_alert
from sonify.encoders._pulses import HoleAlert
from sonify.encoders._unknown import UNKNOWN_RATIO, UNKNOWN_SPLIT, unknown_depths
from sonify.encoders._voices import per_object_gains
from sonify.encoders.base import Encoder
from sonify.encoders.tonal import NAMED_SCALES, TonalParams, level_db, row_frequencies, check_ladder_and_law
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.objects import ObjectParams, label_objects
from sonify.params import param

_DEFAULT_FRAME_S = 1.0 / 15.0


@dataclass(frozen=True)
class ScanParams:
    period_s: float = param(1.0, min=0.2, max=10.0, doc="duration of one scan across the view, s")
    direction: str = param("left-to-right", choices=("left-to-right", "right-to-left"), doc="which way the scan sweeps")
    click: bool = param(True, doc="a click at the start of each scan")
    click_hz: float = param(3000.0, min=200, max=8000, doc="pitch of the scan-start click, Hz")
    click_db: float = param(-12.0, min=-60, max=0, doc="level of the click, dB re the reference level")
    scale: str = param("do-mi-sol", choices=tuple(NAMED_SCALES), doc="scale degrees per octave of the row ladder")
    octave_low: int = param(2, min=1, max=9, doc="lowest octave of the row ladder (C4 = middle C)")
    octave_high: int = param(6, min=1, max=9, doc="highest octave of the row ladder")
    min_distance_m: float = param(0.3, gt=0, max=100, doc="nearest distance: level_near_db here and nearer, m")
    max_distance_m: float = param(5.0, gt=0, max=100, doc="farthest distance that sounds, m")
    level_near_db: float = param(0.0, min=-60, max=0, doc="level at min_distance_m, dB re the reference level")
    level_far_db: float = param(-30.0, min=-90, max=0, doc="level at max_distance_m, dB re the reference level")
    loudness: str = param("object", choices=("object", "cell"),
                          doc="object = each object's cells in the column sum to the law for their nearest distance; cell = per cell")
    object_rel_tol: float = param(0.25, min=0, max=2, doc="objects: neighbouring cells within this fraction of distance (plus object_abs_tol_m) are one object")
    object_abs_tol_m: float = param(0.15, min=0, max=5, doc="objects: absolute part of that distance tolerance, m")
    object_ground_gap_m: float = param(0.6, min=0.1, max=5, doc="objects: neighbouring cells whose ground points are farther apart than this are separate objects (unless one straight surface runs on), m: about a body width")
    timbre: str = param("sine", choices=("sine", "harmonic", "square", "triangle"), doc="the voices' waveform")
    no_depth_fraction: float = param(1.0, gt=0, max=1, doc="unknown fraction of the view that raises no_depth")
    no_depth_repeat_s: float = param(2.0, min=0, max=60, doc="repeat no_depth while it lasts, s (0 = only on entering)")
    hole_repeat_s: float = param(2.0, gt=0, max=60, doc="repeat the hole event while a hole is seen, s")
    unknown_sounds: bool = param(True, doc="unknown that blocks the way sounds, with the unknown timbre")
    unknown_min_height_m: float = param(0.15, min=0, max=3,
                                        doc="an unknown sounds only where something this high (m) could stand unseen")
    unknown_head_height_m: float = param(2.0, gt=0, max=5, doc="... and no higher than this, m")

    def validate(self) -> None:
        check_ladder_and_law(self)


class ScanEncoder(Encoder):
    name = "scan"
    description = "Columns played left to right over a scan period (click at each start); row -> pitch, nearness -> loudness"
    Params = ScanParams

    def __init__(self, params: ScanParams | None = None) -> None:
        super().__init__(params)
        p = self.params
        self._tonal = TonalParams(scale=p.scale, octave_low=p.octave_low, octave_high=p.octave_high,
                                  min_distance_m=p.min_distance_m, max_distance_m=p.max_distance_m,
                                  level_near_db=p.level_near_db, level_far_db=p.level_far_db)
        self._objects = ObjectParams(rel_tol=p.object_rel_tol, abs_tol_m=p.object_abs_tol_m, ground_gap_m=p.object_ground_gap_m)
        self._layout: tuple | None = None
        self._walk_cache: dict = {}

    def row_frequencies_hz(self, rows: int) -> list[float]:
        return [float(f) for f in row_frequencies(self._tonal, rows)]

    def _cells(self, grid: DepthGrid) -> tuple[VoiceLayout, np.ndarray]:
        """One voice per cell, the click (index N), then the unknown timbre's two tones per cell
        (N + 1 + i and 2N + 1 + i), and each cell's pitch index; per geometry."""
        geometry = (grid.shape, grid.hfov_deg, grid.vfov_deg)
        if self._layout is None or self._layout[0] != geometry:
            rows, cols = grid.shape
            az = grid.azimuths_deg()
            freqs = np.repeat(row_frequencies(self._tonal, rows), cols)
            start_az = az[0] if self.params.direction == "left-to-right" else az[-1]
            cells = [(r, c) for r in range(rows) for c in range(cols)]
            el = np.repeat(grid.elevations_deg(), cols)
            layout = VoiceLayout([("cell", *k) for k in cells] + [("click",)] + [("unknown", *k) for k in cells]
                                 + [("unknown+", *k) for k in cells],
                                 np.r_[freqs, self.params.click_hz, freqs, freqs * UNKNOWN_RATIO],
                                 np.r_[np.tile(az, rows), start_az, np.tile(az, rows), np.tile(az, rows)],
                                 np.r_[el, 0.0, el, el], self.params.timbre)
            _, pitch = np.unique(freqs, return_inverse=True)
            self._layout = (geometry, layout, pitch.astype(np.int64), int(pitch.max()) + 1)
        return self._layout[1], self._layout[2]

    def columns_at(self, t: float, t0: float, frame_s: float, cols: int) -> np.ndarray:
        """The columns sounding in the frame at ``t`` (s) of a stream that began at ``t0``, frames
        ``frame_s`` apart: the column whose slot holds ``t``, and any whose whole slot ends before
        the next frame."""
        p = self.params
        u = (t - t0) % p.period_s
        slot = p.period_s / cols
        cur = min(int(u // slot), cols - 1)
        c = np.arange(cur + 1, cols)
        extra = c[(c + 1) * slot <= u + frame_s + 1e-9]
        out = np.r_[cur, extra].astype(np.int64)
        return out if p.direction == "left-to-right" else cols - 1 - out

    def new_state(self) -> dict:
        p = self.params
        return {"t0": None, "last_t": None, "frame_s": _DEFAULT_FRAME_S, "scan": None,
                "hole": HoleAlert(p.hole_repeat_s), "no_depth": entering_alert("no_depth", p.no_depth_repeat_s)}

    def encode(self, grid: DepthGrid, state: dict) -> Cues:
        p = self.params
        layout, pitch = self._cells(grid)
        rows, cols = grid.shape
        if state["t0"] is None or grid.t < state["t0"]:
            state["t0"], state["scan"] = grid.t, None
        elif state["last_t"] is not None and 0 < grid.t - state["last_t"] <= 1.0:
            state["frame_s"] = grid.t - state["last_t"]
        state["last_t"] = grid.t
        sound_cols = self.columns_at(grid.t, state["t0"], state["frame_s"], cols)
        idx = (np.arange(rows)[:, None] * cols + sound_cols[None, :]).reshape(-1)
        d = grid.distance.reshape(-1)[idx].astype(np.float64)
        amp = 10.0 ** (level_db(self._tonal, d) / 20.0)
        on = amp > 0
        idx, amp, d = idx[on], amp[on], d[on]
        if p.loudness == "object" and idx.size:
            amp = self._per_object(grid, idx, amp, d, pitch)
        idx, gain = list(idx), list(amp)
        if p.unknown_sounds:  # blocking unknown in the sounding columns: the unknown timbre
            du = unknown_depths(grid, p.unknown_min_height_m, p.unknown_head_height_m, self._walk_cache, state)
            cells = (np.arange(rows)[:, None] * cols + sound_cols[None, :]).reshape(-1)
            cells = cells[~np.isnan(du[cells])]
            ua = 10.0 ** (level_db(self._tonal, du[cells]) / 20.0)
            cells, ua = cells[ua > 0], ua[ua > 0]
            if cells.size:
                if p.loudness == "object":  # the column's unknown as one object at its nearest depth
                    target = 10.0 ** (level_db(self._tonal, np.array([du[cells].min()])) / 20.0)[0]
                    ua = ua * target / math.sqrt(float((ua * ua).sum()))
                n = rows * cols
                idx += list(n + 1 + cells) + list(2 * n + 1 + cells)
                gain += list(ua * UNKNOWN_SPLIT) * 2
        scan = int(math.floor((grid.t - state["t0"]) / p.period_s + 1e-9))
        if p.click and scan != state["scan"]:
            idx.append(rows * cols)
            gain.append(10.0 ** (p.click_db / 20.0))
        state["scan"] = scan
        events: list = []
        frac = float(np.mean(grid.unknown))
        state["no_depth"].update(frac >= p.no_depth_fraction, grid.t, {"unknown_fraction": round(frac, 3)}, events)
        state["hole"].update(grid, events)
        return Cues(grid.t, VoiceArrays.from_layout(layout, np.array(idx, np.intp), np.array(gain)), None, events)

    def _per_object(self, grid: DepthGrid, idx: np.ndarray, amp: np.ndarray, d: np.ndarray,
                    pitch: np.ndarray) -> np.ndarray:
        """Gains of the sounding cells ``idx`` (law amplitudes ``amp``, depths ``d`` m) scaled so
        that each object's cells among them sum to one voice at the law for their nearest
        (:func:`per_object_gains`)."""
        labels, n = label_objects(grid, self._objects)
        return per_object_gains(labels.reshape(-1)[idx], pitch[idx], int(pitch.max()) + 1, amp, d, n, law_amp=amp)
