"""sonify.objects_many.label_objects_many: each frame's labels and count are exactly
sonify.objects.label_objects' for it, on random grids (ties in nearest distance included: exact
repeated values), holes, both connectivities, min_cells, the ground test on and off, poses, and
chunks mixing geometries."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sonify.grid import DepthGrid
from sonify.objects import ObjectParams, label_objects
from sonify.objects_many import label_objects_many


def _grids(seed: int, frames: int, rows: int, cols: int, holes: bool, jitter: bool, pose: bool) -> list[DepthGrid]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(frames):
        d = rng.choice([np.nan, np.inf, 0.5, 1.0, 1.1, 2.0, 3.0, 6.0], size=(rows, cols))
        if jitter:
            d = d * rng.uniform(0.8, 1.2, (rows, cols))
        masks = {"hole": rng.random((rows, cols)) < 0.1} if holes else {}
        extra = {"camera_height_m": 1.2, "camera_pitch_deg": -10.0, "camera_roll_deg": 3.0} if pose else {}
        out.append(DepthGrid(distance=d.astype(np.float32), confidence=np.ones((rows, cols), np.float32),
                             hfov_deg=66.0, vfov_deg=50.0, t=float(i), masks=masks, **extra))
    return out


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 16), frames=st.integers(1, 9), rows=st.integers(1, 12), cols=st.integers(1, 12),
       holes=st.booleans(), jitter=st.booleans(), pose=st.booleans(), connectivity=st.sampled_from((4, 8)),
       min_cells=st.integers(1, 3), gap=st.sampled_from((0.6, 0.3, math.inf)))
def test_each_frame_is_labelled_as_alone(seed, frames, rows, cols, holes, jitter, pose, connectivity, min_cells, gap):
    p = ObjectParams(connectivity=connectivity, min_cells=min_cells, ground_gap_m=gap)
    grids = _grids(seed, frames, rows, cols, holes, jitter, pose)
    labels, n = label_objects_many(grids, p)
    assert labels.shape == (frames, rows, cols) and labels.dtype == np.int32 and n.shape == (frames,)
    for f, g in enumerate(grids):
        one, k = label_objects(g, p)
        assert np.array_equal(labels[f], one) and n[f] == k


def test_mixed_geometries_and_the_empty_chunk():
    a = _grids(1, 3, 6, 7, True, False, False)
    b = [g.replace(hfov_deg=50.0) for g in _grids(2, 2, 6, 7, False, False, True)]
    grids = [a[0], b[0], a[1], b[1], a[2]]
    labels, n = label_objects_many(grids)
    for f, g in enumerate(grids):
        one, k = label_objects(g)
        assert np.array_equal(labels[f], one) and n[f] == k
    assert label_objects_many([])[0].shape == (0, 0, 0)
    with pytest.raises(ValueError, match="different shapes"):
        label_objects_many(a[:1] + _grids(3, 1, 5, 7, False, False, False))


def test_a_still_frame_repeated_in_a_chunk_is_labelled_once_and_the_same():
    a, b = _grids(5, 2, 6, 7, True, False, False)
    grids = [a, a.at_time(1.0), b, a.at_time(2.0), a.replace(hfov_deg=40.0)]
    labels, n = label_objects_many(grids)
    for f, g in enumerate(grids):
        one, k = label_objects(g)
        assert np.array_equal(labels[f], one) and n[f] == k
    labels[0, 0, 0] = 99                       # each frame's labels are its own array
    assert labels[1, 0, 0] != 99


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 400), density=st.floats(0.0, 3.0))
def test_the_chunk_roots_are_the_per_frame_components(seed, n, density):
    # _roots hooks by plain assignment (any candidate may win) where _components takes the minimum:
    # on random graphs (chains, stars, self-loops, repeated edges) both give every node the
    # smallest node of its component
    from sonify.objects import _components
    from sonify.objects_many import _roots

    rng = np.random.default_rng(seed)
    m = int(density * n)
    src, dst = rng.integers(0, n, m), rng.integers(0, n, m)
    if rng.random() < 0.5:  # long chains: the most rounds
        perm = rng.permutation(n)
        src, dst = np.concatenate([src, perm[:-1]]), np.concatenate([dst, perm[1:]])
    assert np.array_equal(_roots(n, src, dst), _components(n, src, dst))
