"""A broken plug-in installed next to a good one: every built-in command still works, the good
plug-in still renders, and only a preset that needs the broken one fails (exit 2, one line).

Both plug-ins are built from files written here and installed with one pip call into a folder of
their own that reaches the subprocesses through PYTHONPATH (as tests/e2e/test_plugin.py does):
``good-tone`` (a plain tone at the nearest cell's column), ``broken-plug`` whose module imports a
package that does not exist and which also claims the built-in name ``tonal``.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from measure import dominant_freq
from livetools import alsa_null_home, write_scene

ROOT = Path(__file__).resolve().parents[2]
GOOD_PY = """from sonify.encoders import Cues, Encoder, Voice


class GoodTone(Encoder):
    name = "good-tone"
    description = "A 660 Hz tone whenever an obstacle is in view"

    def encode(self, grid, state):
        voices = [Voice("good", 660.0, 0.3, 0.0)] if bool(grid.obstacle.any()) else []
        return Cues(grid.t, voices)
"""
HAS = {"good": ("good-plug", "good_tone", "good-tone = \"good_tone:GoodTone\""),
       "broken": ("broken-plug", "broken_enc", "broken = \"broken_enc:Broken\"\ntonal = \"broken_enc:Broken\"")}
BROKEN_PY = "import no_such_package_for_sonify_tests  # noqa: F401\n\nclass Broken: pass\n"
PRESET = '[preset]\nname = "good-tone"\nencoder = "good-tone"\n'
BROKEN_PRESET = '[preset]\nname = "needs-broken"\nencoder = "broken"\n'


def run(args, env, cwd, timeout=300):
    return subprocess.run([str(a) for a in args], env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def pyproject(dist, module, eps):
    return (f'[build-system]\nrequires = ["setuptools>=61"]\nbuild-backend = "setuptools.build_meta"\n\n'
            f'[project]\nname = "{dist}"\nversion = "0.1.0"\n\n[tool.setuptools]\npy-modules = ["{module}"]\n\n'
            f'[project.entry-points."sonify.encoders"]\n{eps}\n')


@pytest.fixture(scope="module")
def plugged(tmp_path_factory):
    """Environment with both plug-ins on PYTHONPATH (one pip call builds and installs both)."""
    tmp = tmp_path_factory.mktemp("plugins")
    site = tmp / "site"
    srcs = []
    for key, body in (("good", GOOD_PY), ("broken", BROKEN_PY)):
        dist, module, eps = HAS[key]
        src = tmp / dist
        src.mkdir()
        (src / "pyproject.toml").write_text(pyproject(dist, module, eps))
        (src / f"{module}.py").write_text(body)
        srcs.append(src)
    pip = [sys.executable, "-m", "pip", "install", "--no-deps", "--target", site, "--quiet", *srcs]
    env = dict(os.environ)
    r = run(pip[:5] + ["--no-build-isolation"] + pip[5:], env, tmp)
    if r.returncode != 0:
        r = run(pip, env, tmp)
    assert r.returncode == 0, r.stderr[-3000:]
    env["PYTHONPATH"] = os.pathsep.join([str(site), str(ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["JACK_NO_START_SERVER"] = "1"
    work = tmp / "work"
    work.mkdir()
    (work / "good.toml").write_text(PRESET)
    (work / "needs-broken.toml").write_text(BROKEN_PRESET)
    write_scene(work / "scene.toml", duration=1.0)
    return work, env


def sonify(env, cwd, *args):
    return run([sys.executable, "-m", "sonify", *args], env, cwd)


def warnings(stderr):
    return [line for line in stderr.splitlines() if line.startswith("sonify: warning:")]


def test_sonify_encoders_lists_the_builtins_and_the_good_plugin(plugged):
    work, env = plugged
    r = sonify(env, work, "encoders")
    assert r.returncode == 0, r.stderr
    names = [line.split(":")[0] for line in r.stdout.splitlines()]
    assert {"tonal", "nearest", "good-tone"} <= set(names) and "broken" not in names
    assert names.count("tonal") == 1
    w = warnings(r.stderr)
    assert len(w) == 2 and all("broken-plug 0.1.0" in line for line in w), r.stderr
    assert any("'broken'" in line and "no_such_package_for_sonify_tests" in line for line in w)
    assert any("'tonal'" in line and "built-in" in line for line in w)
    assert "Traceback" not in r.stderr


def test_render_with_a_builtin_preset_still_works(plugged, tmp_path):
    work, env = plugged
    r = sonify(env, work, "render", "scene.toml", "-o", tmp_path / "o.wav", "--preset", "visual-system")
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr and len(warnings(r.stderr)) <= 1  # the claim on 'tonal', at most
    side = json.loads((tmp_path / "o.json").read_text())
    assert side["encoder"] == "tonal" and side["encoder_package"]["name"] == "sonify"
    x, _ = sf.read(str(tmp_path / "o.wav"))
    assert np.abs(x).max() > 1e-3


def test_the_good_plugin_still_renders(plugged, tmp_path):
    work, env = plugged
    r = sonify(env, work, "render", "scene.toml", "-o", tmp_path / "g.wav", "--preset", work / "good.toml")
    assert r.returncode == 0, r.stderr
    x, sr = sf.read(str(tmp_path / "g.wav"))
    steady = x[int(0.3 * sr):int(0.9 * sr)]
    assert dominant_freq(steady[:, 0] + steady[:, 1], sr) == pytest.approx(660.0, rel=0.005)
    side = json.loads((tmp_path / "g.json").read_text())
    assert side["encoder"] == "good-tone"
    assert side["encoder_package"] == {"name": "good-plug", "version": "0.1.0"}


def test_only_a_preset_needing_the_broken_plugin_fails_with_one_line(plugged, tmp_path):
    work, env = plugged
    r = sonify(env, work, "render", "scene.toml", "-o", tmp_path / "b.wav", "--preset", work / "needs-broken.toml")
    assert r.returncode == 2
    errors = [line for line in r.stderr.splitlines() if line.startswith("sonify: error:")]
    assert len(errors) == 1 and "'broken'" in errors[0] and "broken-plug 0.1.0" in errors[0], r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "b.wav").exists()


def test_stimuli_still_work(plugged, tmp_path):
    work, env = plugged
    table = tmp_path / "t.csv"
    table.write_text("trial_id,preset,azimuth_deg,elevation_deg,distance_m\na,visual-system,1,0,1\n")
    r = sonify(env, work, "stimuli", table, "-o", tmp_path / "out", "--progress", "none")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out" / "manifest.csv").is_file() and list((tmp_path / "out").glob("*.wav"))


def test_live_on_the_alsa_null_device_still_works(plugged, tmp_path):
    work, env = plugged
    home = alsa_null_home(tmp_path)      # skips without PortAudio
    r = run([sys.executable, "-m", "sonify", "live", "--source", f"scene:{work / 'scene.toml'}", "--device", "default", "--allow-unpaced",
             "--duration", "0.5", "--stats", tmp_path / "st.json"], dict(env, HOME=str(home)), work, timeout=60)
    if r.returncode == 2 and "audio device" in r.stderr:
        pytest.skip(f"no ALSA null device here: {r.stderr.strip()}")
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    assert json.loads((tmp_path / "st.json").read_text())["callbacks"] > 0
