"""The sound presets never fall silent in front of what blocks the path but cannot be measured:
a fence whose stripes defeat the matcher and a blank wall approached from 4 m, through the real
stereo front end (640x480, f = 550 px, chest camera), measured on the rendered WAVs: the level
of every 0.5 s window while the obstacle is within 3.5 m (from the scene's geometry), and the
unknown timbre's quarter-tone partner in the spectrum."""

from __future__ import annotations

import math
import tomllib

import cv2
import numpy as np
import pytest
import soundfile as sf

from sonify.encoders.tonal import UNKNOWN_RATIO, TonalParams, row_frequencies
from sonify.scene import Scene
from sonify.stereo.synthetic import render_stereo

from e2e.walktools import F_PX, camera, wall

TONAL = ("default", "visual-system", "flashlight")


def window_dbfs(x: np.ndarray, sr: int, win_s: float = 0.5) -> np.ndarray:
    n = int(win_s * sr)
    k = len(x) // n
    rms = np.sqrt((x[: k * n].reshape(k, n, -1) ** 2).mean(axis=(1, 2)))
    return 20 * np.log10(np.maximum(rms, 1e-12))


def quarter_tone_energy(x: np.ndarray, sr: int) -> float:
    """dB of the strongest quarter-tone partner of a ladder pitch, relative to the strongest ladder
    pitch (a measured surface has none of these: -inf)."""
    mono = x.mean(axis=1)
    spec = np.abs(np.fft.rfft(mono * np.hanning(len(mono))))
    freqs = np.fft.rfftfreq(len(mono), 1 / sr)
    ladder = np.unique(row_frequencies(TonalParams(), 15))
    def peak(f):
        k = np.argmin(np.abs(freqs - f))
        return spec[max(0, k - 2): k + 3].max()
    base = max(peak(f) for f in ladder)
    partner = max(peak(f * UNKNOWN_RATIO) for f in ladder)
    return 20 * math.log10(partner / base)


def write_pairs(tmp_path, frames):
    d = tmp_path / "pairs"
    d.mkdir()
    for k, (left, right) in enumerate(frames):
        cv2.imwrite(str(d / f"{k:03d}_left.png"), left)
        cv2.imwrite(str(d / f"{k:03d}_right.png"), right)
    return d


def render(run_cli, tmp_path, pairs, calib, preset, *extra):
    out = tmp_path / f"{preset}.wav"
    code, _, err = run_cli("render", pairs, "--calib", calib, "--fps", "10", "-o", out, "--preset", preset, *extra)
    assert code == 0, err
    x, sr = sf.read(out)
    return x, sr


@pytest.fixture(scope="module")
def fence(tmp_path_factory):
    """A 1.2 m fence of vertical stripes (7 cm period) across the path 3 m ahead."""
    tmp = tmp_path_factory.mktemp("fence")
    scene = Scene.from_table(tomllib.loads(camera(3.0, "fence") + wall(-4.0, 4.0, 3.0, height=1.2)))
    r = render_stereo(scene, 640, 480, seed=3, texture_seed=33, stripes={1: 0.07})
    r.calibration.save(tmp / "calib.json")
    return tmp, write_pairs(tmp, [(r.left, r.right)]), tmp / "calib.json"


@pytest.mark.parametrize("preset", TONAL)
def test_a_fence_the_matcher_cannot_read_is_heard_with_the_unknown_timbre(fence, run_cli, preset):
    tmp, pairs, calib = fence
    x, sr = render(run_cli, tmp, pairs, calib, preset, "--duration", "3.0")
    levels = window_dbfs(x, sr)
    assert levels.min() > -60.0, levels          # never silent while it is 3 m ahead
    assert quarter_tone_energy(x, sr) > -12.0    # the unknown timbre is there


def test_a_blank_wall_approached_from_4_m_is_never_silent_within_3_5_m(tmp_path, run_cli):
    speed, start = 1.0, 4.0
    scene = Scene.from_table(tomllib.loads(camera(2.5, "blank") + wall(-4.0, 4.0, start, height=2.5, speed=speed)))
    rng = np.random.default_rng(5)
    frames = []
    for k in range(25):
        t = k / 10
        r = render_stereo(scene, 640, 480, t=t, seed=k, texture_seed=44)
        right_label = scene.cast(640, 480, t, intrinsics=(F_PX, F_PX, 320, 240), offset_m=0.063).label
        flat = lambda img, lab: np.where(lab == 1, np.clip(150 + rng.normal(0, 2, img.shape), 0, 255),  # noqa: E731
                                         img).astype(np.uint8)
        frames.append((flat(r.left, r.label), flat(r.right, right_label)))
    pairs = write_pairs(tmp_path, frames)
    r.calibration.save(tmp_path / "calib.json")
    for preset in TONAL:
        x, sr = render(run_cli, tmp_path, pairs, tmp_path / "calib.json", preset)
        levels = window_dbfs(x, sr)
        # the wall's near face is within 3.5 m from t = (4 - 0.025 - 3.5) / 1 = 0.475 s: windows from 0.5 s
        within = levels[1:]
        assert within.min() > -60.0, (preset, np.round(levels, 1))
        assert quarter_tone_energy(x[int(0.5 * sr):], sr) > -12.0, preset
