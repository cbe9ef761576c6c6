"""Plug-ins contained (issue 25, item 5): an installed plug-in that raises, returns nothing or the
wrong type, emits a malformed event, changes its input grid, fails in its constructor, or sleeps
past the per-frame budget gives one line naming its distribution and version (exit 2, no
traceback, no file written); live keeps going, warns once and counts the failures.

The plug-ins are one distribution (``hostile-plug 0.3.1``) built from files written here and
installed with one pip call into a folder that reaches the subprocesses through PYTHONPATH, as
tests/e2e/test_plugin.py and test_broken_plugin.py install theirs.
"""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from livetools import alsa_null_home, write_scene

ROOT = Path(__file__).resolve().parents[2]
DIST, VERSION = "hostile-plug", "0.3.1"
HOSTILE_PY = '''import time

import numpy as np

from sonify.encoders import Cues, Encoder, Event, Voice


class _Base(Encoder):
    description = "a test plug-in that breaks the contract"

    def tone(self, grid):
        return Cues(grid.t, [Voice("x", 440.0, 0.2)])


class Raises(_Base):
    name = "raises"

    def encode(self, grid, state):
        if grid.t > 0.2:
            return {}["no such key"]
        return self.tone(grid)


class ReturnsNone(_Base):
    name = "returns-none"

    def encode(self, grid, state):
        return None


class WrongType(_Base):
    name = "wrong-type"

    def encode(self, grid, state):
        return [Voice("x", 440.0, 0.2)]


class WrongShape(_Base):
    name = "wrong-shape"

    def encode(self, grid, state):
        return Cues(grid.t, [], haptic=(0.5, 0.2, 0.1))


class BadEvent(_Base):
    name = "bad-event"

    def encode(self, grid, state):
        return Cues(grid.t, [], None, [Event("hole", grid.t, {"samples": np.zeros(4)})])


class Mutates(_Base):
    name = "mutates"

    def encode(self, grid, state):
        grid.distance.setflags(write=True)
        grid.distance[0, 0] = 0.25
        return self.tone(grid)


class BadInit(_Base):
    name = "bad-init"

    def __init__(self, params=None):
        raise RuntimeError("cannot find my lookup table")

    def encode(self, grid, state):
        return self.tone(grid)


class Sleeps(_Base):
    name = "sleeps"

    def encode(self, grid, state):
        time.sleep(0.3)
        return self.tone(grid)
'''
CLASSES = {"raises": "Raises", "returns-none": "ReturnsNone", "wrong-type": "WrongType",
           "wrong-shape": "WrongShape", "bad-event": "BadEvent", "mutates": "Mutates", "bad-init": "BadInit",
           "sleeps": "Sleeps"}


def run(args, env, cwd, timeout=300):
    return subprocess.run([str(a) for a in args], env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    """(work folder with scene.toml and one NAME.toml preset per plug-in, environment)."""
    tmp = tmp_path_factory.mktemp("hostile")
    src, site = tmp / DIST, tmp / "site"
    src.mkdir()
    eps = "\n".join(f'{n} = "hostile_enc:{c}"' for n, c in CLASSES.items())
    (src / "pyproject.toml").write_text(
        f'[build-system]\nrequires = ["setuptools>=61"]\nbuild-backend = "setuptools.build_meta"\n\n'
        f'[project]\nname = "{DIST}"\nversion = "{VERSION}"\n\n[tool.setuptools]\npy-modules = ["hostile_enc"]\n\n'
        f'[project.entry-points."sonify.encoders"]\n{eps}\n')
    (src / "hostile_enc.py").write_text(HOSTILE_PY)
    env = dict(os.environ)
    pip = [sys.executable, "-m", "pip", "install", "--no-deps", "--target", site, "--quiet"]
    r = run(pip + ["--no-build-isolation", src], env, tmp)
    if r.returncode != 0:
        r = run(pip + [src], env, tmp)
    assert r.returncode == 0, r.stderr[-3000:]
    env["PYTHONPATH"] = os.pathsep.join([str(site), str(ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["JACK_NO_START_SERVER"] = "1"
    work = tmp / "work"
    work.mkdir()
    for n in CLASSES:
        (work / f"{n}.toml").write_text(f'[preset]\nname = "{n}"\nencoder = "{n}"\n')
    write_scene(work / "scene.toml", duration=1.0)
    return work, env


def sonify(env, cwd, *args, timeout=300):
    return run([sys.executable, "-m", "sonify", *args], env, cwd, timeout=timeout)


def one_line(r) -> str:
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr and "a bug in sonify" not in r.stderr
    return lines[0]


@pytest.mark.parametrize("name, broke", [
    ("raises", "raised KeyError: 'no such key' on the frame at t = 0.2"),
    ("returns-none", "returned None instead of a Cues on the frame at t = 0.000 s"),
    ("wrong-type", "returned a list instead of a Cues"),
    ("wrong-shape", "returned a haptic of type tuple, not a HapticFrame or None"),
    ("bad-event", "emitted the event 'hole' with data that is not JSON"),
    ("mutates", "changed its input grid on the frame at t = 0.000 s"),
    ("bad-init", "failed in its constructor: it raised RuntimeError: cannot find my lookup table"),
])
def test_a_broken_plugin_is_one_line_naming_its_distribution(hostile, tmp_path, name, broke):
    work, env = hostile
    r = sonify(env, work, "render", "scene.toml", "-o", tmp_path / "o.wav", "--preset", work / f"{name}.toml",
               "--png", tmp_path / "o.png")
    assert r.returncode == 2, r.stderr
    line = one_line(r)
    assert line.startswith(f"sonify: error: encoder '{name}' from plug-in {DIST} {VERSION} "), line
    assert broke in line and f"report it to the authors of {DIST}" in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no WAV, sidecar, picture nor temporary


def test_a_sleeping_plugin_is_stopped_by_the_budget(hostile, tmp_path):
    work, env = hostile
    scene = write_scene(tmp_path / "long.toml", duration=120.0)  # 1800 frames: 9 minutes at 0.3 s each
    t0 = time.monotonic()
    r = sonify(env, work, "render", scene, "-o", tmp_path / "o.wav", "--preset", work / "sleeps.toml",
               "--encoder-budget-ms", "50", timeout=120)
    took = time.monotonic() - t0
    assert r.returncode == 2, r.stderr
    line = one_line(r)
    assert line.startswith(f"sonify: error: encoder 'sleeps' from plug-in {DIST} {VERSION} took "), line
    ms = float(line.split(" took ")[1].split(" ms")[0])
    assert ms >= 290 and "over the budget of 50 ms per frame (--encoder-budget-ms)" in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.toml"]
    assert took < 60  # a generous bound on the refusal: the whole render would take 9 minutes


def test_the_budget_option_is_checked(hostile, tmp_path):
    work, env = hostile
    r = sonify(env, work, "render", "scene.toml", "-o", tmp_path / "o.wav", "--encoder-budget-ms", "0")
    assert r.returncode == 2 and "--encoder-budget-ms '0': must be a number of milliseconds > 0" in one_line(r)


def test_stimuli_name_the_plugin_for_each_trial(hostile, tmp_path):
    work, env = hostile
    table = tmp_path / "t.csv"
    table.write_text(f"trial_id,scene,preset,duration_s\na,{work / 'scene.toml'},{work / 'mutates.toml'},0.5\n")
    out = tmp_path / "out"
    r = sonify(env, work, "stimuli", table, "-o", out, "--progress", "none")
    assert r.returncode == 2, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert "Traceback" not in r.stderr and "a bug in sonify" not in r.stderr
    assert f"encoder 'mutates' from plug-in {DIST} {VERSION} changed its input grid" in last, r.stderr
    assert not list(out.glob("a.*"))


def test_live_keeps_playing_warns_once_and_counts(hostile, tmp_path):
    work, env = hostile
    home = alsa_null_home(tmp_path)      # skips without PortAudio
    scene = write_scene(tmp_path / "scene.toml", duration=1.0)
    r = sonify({**env, "HOME": str(home)}, work, "live", "--source", f"scene:{scene}", "--device", "default", "--allow-unpaced",
               "--preset", work / "raises.toml", "--duration", "0.6", "--stats", tmp_path / "st.json", timeout=60)
    if r.returncode == 2 and "audio device" in r.stderr:
        pytest.skip(f"no ALSA null device here: {r.stderr.strip()}")
    assert r.returncode == 0, r.stderr
    warned = [line for line in r.stderr.splitlines() if "encoder 'raises'" in line]
    assert len(warned) == 1 and warned[0].startswith(f"sonify: warning: encoder 'raises' from plug-in {DIST}"), r.stderr
    assert "Traceback" not in r.stderr
    stats = json.loads((tmp_path / "st.json").read_text())
    assert stats["errors"]["encoder"] >= 1 and stats["frames"]["applied"] >= 1   # the good frames sounded
    assert f"encoder failed on {stats['errors']['encoder']} frames" in r.stdout
