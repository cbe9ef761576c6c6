"""varde-belt on the random street scenes of tests/stereo/test_street_scenes.py: the decision it
makes from the measured grid (stereo pair -> front end) against the one it makes from the exact
grid of the same scene. Measured over 30 scenes: the same motor duties in 27 (21 before the
border, occlusion and texture-mask fixes: the left path looked blocked at 2-5 m in 7 of them); the
others are far-ground noise in the first column and centre distances on either side of a duty
step (3.70 and 3.86 m measured where the truth's nearest ray is at 3.55 and 3.69 m)."""

from __future__ import annotations

import math

from sonify.encoders.varde_belt import VardeBeltEncoder, VardeBeltParams
from sonify.params import build

from test_street_scenes import COLS, N_SCENES, ROWS, processed, street


def decide(grid):
    enc = VardeBeltEncoder(build(VardeBeltParams, {}, "test"))
    state = enc.new_state()
    for k in range(5):                                  # half a second: past any hysteresis
        cues = enc.encode(grid.replace(t=k * 0.1), state)
    return state["choice"], tuple(round(x, 3) for x in cues.haptic.duty), dict(state["distances"])


def test_measured_grid_steers_like_the_truth():
    same, worse = 0, []
    for i in range(N_SCENES):
        _, measured, _, _, _ = processed(i)
        truth = street(i).grid(ROWS, COLS)
        m, t = decide(measured), decide(truth)
        same += m[1] == t[1]                           # what the walker feels: the motors' duties
        # the path it steers to is, in truth, about as free as the best one (or free past 4 m)
        best = max(t[2][n] for n in ("left", "centre", "right"))
        if not t[2][m[0]] >= 0.9 * min(best, 4.0):
            worse.append((i, m, t))
        # no-free-path is never raised in an open scene, nor missed in a blocked one
        assert all(d < 1.0 for d in (m[2]["left"], m[2]["centre"], m[2]["right"])) == \
            all(d < 1.0 for d in (t[2]["left"], t[2]["centre"], t[2]["right"])), (i, m, t)
    assert same >= math.ceil(0.75 * N_SCENES), same            # measured: 14 of 16
    assert not worse
