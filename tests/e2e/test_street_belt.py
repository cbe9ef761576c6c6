"""varde-belt on the random street scenes of tests/stereo/test_street_scenes.py (stereo pair ->
front end -> walkable space), against the truth computed from each scene's objects: the straight
corridor's free distance (what the intensity follows), and whether the heading it chooses is, in
truth, at least as free as going straight on. The truth never comes from running an encoder on
an exact grid."""

from __future__ import annotations

from sonify.encoders.varde_belt import VardeBeltEncoder, VardeBeltParams
from sonify.encoders._haptic import table_duty
from sonify.params import build

from e2e.walktools import footprints_of, lane_free_m
from test_street_scenes import MAX_RANGE, N_SCENES, processed, street


def decide(grid):
    enc = VardeBeltEncoder(build(VardeBeltParams, {}, "test"))
    state = enc.new_state()
    for k in range(5):                                  # half a second: past any hysteresis
        cues = enc.encode(grid.replace(t=k * 0.1), state)
    return state["choice"], tuple(round(x, 3) for x in cues.haptic.duty), dict(state["distances"])


def truth(i):
    """(straight corridor's free distance, the best side lane's free distance per side) from geometry."""
    feet = footprints_of(street(i))
    lanes = [round(0.6 + 0.1 * k, 1) for k in range(7)]
    side = {"left": max(lane_free_m(feet, -o, max_m=MAX_RANGE) for o in lanes),
            "right": max(lane_free_m(feet, o, max_m=MAX_RANGE) for o in lanes)}
    return lane_free_m(feet, max_m=MAX_RANGE), side


def test_measured_grid_steers_like_a_careful_guide():
    p = VardeBeltParams()
    same_duty, report = 0, []
    for i in range(N_SCENES):
        _, measured, _, _, _ = processed(i)
        choice, duty, dist = decide(measured)
        straight, side = truth(i)
        level = float(table_duty(straight, p.distances_m, p.duties))
        # the intensity is the straight corridor's, in truth (a band edge within 0.3 m may round either way)
        near_edge = any(abs(straight - e) < 0.3 for e in p.distances_m)
        ok = max(duty) == level or near_edge or all(d == p.no_free_path_duty for d in duty)
        same_duty += ok
        report.append((i, choice, duty, round(straight, 2), {k: round(v, 2) for k, v in side.items()}))
        # never steered somewhere nearer than straight on, in truth
        if choice in side:
            assert side[choice] >= min(straight, MAX_RANGE) - 0.3, report[-1]
        # a straight path free in truth past the no-free-path distance is never called blocked
        if straight > p.no_free_path_m + 0.5:
            assert max(duty) < p.no_free_path_duty or choice != "centre", report[-1]
    assert same_duty >= N_SCENES - 1, report                     # measured: 16 of 16
