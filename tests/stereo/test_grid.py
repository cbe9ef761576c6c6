"""Grid reduction: the vectorised histogram statistics against a plain per-cell reference."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sonify.stereo import grid as gridmod


def nearest_reference(vals, n_valid, s=gridmod.NearestSettings()):
    """The nearest-cluster statistic of one cell, written out plainly: 1/4 px bins of the 1/16 px
    values, the first window (from the near end) holding the support, then a flat mean shift."""
    q = np.floor(np.rint(vals * 16) / 4).astype(int)          # quarter bins, centre (4b + 1.5)/16
    nb = q.max() + 1
    counts = np.bincount(q, minlength=nb)
    k = int(round(s.window_px / 0.25))
    mass = [counts[max(b - k, 0): b + k + 1].sum() for b in range(nb)]
    need = min(max(s.min_pixels, s.support * n_valid), max(mass))
    b = max(i for i in range(nb) if mass[i] >= need)
    c = float(b)
    kc = max(1, int(round(s.centre_px / 0.25)))
    for i in range(s.iterations):
        ci = int(np.rint(c))
        kk = max(kc, k) if i == 0 else kc                      # the first step spans the support window
        sel = (q >= ci - kk) & (q <= ci + kk)
        if sel.any():
            c = q[sel].mean()
    return 1.5 / 16 + c * 0.25


def reference(d, ob, valid, rows, cols, statistic):
    h, w = d.shape
    out = np.full((rows, cols), np.nan)
    conf = np.zeros((rows, cols))
    for r in range(rows):
        for c in range(cols):
            rs = slice(int(np.ceil(r * h / rows)), int(np.ceil((r + 1) * h / rows)))
            cs = slice(int(np.ceil(c * w / cols)), int(np.ceil((c + 1) * w / cols)))
            vals = np.sort(d[rs, cs][ob[rs, cs]])
            conf[r, c] = valid[rs, cs].mean()
            if vals.size == 0:
                continue
            if statistic == "nearest":
                out[r, c] = nearest_reference(vals, valid[rs, cs].sum())
            elif statistic == "p90":
                out[r, c] = vals[int(np.ceil(0.9 * vals.size)) - 1]
            elif statistic == "min":
                out[r, c] = vals[-1]
            else:
                whole = np.floor(vals + 1e-6)
                u, n = np.unique(whole, return_counts=True)
                best = u[np.argmax(n)]
                out[r, c] = vals[whole == best].mean()
    return out, conf


@pytest.mark.parametrize("statistic", gridmod.STATISTICS)
@pytest.mark.parametrize("shape, rows, cols", [((240, 320), 12, 16), ((250, 370), 12, 16), ((61, 83), 5, 7)])
def test_matches_reference(statistic, shape, rows, cols):
    rng = np.random.default_rng(1)
    d = np.round(rng.uniform(0, 40, shape) * 16) / 16
    valid = rng.random(shape) > 0.3
    ob = valid & (rng.random(shape) > 0.4)
    got = gridmod.disparity_grid(np.where(valid, d, 0), ob, valid, rows, cols, statistic, d_max=40.0)
    want, conf = reference(d, ob, valid, rows, cols, statistic)
    assert np.allclose(got.confidence, conf)
    assert np.allclose(got.value, want, equal_nan=True, atol=1 / 16 + 1e-6 if statistic == "mode" else 1e-6)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 6), st.integers(1, 6), st.integers(0, 2**31 - 1), st.floats(0.0, 1.0))
def test_p90_is_a_quantile_of_each_cell(rows, cols, seed, fill):
    rng = np.random.default_rng(seed)
    h, w = rows * 7 + 3, cols * 5 + 2
    d = np.round(rng.uniform(0, 20, (h, w)) * 16) / 16
    ob = rng.random((h, w)) < fill
    s = gridmod.disparity_grid(d, ob, ob, rows, cols, "p90", d_max=20.0)
    want, _ = reference(d, ob, ob, rows, cols, "p90")
    assert np.allclose(s.value, want, equal_nan=True)


def test_cells_cover_every_pixel_once():
    idx, counts = gridmod.cell_index(250, 370, 12, 16)
    assert counts.sum() == 250 * 370 and counts.min() > 0
    assert idx.min() == 0 and idx.max() == 12 * 16 - 1


def test_grid_too_fine_is_refused():
    from sonify.errors import ParameterError
    with pytest.raises(ParameterError):
        gridmod.cell_index(10, 10, 20, 5)
    with pytest.raises(ParameterError, match="statistic"):
        gridmod.reduce(np.zeros((4, 4), np.int32), np.ones((4, 4), bool), np.ones((4, 4), bool), 2, 2, 16, "median")


@pytest.mark.parametrize("shape", [(240, 320), (250, 370)])
def test_cell_counts(shape):
    rng = np.random.default_rng(0)
    m = rng.random(shape) > 0.5
    got = gridmod.cell_any_fraction(m, 12, 16)
    _, conf = reference(np.zeros(shape), m, m, 12, 16, "p90")
    _, total = gridmod.cell_index(*shape, 12, 16)
    assert np.allclose(got / total.reshape(12, 16), conf)


@pytest.mark.parametrize("window_px", [0.5, 1.0, 2.0])
def test_nearest_wide_support_window_finds_the_centre(window_px):
    """A support window wider than the centre window: the first bin whose ±window_px holds the
    support lies up to window_px beyond a tight cluster's near edge, outside a ±centre_px window
    around it. The cell must still report the cluster's centre (it used to report the empty start
    bin, 1 px too near at window_px = 1, whenever a few pixels nearer than the cluster made the
    histogram reach past it)."""
    rng = np.random.default_rng(5)
    d = np.full((20, 20), 6.0, np.float32)                          # a far wall
    d[:, :8] = (10.0 + rng.normal(0, 0.05, (20, 8))).astype(np.float32)   # a near surface, 40 %
    d[0, 10:13] = 13.0                                              # 3 mismatched pixels nearer still
    ok = np.ones_like(d, bool)
    s = gridmod.NearestSettings(window_px=window_px, centre_px=0.75)
    v = gridmod.disparity_grid(d, ok, ok, 1, 1, "nearest", d_max=16.0, nearest=s).value[0, 0]
    assert abs(v - 10.0) < 0.1, v
    assert abs(nearest_reference(d.ravel(), d.size, s) - v) < 1e-9


def test_nearest_cluster_restricted_to_cells_is_the_same_there():
    """``cells`` only skips rows: the searched rows are exactly as without it, the others NaN."""
    rng = np.random.default_rng(5)
    counts = rng.poisson(0.3, size=(40, 120))
    counts[::7] = 0
    valid = counts.sum(axis=1) + rng.integers(0, 50, size=40)
    s = gridmod.NearestSettings(support=0.05, min_pixels=3, window_px=0.5, window_frac=0.01, doffs=2.0)
    cells = rng.random(40) < 0.5
    full = gridmod.nearest_cluster(counts, valid, s, step=0.25, origin=1.0)
    part = gridmod.nearest_cluster(counts, valid, s, step=0.25, origin=1.0, cells=cells)
    assert np.array_equal(part[cells], full[cells], equal_nan=True)
    assert np.isnan(part[~cells]).all()
