"""Every render ends on silence (no click): the last 10 ms of the WAV are below -60 dBFS and the
fade before them is smooth, for a loud scene in presets of each kind of sound."""

import numpy as np
import pytest
import soundfile as sf

from e2e.walktools import camera, wall, write


@pytest.mark.parametrize("preset", ["visual-system", "default", "sound-of-vision", "scan", "nearest", "freespace"])
def test_the_last_10_ms_fall_to_silence(tmp_path, run_cli, preset):
    scene = write(tmp_path, "near", camera(1.0, "near") + wall(-4.0, 4.0, 1.2))   # loud: a wall 1.2 m ahead
    out = tmp_path / "o.wav"
    code, _, err = run_cli("render", scene, "-o", out, "--preset", preset)
    assert code == 0, err
    x, sr = sf.read(out)
    assert np.abs(x[: int(0.9 * sr)]).max() > 10 ** (-30 / 20)        # it did sound
    tail = x[-int(0.010 * sr):]
    assert np.abs(tail).max() < 10 ** (-60 / 20), 20 * np.log10(np.abs(tail).max())
    # no step: the sample-to-sample change over the fade stays small against the signal's own
    fade = x[-int(0.08 * sr):]
    assert np.abs(np.diff(fade, axis=0)).max() <= np.abs(np.diff(x[: int(0.9 * sr)], axis=0)).max() + 1e-6
