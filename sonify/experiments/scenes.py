"""Trials as timelines of DepthGrids: an object or a belt pattern built as a scene, or the trial's own input.

Object and belt-pattern trials become scenes with no ground in front of the preset's camera and
are ray cast by the same code as any scene (:meth:`sonify.scene.Scene.grid`), so the stimulus is
what the walker would hear for such an obstacle; scene, grid-file and stereo-pair trials are opened
as any input is. Distances are metres along the optical axis, angles degrees from it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sonify.errors import SonifyError
from sonify.experiments.prepare import Prepared, target_cell, view_tangents
from sonify.experiments.trials import Trial
from sonify.scene import Scene, SceneObject


def object_scene(trial: Trial, resolved, duration_s: float):
    """An empty scene (no ground) with one thin upright square plate facing the camera, its front
    face at depth ``distance_m`` along the optical axis.

    Without ``size_m`` the plate is half the smaller side of the cell that (azimuth, elevation)
    falls in and sits at that cell's centre: it sounds as exactly that one cell (the cue depends only
    on the cell), even for angles near a cell edge. With ``size_m`` it is centred on the given ray
    and may cover several cells, as a real object of that size would."""
    cam, g = resolved.camera, resolved.grid
    th, tv = view_tangents(cam)
    row, col = target_cell(trial, resolved)
    z = trial.distance_m
    xn = math.tan(math.radians(trial.azimuth_deg))
    yn = -math.tan(math.radians(trial.elevation_deg))
    size = trial.size_m
    if size is None:
        size = 0.5 * z * min(2 * th / g.cols, 2 * tv / g.rows)
        xn = ((col + 0.5) / g.cols * 2 - 1) * th
        yn = ((row + 0.5) / g.rows * 2 - 1) * tv
    ax = cam.axes()
    p = np.array([0.0, 0.0, cam.height_m]) + z * (xn * ax[0] + yn * ax[1] + ax[2])
    thick = max(0.001, 0.02 * size)
    # The scene has no ground, so the camera's height only matters to Scene.grid's "points lower
    # than min_height_m above the ground count as ground": when a low elevation meets a long
    # distance, camera and plate are lifted together until the plate is clear of it.
    lift = max(0.0, g.min_height_m + 0.01 - float(p[2] - size / 2))
    cam_used = dataclasses.replace(cam, height_m=cam.height_m + lift) if lift else cam
    plate = SceneObject(kind="box", name=f"stimulus {trial.trial_id}", x_m=float(p[0]), y_m=float(p[1] + thick / 2),
                        width_m=float(size), length_m=float(thick), height_m=float(size),
                        base_m=float(p[2] + lift - size / 2),
                        velocity_mps=(float(trial.lateral_mps), -float(trial.approach_mps)))
    scene = Scene(camera=cam_used, objects=(plate,), ground=False, name=f"trial {trial.trial_id}", duration_s=duration_s)
    identity = {"kind": "object", "azimuth_deg": trial.azimuth_deg, "elevation_deg": trial.elevation_deg,
                "distance_m": trial.distance_m, "size_m": round(size, 6), "approach_mps": trial.approach_mps,
                "lateral_mps": trial.lateral_mps, "cell": [row, col],
                "placed_at": "cell centre" if trial.size_m is None else "the given angles",
                "world_centre_m": [round(float(v), 6) for v in p]}
    return scene, identity


def pattern_thirds(cols: int) -> tuple[range, range, range]:
    """The grid columns of the view's left, centre and right thirds: a column belongs to the third
    its centre lies in (16 columns: 0-4, 5-10, 11-15; 12 columns: 0-3, 4-7, 8-11)."""
    k = math.ceil(cols / 3 - 0.5)
    return range(0, k), range(k, cols - k), range(cols - k, cols)


def pattern_scene(trial: Trial, resolved, duration_s: float):
    """A belt training pattern as obstacles on the ground: the camera's view in thirds of the grid's
    columns (:func:`pattern_thirds`); every third but the free one (none for ``blocked``) is filled
    by a wall whose front face stands ``distance_m`` ahead. The walls stand on the ground, in the
    walker's path, and reach up to 0.15 m under the camera (so no ray rising above the horizon meets
    them: clear of the head-height band). The ground is in the scene: the cells below and in front
    of a wall read as ground seen clear, as a camera at the preset's height and pitch would see it."""
    cam, cols = resolved.camera, resolved.grid.cols
    th, _ = view_tangents(cam)
    z, thick = trial.distance_m, 0.1
    top = max(cam.height_m - 0.15, 0.5 * cam.height_m)
    k = len(pattern_thirds(cols)[0])
    b = th * (1 - 2 * k / cols)  # the thirds' boundaries on the image plane, x / depth = +-b
    # A point x_m to the side appears at x_m / depth, its depth along the (pitched) optical axis.
    # A wall's edge next to a free third is placed so that none of the wall's points, from its
    # shallowest (front top) to its deepest (back bottom), appears across the boundary.
    p = math.radians(cam.pitch_deg)
    depths = [y * math.cos(p) + (cam.height_m - h) * math.sin(p) for y in (z, z + thick) for h in (0.0, top)]
    outside, inside, outer = b * max(depths) * 1.01, b * min(depths) * 0.99, th * max(depths) * 1.3
    free = trial.belt_pattern
    spans = {"left": (-outer, -(outside if free == "centre" else inside)),
             "centre": (-(inside if free == "left" else outside), inside if free == "right" else outside),
             "right": (outside if free == "centre" else inside, outer)}
    walls = [SceneObject(kind="box", name=f"block {name}", x_m=(x0 + x1) / 2, y_m=z + thick / 2, width_m=x1 - x0,
                         length_m=thick, height_m=top, base_m=0.0)
             for name, (x0, x1) in spans.items() if name != free]
    scene = Scene(camera=cam, objects=tuple(walls), ground=True, name=f"trial {trial.trial_id}",
                  duration_s=duration_s)
    return scene, {"kind": "pattern", "belt_pattern": trial.belt_pattern, "distance_m": z}


def timeline_for(prep: Prepared):
    """The trial's timeline of DepthGrids: object and pattern trials as scenes, the rest opened as
    ``sonify render`` opens its input (sonify.inputs)."""
    from sonify.inputs.open import open_input
    from sonify.inputs.timeline import frame_times, scene_timeline

    t, r = prep.trial, prep.resolved
    if t.kind in ("object", "pattern"):
        build = object_scene if t.kind == "object" else pattern_scene
        scene, identity = build(t, r, t.duration_s)
        timeline = scene_timeline(scene, r, t.fps, t.duration_s, identity)
        if not any(any(o.velocity_mps) for o in scene.objects):
            # Nothing moves: every frame's grid is the first one's at a new time. Cast it once here,
            # so the pre-roll and the render (two passes over the timeline) do not cast it again.
            first = next(iter(timeline.grids()))
            times = [float(x) for x in frame_times(t.duration_s, t.fps)]
            timeline.grids = lambda: (first.at_time(x) for x in times)
        return timeline
    try:
        if t.kind == "stereo":
            return open_input(t.left, r, fps=t.fps, duration_s=t.duration_s, right=t.right, calib=t.calib)
        return open_input(getattr(t, t.kind), r, fps=t.fps, duration_s=t.duration_s)
    except SonifyError as e:
        raise type(e)(f"{t.where()}: {e}") from None
