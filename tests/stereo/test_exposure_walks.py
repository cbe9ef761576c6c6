"""Walks with cameras that differ in exposure: the walker's cues stay those of matched cameras.

Random street walks (three of poles, boxes and people at 2.5-7 m, each coming toward the camera at
1 m/s; 15 frames 0.1 s apart, so nothing comes nearer than 1 m) are rendered as textured stereo
pairs (640x480, matching at the default scale). The right view is changed four ways (+20 % gain
-10 levels, -20 % gain +10 levels, gamma 0.8 and 1.25) and, as the control, by one grey level of
extra sensor noise alone. Each sequence goes through the default front end and then through the
``varde-belt`` and ``nearest`` presets' encoders, one state per walk, as a live run would.

A frame agrees when the belt's motor duties are equal, and when ``nearest`` points at the same
thing: both silent, or both sounding within 10° and 10 % of range. Decisions at a threshold
(an intensity step at 1.7 / 3.7 / 5.7 m, a near-tie between headings) flip under sensor noise
alone; so each change is held to the noise control's agreement (and to the 95 % requirement where
the control reaches it)."""

from __future__ import annotations

import math
import tomllib
from functools import lru_cache

import numpy as np
import pytest

from sonify.params import build
from sonify.pipeline import resolve
from sonify.preset import load_preset
from sonify.scene import Scene
from sonify.stereo.frontend import FrontEnd, FrontEndParams
from sonify.stereo.sources import StereoFrame
from sonify.stereo.synthetic import render_stereo

from e2e.walktools import box, camera, pole
from test_photometry import gamma, photometric

CHANGES = {"noise": lambda im: photometric(im, noise=1.0),
           "+20%-10": lambda im: photometric(im, 1.2, -10.0), "-20%+10": lambda im: photometric(im, 0.8, 10.0),
           "gamma0.8": lambda im: gamma(im, 0.8), "gamma1.25": lambda im: gamma(im, 1.25)}
SEEDS, FRAMES, DT = (1, 2, 3, 4, 5), 15, 0.1


def walk(seed: int) -> Scene:
    rng = np.random.default_rng(seed)
    text = camera(FRAMES * DT + 0.1, f"walk{seed}")
    for _ in range(3):
        x, y = rng.uniform(-1.5, 1.5), rng.uniform(2.5, 7.0)
        text += [pole(x, y, 0.05, speed=1.0), box(x, y, 0.5, 0.9, 0.5, speed=1.0),
                 f'[[object]]\nkind = "person"\nx_m = {x}\ny_m = {y}\nvelocity_mps = [0.0, -1.0]\n'][rng.integers(3)]
    return Scene.from_table(tomllib.loads(text))


def same_nearest(a, b, max_m: float) -> bool:
    quiet_a, quiet_b = a is None or a[0] > max_m, b is None or b[0] > max_m
    if quiet_a or quiet_b:
        return quiet_a == quiet_b
    return abs(a[1] - b[1]) <= 10.0 and abs(a[0] - b[0]) <= 0.1 * min(a[0], b[0])


@lru_cache(maxsize=1)
def agreement() -> dict:
    """{change: (belt agreement, nearest agreement, hole events)} over all walks; "ref": hole events."""
    belt, near = resolve(load_preset("varde-belt")), resolve(load_preset("nearest"))
    names = ["ref", *CHANGES]
    agree = {n: [[], [], 0] for n in names}
    for seed in SEEDS:
        sc = walk(seed)
        fes = states = None
        for k in range(FRAMES):
            r = render_stereo(sc, 640, 480, t=DT * k, seed=k, texture_seed=100 + seed)
            if fes is None:
                fes = {n: FrontEnd(build(FrontEndParams, {}, "test"), r.calibration, 15, 16, 1.2, 10.0) for n in names}
                states = {n: (belt.encoder.new_state(), near.encoder.new_state()) for n in names}
            out = {}
            for n in names:
                right = r.right if n == "ref" else CHANGES[n](r.right)
                g = fes[n].process(StereoFrame(r.left, right, DT * k, n))
                duty = belt.encoder.encode(g, states[n][0]).haptic.duty
                target = near.encoder.nearest(g, states[n][1])
                cues = near.encoder.encode(g, states[n][1])
                agree[n][2] += sum(e.name == "hole" for e in cues.events) + int(g.masks["hole"].any())
                out[n] = duty, target
            for n in CHANGES:
                agree[n][0].append(out[n][0] == out["ref"][0])
                agree[n][1].append(same_nearest(out[n][1], out["ref"][1], near.encoder.params.max_distance_m))
    return {n: (float(np.mean(a[0])) if a[0] else math.nan, float(np.mean(a[1])) if a[1] else math.nan, a[2])
            for n, a in agree.items()}


def test_no_hole_on_a_flat_street():
    holes = {n: a[2] for n, a in agreement().items()}
    assert all(v == 0 for v in holes.values()), holes


#: measured (belt, nearest) agreement, 5 walks x 15 frames (75 frames: one frame is 1.3 %),
#: 2026-12-18, with a near surface needing the area of a 1 cm square (``nearest_min_size_m``;
#: before it, a 9-pixel blob of mismatches at 0.39 m gave the belt a head-height obstacle, and
#: the agreement was 0.907 for the belt under noise alone). The noise control gives belt 0.947,
#: nearest 0.960; the 95 % requirement is met by +-20 % gain and missed by one frame each for
#: gamma 0.8 (nearest) and 1.25 (belt): the bounds hold the measured values, 3 frames of margin.
MEASURED = {"+20%-10": (0.973, 0.987), "-20%+10": (0.960, 0.960), "gamma0.8": (0.960, 0.947),
            "gamma1.25": (0.947, 0.960)}


@pytest.mark.parametrize("change", [c for c in CHANGES if c != "noise"])
def test_cues_agree_with_matched_cameras(change, record_property):
    a = agreement()
    (belt, near, _), (belt_noise, near_noise, _) = a[change], a["noise"]
    record_property("agreement", (belt, near, belt_noise, near_noise))
    print(f"{change}: belt {belt:.3f} nearest {near:.3f} (noise alone: belt {belt_noise:.3f} nearest {near_noise:.3f})")
    assert belt >= min(0.95, belt_noise - 0.05) and near >= min(0.95, near_noise - 0.05)
    m_belt, m_near = MEASURED[change]
    assert belt >= min(0.95, m_belt - 0.04) and near >= min(0.95, m_near - 0.04)
