"""The sidecar: what was rendered from what, so a WAV can be traced and reproduced."""

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from sonify.inputs.open import open_input
from sonify.pipeline import resolve
from sonify.preset import load_preset
from sonify.render.offline import Rendered, render_offline
from sonify.render.sidecar import make_sidecar, timeline_calibration

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "samples" / "scenes" / "street.toml"
STEREO = ROOT / "samples" / "stereo"


@pytest.fixture(scope="module")
def resolved():
    return resolve(load_preset("visual-system").with_overrides(["audio.master_gain_db=-6"]))


def test_the_sidecar_records_the_input_sha256_the_preset_and_the_levels(resolved):
    tl = open_input(str(SCENE), resolved, fps=15.0, duration_s=1.0)
    res = render_offline(tl, resolved, seed=3)
    sc = res.sidecar
    assert sc["input"]["sha256"] == hashlib.sha256(SCENE.read_bytes()).hexdigest()
    assert sc["input"]["kind"] == "scene" and sc["software"]["name"] == "sonify"
    assert sc["preset"]["name"] == "visual-system" and sc["preset"]["overrides"] == ["audio.master_gain_db=-6"]
    assert sc["preset"]["parameters"]["audio"]["master_gain_db"] == -6
    assert sc["sample_rate"] == resolved.audio.sample_rate and sc["channels"] == 2 and sc["duration_s"] == 1.0
    x = res.rendered.audio.astype(np.float64)
    assert sc["peak_dbfs"] == pytest.approx(20 * np.log10(np.abs(x).max()), abs=1e-3)
    assert sc["rms_dbfs"] == pytest.approx(10 * np.log10(np.mean(x ** 2)), abs=0.01)
    json.dumps(sc)  # JSON-ready as it stands


def test_a_silent_render_has_no_levels_rather_than_minus_infinity(resolved):
    tl = open_input(str(SCENE), resolved, fps=15.0, duration_s=0.5)
    silent = Rendered(audio=np.zeros((24000, 2), np.float32), sample_rate=48000, frames=0)
    sc = make_sidecar(resolved, tl, silent, seed=None, subtype="PCM_16")
    assert sc["peak_dbfs"] is None and sc["rms_dbfs"] is None and sc["subtype"] == "PCM_16"
    assert json.loads(json.dumps(sc))["events"] == []


def test_a_stereo_render_records_its_calibration(resolved):
    calib = STEREO / "street_calib.json"
    tl = open_input(str(STEREO / "street_left.png"), resolved, fps=15.0, duration_s=0.2,
                    right=str(STEREO / "street_right.png"), calib=str(calib))
    cal = timeline_calibration(tl)
    written = json.loads(calib.read_text())
    assert cal is not None and cal["image_size"] == written["image_size"]
    assert cal["focal_px"] == pytest.approx(written["focal_px"]) and cal["baseline_m"] == pytest.approx(written["baseline_m"])
    assert render_offline(tl, resolved).sidecar["calibration"] == cal
    assert timeline_calibration(open_input(str(SCENE), resolved)) is None
