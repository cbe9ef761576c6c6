"""Property tests over arbitrary grids: whatever the front end produces, the walker's output stays
within the ceiling and the pipeline does not fail."""

import numpy as np
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from sonify.encoders.tonal import TonalEncoder, TonalParams
from sonify.grid import DepthGrid
from sonify.render.offline import render_timeline
from sonify.audio.engine import AudioEngine, AudioParams

cell = st.one_of(st.floats(0.0625, 20.0, width=32), st.just(np.inf), st.just(np.nan))
shapes = st.tuples(st.integers(1, 20), st.integers(1, 20))


@st.composite
def grid_sequences(draw):
    shape = draw(shapes)
    n = draw(st.integers(1, 4))
    grids = []
    for i in range(n):
        d = draw(arrays(np.float32, shape, elements=cell))
        c = draw(arrays(np.float32, shape, elements=st.floats(0, 1, width=32)))
        grids.append(DepthGrid(d, c, 60.0, 45.0, t=i / 15))
    return grids


@settings(max_examples=60, deadline=None)
@given(grid_sequences(), st.sampled_from(["sine", "harmonic", "square", "triangle"]),
       st.sampled_from(["equal_power", "linear", "itd_ild"]), st.floats(-30.0, -0.5))
def test_any_grid_stays_under_the_ceiling(grids, timbre, law, ceiling):
    enc = TonalEncoder(TonalParams(timbre=timbre))
    state = enc.new_state()
    cues = [enc.encode(g, state) for g in grids]
    params = AudioParams(pan_law=law, ceiling_dbfs=ceiling, master_gain_db=-3.0)
    out = render_timeline(cues, AudioEngine(params, block=1000), duration_s=len(grids) / 15 + 0.05)
    assert np.all(np.isfinite(out.audio))
    assert np.abs(out.audio).max() <= 10 ** (ceiling / 20) * (1 + 1e-6)
    unknown_only = all(np.isnan(g.distance).all() for g in grids)
    if unknown_only:
        assert out.events and out.events[0]["name"] == "no_depth"  # never silence alone
