"""The chunked offline engine equals the per-block engine to float32 rounding (<= 1e-6), with the
limiter's counts identical: on random cue streams (engine level) and on random grid sequences
rendered end to end with several presets and pan laws (sidecar and events identical)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from sonify.audio.chunked import ChunkedEngine
from sonify.audio.engine import AudioEngine, AudioParams
from sonify.cues import Cues, Event, Voice
from sonify.grid import DepthGrid
from sonify.inputs.timeline import Timeline
from sonify.pipeline import resolve
from sonify.preset import load_preset
from sonify.render.offline import new_offline_engine, render_with
from sonify.render.sidecar import make_sidecar

FREQS = (220.0, 330.0, 440.0, 550.0, 660.0, 880.0, 1000.0)


def _run(cls, params: AudioParams, stream: list, block: int, total: int):
    e = cls(params, block=block)
    out = np.zeros((total, 2), np.float32)
    pos = 0

    def upto(at: int) -> None:
        nonlocal pos
        while pos < at:
            n = min(block, at - pos)
            e.render(n, out[pos:pos + n])
            pos += n

    for at, cues, gain in stream:
        upto(at)
        if gain is not None:
            e.set_output_gain(gain, 30.0)
        e.set_cues(cues)
    upto(total)
    if isinstance(e, ChunkedEngine):
        e.flush()
    return out, e


voice = st.builds(lambda k, f, g, az: Voice(key=k, freq_hz=f, gain=g, azimuth_deg=az, elevation_deg=0.0),
                  st.integers(0, 20), st.sampled_from(FREQS), st.floats(0.0, 3.0), st.floats(-90, 90))
frame = st.tuples(st.integers(50, 4000), st.lists(voice, max_size=8, unique_by=lambda v: v.key), st.booleans(),
                  st.one_of(st.none(), st.floats(0.0, 2.0)))


@settings(max_examples=15, deadline=None)
@given(law=st.sampled_from(("equal_power", "linear", "itd_ild")), ramp=st.sampled_from((2.0, 20.0, 150.0)),
       block=st.sampled_from((256, 1000, 3200)), frames=st.lists(frame, min_size=1, max_size=12))
def test_chunked_engine_equals_block_engine(law, ramp, block, frames):
    params = AudioParams(pan_law=law, ramp_ms=ramp)
    stream, at = [], 0
    for gap, voices, alert, gain in frames:
        events = (Event("no_depth", at / 48000),) if alert else ()
        stream.append((at, Cues(at / 48000, tuple(voices), None, events), gain))
        at += gap
    total = at + 3000
    a, ea = _run(AudioEngine, params, stream, block, total)
    b, eb = _run(ChunkedEngine, params, stream, block, total)
    assert np.abs(a - b).max() <= 1e-6
    assert ea.limiter.stats() == eb.limiter.stats()
    assert ea.oscillator_limit() == eb.oscillator_limit()


def _timeline(dist: np.ndarray, fps: float) -> Timeline:
    grids = [DepthGrid(distance=d, confidence=np.ones_like(d), hfov_deg=66.0, vfov_deg=50.0, t=i / fps)
             for i, d in enumerate(dist)]
    return Timeline(grids=lambda: iter(grids), t0=0.0, duration_s=len(grids) / fps, fps=fps,
                    identity={"input": "test"})


@settings(max_examples=8, deadline=None)
@given(preset=st.sampled_from(("visual-system", "default", "varde-belt", "sound-of-vision")),
       law=st.sampled_from(("equal_power", "itd_ild")), fps=st.sampled_from((15.0, 7.0)),
       seed=st.integers(0, 2 ** 16), frames=st.integers(2, 12))
def test_chunked_render_equals_block_render(preset, law, fps, seed, frames):
    rng = np.random.default_rng(seed)
    dist = rng.uniform(0.5, 8.0, (frames, 6, 8)).astype(np.float32)
    dist[rng.random(dist.shape) < 0.15] = np.inf
    dist[rng.random(dist.shape) < 0.05] = np.nan
    r = resolve(load_preset(preset).with_overrides([f"audio.pan_law={law}"]))
    out = {}
    for chunked in (False, True):
        tl = _timeline(dist, fps)
        engine = new_offline_engine(r.audio, fps, chunked=chunked)
        rendered, schedule, _ = render_with(engine, tl, r)
        side = make_sidecar(r, tl, rendered, seed=None)
        out[chunked] = rendered.audio, side, schedule
    assert np.abs(out[False][0] - out[True][0]).max() <= 1e-6
    assert out[False][1] == out[True][1]
    a, b = out[False][2], out[True][2]
    assert all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("t_s", "motor", "duty"))


@settings(max_examples=10, deadline=None)
@given(order=st.permutations(range(6)), loud=st.booleans(), gaps=st.lists(st.booleans(), min_size=6, max_size=6))
def test_blocks_anywhere_in_memory_equal_the_block_engine(order, loud, gaps):
    """Deferred blocks rendered into buffers in any order, adjacent or not (the flush works per
    run of blocks lying one after another, and the limiter's untouched blocks are only counted):
    the same samples as the per-block engine to float32 rounding, the same limiter counts."""
    n = 1000
    gain = 2.5 if loud else 0.3  # loud: several voices adding up go over the ceiling
    voices = tuple(Voice(key=i, freq_hz=f, gain=gain, azimuth_deg=-60 + 30 * i, elevation_deg=0.0)
                   for i, f in enumerate(FREQS[:5]))
    slots = np.zeros((12 * n, 2), np.float32)  # block j goes to slot order[j], spaced out by the gaps
    where = [2 * order[j] + (1 if gaps[j] else 0) for j in range(6)]
    outs = {}
    for cls in (AudioEngine, ChunkedEngine):
        e = cls(AudioParams(), block=n)
        e.set_cues(Cues(0.0, voices))
        for j in range(6):
            if j == 3:
                e.set_cues(Cues(j * n / 48000, voices[:3]))
            e.render(n, slots[where[j] * n:(where[j] + 1) * n])
        if cls is ChunkedEngine:
            e.flush()
        outs[cls] = np.stack([slots[w * n:(w + 1) * n].copy() for w in where]), e.limiter.stats()
    assert np.abs(outs[AudioEngine][0] - outs[ChunkedEngine][0]).max() <= 1e-6
    assert outs[AudioEngine][1] == outs[ChunkedEngine][1]
    if loud:
        assert outs[AudioEngine][1]["limited_blocks"] > 0
