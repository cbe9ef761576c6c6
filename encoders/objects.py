"""objects: the K most important objects as distinct voices (after Sound of Vision's object encoding).

The grid's cells are grouped into objects and tracked across frames (:mod:`sonify.objects`:
connected cells at similar distance, widths and heights against the ground, stable ids by
nearest-centroid tracking). Holes (negative obstacles) are not voiced: they raise ``hole`` (its
own earcon, a falling glide). Objects whose nearest point lies beyond ``max_distance_m`` are
dropped. Of the rest, each gets an importance

    C = w_size * C_size + w_depth * C_depth + w_dev * C_dev,

each term normalised to the extreme object of the frame, as Sound of Vision does: C_size = S /
S_max (S = width x height, m²; S_max the biggest object's), C_depth = Z_min / Z (Z the object's
nearest depth, Z_min the nearest object's), C_dev = D_min / D (D the deviation of the object's mean
image X from the image centre, as a fraction of the half-width, floored at half a column so that
an object on the axis is not infinitely important; D_min the least deviated object's). Every term
is at most 1 and equals 1 for its extreme object; the sum ranks big, near and central objects
first. (The seed writes the last two ratios as Z/Z_min and D/D_min; read literally, with "the
biggest cost is encoded", they would favour far and off-axis objects, against its own intent of
choosing the most relevant ones: the reciprocals keep its normalisation to the extreme object.)
The K (``voices``) with the largest C sound; an object voiced in the previous frame gets
``hold_bonus`` added, so two objects of almost equal importance do not swap voices every frame.

Each voiced object is one voice, keyed by its track id (it keeps its voice as it moves):

- azimuth -> position: panned to the object's centroid direction (ground frame);
- elevation -> pitch: the object's mean elevation above the horizontal, from
  -``elevation_span_deg``/2 (lowest step) to +``elevation_span_deg``/2 (highest), on the tonal
  encoder's pitch ladder (``scale``, ``octave_low``..``octave_high``); an object keeps its step
  until its elevation moves three quarters of a step past it (no warbling between two steps as
  it moves);
- distance -> loudness: the tonal level law on its nearest distance (``level_near_db`` at
  ``min_distance_m``, linear in dB to ``level_far_db`` at ``max_distance_m``);
- size -> timbre: S below ``small_m2`` a sine (thin), up to ``large_m2`` a triangle, above a
  harmonic tone (rich).

Unknown that blocks the way (:mod:`sonify.encoders._unknown`: ground seen clear only up to it, a
blank wall, a fence the matcher cannot read) forms objects of its own at that depth, ranked with
the measured ones by the same importance; each voiced one sounds with the unknown timbre (its
pitch and a quarter tone above, beating), so the walker hears "something I cannot see" there.

Events: ``no_depth`` (unknown fraction >= ``no_depth_fraction``), ``hole``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sonify.cues import Cues, Voice
from sonify.encoders._haptic import entering_alert
from sonify.encoders._pulses import HoleAlert, level_gain
from sonify.encoders._unknown import UNKNOWN_RATIO, UNKNOWN_SPLIT, unknown_depths, unknown_grid
from sonify.encoders.base import Encoder
from sonify.encoders.tonal import NAMED_SCALES, TonalParams, pitch_ladder, check_ladder_and_law
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.objects import GridObject, ObjectParams, Tracker, TrackerParams, find_objects, label_objects
from sonify.params import param


@dataclass(frozen=True)
class ObjectsParams:
    voices: int = param(3, min=1, max=16, doc="K: how many objects sound at once (the most important)")
    w_size: float = param(1.0, min=0, max=10, doc="weight of C_size (S / S_max) in the importance")
    w_depth: float = param(1.0, min=0, max=10, doc="weight of C_depth (Z_min / Z) in the importance")
    w_dev: float = param(1.0, min=0, max=10, doc="weight of C_dev (D_min / D, deviation from the view's centre) in the importance")
    hold_bonus: float = param(0.1, min=0, max=3, doc="added to the importance of an object voiced in the previous frame")
    min_distance_m: float = param(0.3, gt=0, max=100, doc="level_near_db at and nearer than this, m")
    max_distance_m: float = param(5.0, gt=0, max=100, doc="objects whose nearest point is beyond this are silent, m")
    level_near_db: float = param(0.0, min=-60, max=0, doc="level at min_distance_m, dB re the reference level")
    level_far_db: float = param(-24.0, min=-90, max=0, doc="level at max_distance_m, dB re the reference level")
    scale: str = param("do-mi-sol", choices=tuple(NAMED_SCALES), doc="scale degrees of the elevation ladder")
    octave_low: int = param(3, min=1, max=9, doc="lowest octave of the elevation ladder (C4 = middle C)")
    octave_high: int = param(6, min=1, max=9, doc="highest octave of the elevation ladder")
    elevation_span_deg: float = param(45.0, gt=0, max=180, doc="elevations from -span/2 to +span/2 span the ladder, degrees")
    small_m2: float = param(0.25, gt=0, max=100, doc="objects smaller than this (width x height, m²) sound as a sine")
    large_m2: float = param(1.5, gt=0, max=1000, doc="objects larger than this sound as a harmonic tone; between: a triangle")
    object_rel_tol: float = param(0.25, min=0, max=2, doc="neighbouring cells within this fraction of distance (plus object_abs_tol_m) are one object")
    object_abs_tol_m: float = param(0.15, min=0, max=5, doc="absolute part of that distance tolerance, m")
    object_ground_gap_m: float = param(0.6, min=0.1, max=5, doc="neighbouring cells whose ground points are farther apart than this are separate objects (unless one straight surface runs on), m: about a body width")
    min_cells: int = param(1, min=1, max=1000, doc="objects of fewer cells are ignored")
    track_gate_m: float = param(0.6, min=0, max=10, doc="tracking: a centroid may jump this far between frames, m")
    track_speed_mps: float = param(3.0, min=0, max=50, doc="tracking: plus this speed times the time since last seen, m/s")
    track_keep_s: float = param(0.5, min=0, max=10, doc="tracking: an object unseen this long loses its id, s")
    no_depth_fraction: float = param(1.0, gt=0, max=1, doc="unknown fraction of the view that raises no_depth")
    no_depth_repeat_s: float = param(2.0, min=0, max=60, doc="repeat no_depth while it lasts, s (0 = only on entering)")
    hole_repeat_s: float = param(2.0, gt=0, max=60, doc="repeat the hole event while a hole is seen, s")
    unknown_sounds: bool = param(True, doc="unknown that blocks the way sounds as objects with the unknown timbre")
    unknown_min_height_m: float = param(0.15, min=0, max=3,
                                        doc="an unknown sounds only where something this high (m) could stand unseen")
    unknown_head_height_m: float = param(2.0, gt=0, max=5, doc="... and no higher than this, m")

    def validate(self) -> None:
        check_ladder_and_law(self)
        if self.large_m2 < self.small_m2:
            raise ParameterError(f"large_m2 = {self.large_m2} is not allowed: must be >= small_m2 = {self.small_m2}")


def importance(objects: list[GridObject], cols: int, hfov_deg: float, w_size: float = 1.0, w_depth: float = 1.0,
               w_dev: float = 1.0) -> np.ndarray:
    """C = w_size·S/S_max + w_depth·Z_min/Z + w_dev·D_min/D for each object (see the module
    docstring); D from the mean image X of its cells (pinhole tangent coordinates of the column
    centres, as a fraction of the half-width), floored at half a column (1/cols)."""
    if not objects:
        return np.zeros(0)
    size = np.array([o.size_m2 for o in objects])
    z = np.array([o.nearest_m for o in objects])
    x = (np.arange(cols) + 0.5) / cols * 2.0 - 1.0                     # image X of column centres, -1..1
    dev = np.maximum(np.array([abs(float(x[o.cols].mean())) for o in objects]), 1.0 / cols)
    s_max = size.max()
    c_size = size / s_max if s_max > 0 else np.ones_like(size)
    return w_size * c_size + w_depth * z.min() / z + w_dev * dev.min() / dev


class ObjectsEncoder(Encoder):
    name = "objects"
    description = "Sound of Vision objects: the K most important (size, depth, centrality) as voices; pan, pitch = elevation, loudness = distance, timbre = size"
    Params = ObjectsParams

    def __init__(self, params: ObjectsParams | None = None) -> None:
        super().__init__(params)
        p = self.params
        self._ladder = pitch_ladder(TonalParams(scale=p.scale, octave_low=p.octave_low, octave_high=p.octave_high))
        self._objects = ObjectParams(rel_tol=p.object_rel_tol, abs_tol_m=p.object_abs_tol_m, ground_gap_m=p.object_ground_gap_m, min_cells=p.min_cells)
        self._tracking = TrackerParams(gate_m=p.track_gate_m, max_speed_mps=p.track_speed_mps, keep_s=p.track_keep_s)
        self._walk_cache: dict = {}

    def new_state(self) -> dict:
        p = self.params
        return {"tracker": Tracker(self._tracking), "unknown_tracker": Tracker(self._tracking), "voiced": (),
                "objects": [], "steps": {}, "hole": HoleAlert(p.hole_repeat_s),
                "no_depth": entering_alert("no_depth", p.no_depth_repeat_s)}

    def ranked(self, grid: DepthGrid, state: dict) -> list[tuple[GridObject, float, str]]:
        """The frame's candidate objects (tracked, not holes, within range) with their importance
        (hold bonus included) and kind ("object", or "unknown": blocking unknown), most important
        first."""
        p = self.params
        labels, n = label_objects(grid, self._objects)
        found = find_objects(grid, self._objects, labels) if n else []
        tracked = state["tracker"].update(found, grid.t)
        cand = [o for o in tracked if not o.hole and o.nearest_m <= p.max_distance_m]
        kinds = ["object"] * len(cand)
        if p.unknown_sounds:
            du = unknown_depths(grid, p.unknown_min_height_m, p.unknown_head_height_m, self._walk_cache, state)
            if not np.isnan(du).all():
                ug = unknown_grid(grid, du)
                ul, un = label_objects(ug, self._objects)
                unseen = state["unknown_tracker"].update(find_objects(ug, self._objects, ul) if un else [], grid.t)
                unseen = [o for o in unseen if o.nearest_m <= p.max_distance_m]
                cand, kinds = cand + unseen, kinds + ["unknown"] * len(unseen)
        c = importance(cand, grid.cols, grid.hfov_deg, p.w_size, p.w_depth, p.w_dev)
        c = c + p.hold_bonus * np.array([(k, o.id) in state["voiced"] for o, k in zip(cand, kinds)], dtype=np.float64)
        order = sorted(range(len(cand)), key=lambda i: (-c[i], cand[i].nearest_m, kinds[i], cand[i].id))
        return [(cand[i], float(c[i]), kinds[i]) for i in order]

    def unknown_voices(self, o: GridObject, steps: dict | None = None) -> tuple[Voice, Voice]:
        """An unknown object's two voices (the unknown timbre): its pitch and a quarter tone above,
        each at ``UNKNOWN_SPLIT`` of the object's law level."""
        v = self.voice_for(o, steps, kind="unknown")[0]
        g = v.gain * UNKNOWN_SPLIT
        return (Voice(("unknown", o.id), v.freq_hz, g, v.azimuth_deg, v.elevation_deg, "sine"),
                Voice(("unknown+", o.id), v.freq_hz * UNKNOWN_RATIO, g, v.azimuth_deg, v.elevation_deg, "sine"))

    def voice_for(self, o: GridObject, steps: dict | None = None, kind: str = "object") -> tuple[Voice]:
        """The object's voice (a 1-tuple); ``steps`` ((kind, id) -> ladder step, updated) holds
        each object's step."""
        p = self.params
        frac = (o.elevation_deg + 0.5 * p.elevation_span_deg) / p.elevation_span_deg
        n = len(self._ladder) - 1
        pos = min(max(frac if math.isfinite(frac) else 0.5, 0.0), 1.0) * n
        step = int(round(pos))
        if steps is not None:
            prev = steps.get((kind, o.id))
            if prev is not None and abs(pos - prev) < 0.75:
                step = prev
            steps[(kind, o.id)] = step
        s = o.size_m2
        timbre = "sine" if s < p.small_m2 else ("triangle" if s <= p.large_m2 else "harmonic")
        gain = level_gain(o.nearest_m, p.min_distance_m, p.max_distance_m, p.level_near_db, p.level_far_db)
        az = max(-180.0, min(180.0, o.azimuth_deg))
        el = max(-90.0, min(90.0, o.elevation_deg)) if math.isfinite(o.elevation_deg) else 0.0
        return (Voice(("object", o.id), float(self._ladder[step]), gain, az, el, timbre),)

    def encode(self, grid: DepthGrid, state: dict) -> Cues:
        p = self.params
        ranked = self.ranked(grid, state)[: p.voices]
        voices = []
        for o, _, kind in ranked:
            voices.extend(self.voice_for(o, state["steps"]) if kind == "object" else self.unknown_voices(o, state["steps"]))
        keep = {(k, o.id) for o, _, k in ranked}
        state["steps"] = {i: s for i, s in state["steps"].items() if i in keep}
        state["voiced"] = tuple(keep)
        state["objects"] = [{**o.as_json(), "importance": round(c, 4), "kind": k} for o, c, k in ranked]
        events: list = []
        frac = float(np.mean(grid.unknown))
        state["no_depth"].update(frac >= p.no_depth_fraction, grid.t, {"unknown_fraction": round(frac, 3)}, events)
        state["hole"].update(grid, events)
        return Cues(grid.t, voices, None, events)
