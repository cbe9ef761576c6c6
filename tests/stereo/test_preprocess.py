"""Preprocessing switches: grey conversion, equalisation, bilateral, Canny, resize."""

from __future__ import annotations

import numpy as np
import pytest

from sonify.errors import InputError
from sonify.stereo.preprocess import PreprocessSettings, edges, enhance, preprocess, resize, to_grey


def image():
    rng = np.random.default_rng(0)
    return (rng.random((48, 64, 3)) * 80 + 40).astype(np.uint8)


@pytest.mark.parametrize("img, shape", [
    (np.zeros((8, 8), np.uint8), (8, 8)), (np.zeros((8, 8, 3), np.uint8), (8, 8)),
    (np.zeros((8, 8, 4), np.uint8), (8, 8)), (np.zeros((8, 8, 1), np.uint8), (8, 8)),
    (np.zeros((8, 8), np.uint16), (8, 8)), (np.zeros((8, 8), np.float32), (8, 8)),
])
def test_to_grey(img, shape):
    g = to_grey(img)
    assert g.shape == shape and g.dtype == np.uint8


def test_to_grey_refuses_odd_channels():
    with pytest.raises(InputError, match="x.png: has 2 channels"):
        to_grey(np.zeros((4, 4, 2), np.uint8), "x.png")


@pytest.mark.parametrize("flags", [{}, {"equalize": True}, {"bilateral": True}, {"canny": True},
                                   {"equalize": True, "bilateral": True, "canny": True}])
def test_each_switch(flags):
    g = to_grey(image())
    s = PreprocessSettings(**flags)
    m, t = preprocess(g, s)
    assert m.shape == g.shape and m.dtype == np.uint8
    if not flags:
        assert m is g and t is g
    if flags.get("equalize"):
        assert t.max() - t.min() > g.max() - g.min()
    if flags.get("canny"):
        assert set(np.unique(m)) <= {0, 255}
        assert t is not m                               # the texture mask sees grey, not edges
    if flags.get("bilateral") and not flags.get("equalize"):
        assert np.abs(enhance(g, s).astype(int) - g).mean() > 0
    assert edges(g, PreprocessSettings()) is g


def test_resize_area():
    g = to_grey(image())
    r = resize(g, 32, 24)
    assert r.shape == (24, 32)
    assert resize(g, 64, 48) is g
