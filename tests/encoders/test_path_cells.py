"""judge_cells and the belt encoders on grids with and without ground evidence.

Scene grids give the exact evidence; "as a stereo camera sees it" replaces the sky and chosen
objects by unknown (NaN) while keeping the scene's exact masks and ground_clear_m, as the stereo
front end reports a texture-less surface or empty sky. "Old" grids carry no evidence at all
(no masks or column arrays, pose NaN): older .npz files and third-party producers."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sonify.encoders._haptic import has_evidence, judge_cells
from sonify.encoders.lechal import LeChalEncoder, LeChalParams
from sonify.encoders.ring_belt import RingBeltEncoder, RingBeltParams
from sonify.encoders.varde_belt import VardeBeltEncoder, VardeBeltParams
from sonify.grid import DepthGrid
from sonify.scene import Camera, Scene, SceneObject

WAIST = Camera(height_m=1.0, pitch_deg=10.0, hfov_deg=54.0, vfov_deg=42.0, max_range_m=10.0)
SHOE = Camera(height_m=0.1, pitch_deg=0.0, hfov_deg=60.0, vfov_deg=45.0, max_range_m=10.0)


def wall(x0, x1, y, h=3.0):
    return SceneObject(kind="wall", start_m=(x0, y), end_m=(x1, y), thickness_m=0.05, height_m=h)


def pole(x, y, r=0.05, h=2.0):
    return SceneObject(kind="pole", x_m=x, y_m=y, radius_m=r, height_m=h)


def as_stereo(scene: Scene, shape=(12, 16), blank=(), min_height_m=0.0) -> DepthGrid:
    """The scene's exact grid with its sky unknown and the objects numbered in ``blank`` (1 = the
    first) texture-less: unknown wherever they are the nearest thing in a cell."""
    g = scene.grid(*shape, min_height_m=min_height_m)
    d = g.distance.copy()
    d[g.mask("sky")] = np.nan
    for lab in blank:
        only = dataclasses.replace(scene, objects=(scene.objects[lab - 1],)).grid(*shape)
        with np.errstate(invalid="ignore"):
            d[np.isfinite(only.distance) & (np.abs(only.distance - g.distance) < 1e-3)] = np.nan
    return g.replace(distance=d)


def old(g: DepthGrid) -> DepthGrid:
    return DepthGrid(g.distance, g.confidence, g.hfov_deg, g.vfov_deg, g.t, g.max_range_m)


def frames(enc, grid, seconds=3.0, fps=10):
    state, out = enc.new_state(), []
    for k in range(int(seconds * fps)):
        out.append(enc.encode(grid.at_time(k / fps), state))
    return out


def silent(cues) -> bool:
    return all(not c.events and not any(c.haptic.duty) for c in cues)


OPEN = Scene(camera=WAIST)


# --- judge_cells ---------------------------------------------------------------------------------

def test_open_street_sky_is_nothing_there_but_not_on_an_old_grid():
    g = as_stereo(OPEN)
    assert np.isnan(g.distance[:3]).all() and has_evidence(g)
    j = judge_cells(g, 0.15, 2.0, 1.5)
    assert np.isposinf(j.distance).all() and not j.unresolved.any()
    j = judge_cells(old(g), 0.15, 2.0, 1.5)
    assert not has_evidence(old(g)) and j.unresolved[:3].all()


def test_a_blank_wall_counts_at_its_base_and_one_too_near_to_see_its_base_is_unresolved():
    g = as_stereo(Scene(camera=WAIST, objects=(wall(-3, 3, 2.5),)), blank=(1,))
    j = judge_cells(g, 0.15, 2.0, 1.5)
    wall_cells = np.isnan(g.distance) & ~g.mask("sky")
    assert wall_cells.sum() > 50
    assert np.all(j.bounded[wall_cells] | np.isposinf(j.distance[wall_cells]))
    assert np.nanmin(j.distance) == pytest.approx(2.5, abs=0.2)      # never free, never nearer than seen
    near = as_stereo(Scene(camera=WAIST, objects=(wall(-3, 3, 1.4),)), blank=(1,))   # hides the ground
    assert judge_cells(near, 0.15, 2.0, 1.5).unresolved.sum() > 100


def test_obstacles_above_the_head_or_lower_than_min_height_are_not_in_the_path():
    up = Camera(height_m=1.0, pitch_deg=-15.0, hfov_deg=54.0, vfov_deg=42.0, max_range_m=10.0)
    awning = SceneObject(kind="box", x_m=0, y_m=2.5, width_m=4, length_m=2, height_m=0.3, base_m=2.4)
    g = Scene(camera=up, objects=(awning,)).grid(12, 16)
    assert np.isfinite(g.distance).any()
    assert np.isposinf(judge_cells(g, 0.15, 2.0, 1.5).distance).all()
    low = dataclasses.replace(awning, base_m=1.6)
    assert np.isfinite(judge_cells(Scene(camera=up, objects=(low,)).grid(12, 16), 0.15, 2.0, 1.5).distance).any()


# --- varde-belt ------------------------------------------------------------------------------------

@pytest.mark.parametrize("as_seen", [lambda s: s.grid(12, 16), as_stereo])
def test_varde_open_street_is_silent_and_raises_nothing(as_seen):
    assert silent(frames(VardeBeltEncoder(VardeBeltParams()), as_seen(OPEN)))


def test_varde_old_grid_keeps_the_conservative_rule():
    """No evidence: the unknown sky in the head band still raises head_unknown (as before), and an
    unknown cell could hide something as near as the model's unknown_near_m: never free."""
    cues = frames(VardeBeltEncoder(VardeBeltParams()), old(as_stereo(OPEN)))
    assert {e.name for c in cues for e in c.events} == {"head_unknown"}
    d = np.full((12, 16), np.inf, np.float32)
    d[3:, 5:11] = 2.0                                   # centre blocked at 2 m
    d[3:7, 0:5] = np.nan                                # left partly unknown
    d[3:5, 11:] = np.nan                                # right: unknown above, the rest free
    enc = VardeBeltEncoder(VardeBeltParams())
    state = enc.new_state()
    c = enc.encode(DepthGrid(d, np.ones_like(d), 54.0, 42.0), state)
    assert state["distances"]["centre"] <= 0.5 + 1e-9   # an unknown in the path could be that near
    assert c.haptic.duty in ((1, 1, 0, 0), (0, 0, 1, 1)) and not state["nfp"].active


def test_varde_with_evidence_one_unresolved_cell_blocks_its_region():
    from sonify.walkable import UNKNOWN, Body, footprints

    scene = Scene(camera=WAIST, objects=(wall(-3, 3, 2.0, 0.4),))        # a low wall across at 2 m
    g = as_stereo(scene)
    d = g.distance.copy()
    enc = VardeBeltEncoder(VardeBeltParams())
    base = enc.encode(g, enc.new_state()).haptic.duty
    d[8, 2] = np.nan                                 # in the left region, below any ground seen: unresolved
    ok = g.mask("ground").copy()
    ok[8:, 2] = False
    bad = g.replace(distance=d, masks={**g.masks, "ground": ok})
    c = enc.encode(bad, enc.new_state())
    assert judge_cells(bad, 0.15, 2.0, 1.5).unresolved[8, 2]
    fp = footprints(bad, Body())
    k = np.flatnonzero(fp.cell == 8 * 16 + 2)
    # it blocks where its bottom ray meets the ground (the free cells below it would show anything nearer)
    below = math.degrees(math.atan((9 / 12 * 2 - 1) * math.tan(math.radians(21.0)))) + 10.0
    assert k.size == 1 and fp.kind[k[0]] == UNKNOWN
    assert fp.ahead[k[0]] == pytest.approx(1.0 / math.tan(math.radians(below)), rel=0.02)
    assert base == (1, 1, 1, 1) and c.haptic.duty == (1, 1, 1, 1)


def test_varde_blank_wall_steers_round_and_head_unknown_only_when_it_could_be_there():
    # a texture-less wall across the centre and right at 2.2 m (ground seen up to its base): go left
    scene = Scene(camera=WAIST, objects=(wall(-0.3, 3.0, 2.2),))
    cues = frames(VardeBeltEncoder(VardeBeltParams()), as_stereo(scene, blank=(1,)), seconds=1)
    assert cues[-1].haptic.duty == (0.75, 0.75, 0, 0)
    assert "head_unknown" in {e.name for c in cues for e in c.events}
    # the same wall at 4 m: beyond head_alert_m (3 m): no head alert of either kind
    far = Scene(camera=WAIST, objects=(wall(-0.3, 3.0, 4.0),))
    cues = frames(VardeBeltEncoder(VardeBeltParams()), as_stereo(far, blank=(1,)), seconds=1)
    assert not {e.name for c in cues for e in c.events} & {"head_unknown", "head_height"}
    # a textured box at 2.5 m under empty sky: the sky above it is explained, no head_unknown
    box = SceneObject(kind="box", x_m=0, y_m=2.5, width_m=0.65, length_m=0.3, height_m=1.2)
    cues = frames(VardeBeltEncoder(VardeBeltParams()), as_stereo(Scene(camera=WAIST, objects=(box,))), seconds=1)
    assert "head_unknown" not in {e.name for c in cues for e in c.events}


def test_varde_blind_edge_is_like_the_edge_of_the_view_never_a_wall():
    g = as_stereo(OPEN)
    obs = np.full(16, 0.4, np.float32)
    obs[0] = np.inf                                           # the leftmost column sees nothing near
    blind = np.zeros((12, 16), bool)
    blind[:, :3] = True
    d = g.distance.copy()
    d[3:, 5:] = 1.0                                           # centre and right blocked
    for n in (1, 2):
        obs[:n] = np.inf
        enc = VardeBeltEncoder(VardeBeltParams())
        c = enc.encode(g.replace(distance=d, masks={**g.masks, "blind": blind},
                                 columns={**g.columns, "observable_m": obs}), enc.new_state())
        assert c.haptic.duty == (1, 1, 0, 0), n               # the left is still the way


# --- ring-belt and lechal --------------------------------------------------------------------------

@pytest.mark.parametrize("as_seen", [lambda s: s.grid(12, 32), lambda s: as_stereo(s, (12, 32))])
def test_ring_open_street_is_silent_and_a_pole_is_felt(as_seen):
    cam = dataclasses.replace(WAIST, hfov_deg=90.0, vfov_deg=60.0)
    enc = RingBeltEncoder(RingBeltParams())
    assert silent(frames(enc, as_seen(Scene(camera=cam))))
    cues = frames(enc, as_seen(Scene(camera=cam, objects=(pole(0.0, 1.8),))), seconds=0.5)
    assert cues[-1].haptic.duty[0] == 0.75 and sum(cues[-1].haptic.duty) == 0.75
    assert cues[-1].haptic.pulse_hz is None                   # measured, not the unknown cue
    # no evidence: an unknown sector is the unknown cue, no farther than unknown_distance_m
    g = old(as_seen(Scene(camera=cam)))
    d = g.distance.copy()
    d[:7, 10:23] = np.nan                                     # the straight-ahead sector, 7 of 12 rows
    c = enc.encode(g.replace(distance=d), enc.new_state())
    assert c.haptic.duty[0] == 0.75 and c.haptic.pulse_hz[0] == 2.0


@pytest.mark.parametrize("as_seen", [lambda s: s.grid(12, 16, min_height_m=0.15),
                                     lambda s: as_stereo(s, min_height_m=0.15)])
def test_lechal_open_street_is_silent_and_a_pole_is_felt(as_seen):
    enc = LeChalEncoder(LeChalParams())
    assert silent(frames(enc, as_seen(Scene(camera=SHOE))))
    cues = frames(enc, as_seen(Scene(camera=SHOE, objects=(pole(0.1, 2.5),))), seconds=0.5)
    assert cues[-1].haptic.duty == (0.6,)
