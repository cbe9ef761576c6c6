"""``encode_many`` (docs/encoders.md): a chunk of frames encoded at once gives, frame by frame, the
very Cues ``encode`` gives with the state carried, and an offline render through it writes the
same WAV samples, sidecar, events and snapshots bit for bit as the per-frame path."""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import sonify.encoders.tonal as tonal
from sonify.grid import DepthGrid
from sonify.inputs.open import open_input
from sonify.inputs.timeline import Timeline
from sonify.pipeline import resolve
from sonify.preset import load_preset
from sonify.render.offline import render_offline

MODIFIERS = {"none": [], "flashlight": [{"name": "flashlight", "width_deg": 30.0}],
             "frontal": [{"name": "frontal-selector"}, {"name": "max-range", "distance_m": 3.0}]}


def _resolved(preset: str, modifiers: str, overrides: tuple[str, ...] = ()):
    p = load_preset(preset).with_overrides(list(overrides))
    return resolve(dataclasses.replace(p, modifiers=MODIFIERS[modifiers]))


def _same_cues(a, b) -> None:
    assert a.t == b.t and a.events == b.events and a.haptic == b.haptic
    assert np.array_equal(a.bank.index, b.bank.index)
    assert a.bank.gain.tobytes() == b.bank.gain.tobytes()


def _grids(seed: int, frames: int, rows: int, cols: int, fps: float, holes: bool) -> list[DepthGrid]:
    """Random frames: near surfaces that move a little between frames (so objects span frames),
    free and unknown cells, sometimes holes."""
    rng = np.random.default_rng(seed)
    base = rng.choice([0.4, 1.0, 2.0, 3.5, 6.0], size=(rows, cols))
    out = []
    for i in range(frames):
        d = base * rng.uniform(0.85, 1.15, (rows, cols))
        d[rng.random((rows, cols)) < 0.15] = np.inf
        d[rng.random((rows, cols)) < 0.08] = np.nan
        masks = {"hole": (rng.random((rows, cols)) < 0.05) & np.isfinite(d)} if holes else {}
        conf = rng.uniform(0.2, 1.0, (rows, cols)).astype(np.float32)
        out.append(DepthGrid(distance=d.astype(np.float32), confidence=conf, hfov_deg=66.0, vfov_deg=50.0,
                             t=i / fps, masks=masks))
    return out


def _timeline(grids: list[DepthGrid], fps: float) -> Timeline:
    return Timeline(grids=lambda: iter(grids), t0=0.0, duration_s=len(grids) / fps, fps=fps,
                    identity={"input": "test"})


def _render(r, grids, fps, many: bool, snapshots: int):
    with pytest.MonkeyPatch.context() as m:
        if not many:
            m.delattr(tonal.TonalEncoder, "encode_many")
        return render_offline(_timeline(grids, fps), r, snapshots=snapshots)


@settings(max_examples=12, deadline=None)
@given(preset=st.sampled_from(("visual-system", "default", "sound-of-vision")),
       modifiers=st.sampled_from(tuple(MODIFIERS)), seed=st.integers(0, 2 ** 16), frames=st.integers(2, 40),
       shape=st.sampled_from(((15, 16), (6, 8), (1, 5), (4, 1))), holes=st.booleans(),
       cap=st.sampled_from((0, 5)))
def test_a_render_through_encode_many_is_the_per_frame_render(preset, modifiers, seed, frames, shape,
                                                              holes, cap):
    fps = 15.0
    over = (f"encoder.max_voices={cap}",) if preset != "sound-of-vision" and cap else ()
    r = _resolved(preset, modifiers, over)
    grids = _grids(seed, frames, *shape, fps, holes)
    a = _render(r, grids, fps, True, 2)
    b = _render(r, grids, fps, False, 2)
    assert a.rendered.audio.tobytes() == b.rendered.audio.tobytes()
    assert a.sidecar == b.sidecar and a.rendered.events == b.rendered.events
    assert [g.t for g, _ in a.snapshots] == [g.t for g, _ in b.snapshots]
    for (_, ca), (_, cb) in zip(a.snapshots, b.snapshots):
        _same_cues(ca, cb)


@lru_cache(maxsize=None)
def _street(rows: int, cols: int) -> tuple:
    """The demo street (ground evidence, a pose, a walking person): unknown cells that sound,
    confirmed over frames by the state's memory."""
    from importlib.resources import files

    r = resolve(load_preset("visual-system").with_overrides([f"grid.rows={rows}", f"grid.cols={cols}"]))
    tl = open_input(str(files("sonify") / "data" / "demo-street.toml"), r)
    out = []
    for i, g in zip(range(45), tl.grids()):
        d = g.distance.copy()
        blank = np.isfinite(d) & ~g.mask("ground")          # the matcher loses some surfaces
        blank &= np.random.default_rng(i // 4).random(d.shape) < 0.5
        d[blank] = np.nan
        out.append(g.replace(distance=d))
    return tuple(out)


@settings(max_examples=15, deadline=None)
@given(preset=st.sampled_from(("visual-system", "default")), modifiers=st.sampled_from(tuple(MODIFIERS)),
       cuts=st.lists(st.integers(1, 44), max_size=6), street=st.booleans(), seed=st.integers(0, 2 ** 16),
       loudness=st.sampled_from(("object", "cell")), cap=st.sampled_from((0, 1, 7, 48)))
def test_encode_many_is_encode_frame_by_frame(preset, modifiers, cuts, street, seed, loudness, cap):
    r = _resolved(preset, modifiers, (f"encoder.loudness={loudness}", f"encoder.max_voices={cap}"))
    grids = [r.modify(g) for g in (_street(8, 10) if street else _grids(seed, 45, 15, 16, 15.0, seed % 2 == 0))]
    s1 = r.encoder.new_state()
    one = [r.encoder.encode(g, s1) for g in grids]
    s2 = r.encoder.new_state()
    many = []
    edges = [0, *sorted(set(cuts)), len(grids)]
    for lo, hi in zip(edges, edges[1:]):
        many.extend(r.encoder.encode_many(grids[lo:hi], s2))
    assert len(many) == len(one)
    for a, b in zip(one, many):
        _same_cues(a, b)
    assert s1.get("unknown_cells") == s2.get("unknown_cells")


def test_the_street_has_unknown_that_sounds():
    """(the property above covers the unknown's memory only if the street sounds some unknown)"""
    r = _resolved("visual-system", "none")
    state = r.encoder.new_state()
    sounding = [np.isfinite(r.encoder.unknown_depths(g, state)).sum() for g in _street(8, 10)]
    assert sum(sounding) > 0


@pytest.mark.parametrize("preset", ["visual-system", "default"])
def test_encode_many_of_mixed_geometries(preset):
    """Frames of two shapes and fields of view in one chunk: each run is its own batch."""
    r = _resolved(preset, "none")
    grids = _grids(3, 6, 6, 8, 15.0, False) + _grids(4, 5, 15, 16, 15.0, True)
    grids = [g.replace(t=float(i) / 15, hfov_deg=60.0 if i % 4 == 0 else 66.0) for i, g in enumerate(grids)]
    s1, s2 = r.encoder.new_state(), r.encoder.new_state()
    for a, b in zip([r.encoder.encode(g, s1) for g in grids], r.encoder.encode_many(grids, s2)):
        _same_cues(a, b)


def test_a_resolved_whose_encode_is_replaced_is_walked_through_it():
    """(stimuli placement replaces ``resolved.encode`` on a copy: a walk must not bypass it)"""
    import copy

    r = _resolved("visual-system", "none")
    seen = []
    wrapped = copy.copy(r)
    wrapped.encode = lambda g, s, b=None: seen.append(g.t) or r.encode(g, s, b)
    grids = _grids(7, 10, 6, 8, 15.0, False)
    a = render_offline(_timeline(grids, 15.0), wrapped)
    assert seen == [g.t for g in grids]
    assert a.rendered.audio.tobytes() == render_offline(_timeline(grids, 15.0), r).rendered.audio.tobytes()
