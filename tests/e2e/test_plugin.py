"""A plug-in written from docs/encoders.md alone: its files are taken verbatim from the document,
built and installed with pip into a folder of their own, found through the ``sonify.encoders``
entry point, used through a preset file by ``sonify render``, and checked with check_encoder.

Installing: ``pip install --no-deps --no-build-isolation --target DIR`` is tried first (offline,
with the environment's own setuptools); where that setuptools cannot build a wheel on its own
(older than 70.1 and no ``wheel`` package, as on this machine), pip's default build isolation is
used, which takes setuptools and wheel from pip's configured indexes. The plug-in goes to
``--target`` and reaches the subprocesses through PYTHONPATH, so the test environment is left as
it was.
"""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from measure import dominant_freq

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "encoders.md"
FILES = ("pyproject.toml", "nearest_tone.py", "nearest-tone.toml", "test_nearest_tone.py")
SCENE = """[scene]
name = "a pole ahead-right"
duration_s = 1.5

[camera]
height_m = 1.2
pitch_deg = 10.0

[[object]]
kind = "pole"
x_m = 0.6
y_m = 2.0
radius_m = 0.1
height_m = 2.0
"""


def doc_files() -> dict[str, str]:
    """The fenced blocks of docs/encoders.md marked ``<!-- file: NAME -->``."""
    text = DOC.read_text()
    found = re.findall(r"<!-- file: (\S+) -->\n```\w*\n(.*?)\n```", text, flags=re.S)
    return {name: body + "\n" for name, body in found}


def run(args, env, cwd, timeout=300):
    return subprocess.run([str(a) for a in args], env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(plug-in folder, environment with the installed plug-in on PYTHONPATH)."""
    tmp = tmp_path_factory.mktemp("plugin")
    src, site = tmp / "src", tmp / "site"
    src.mkdir()
    files = doc_files()
    assert set(FILES) <= set(files), f"docs/encoders.md lacks {set(FILES) - set(files)}"
    for name in FILES:
        (src / name).write_text(files[name])
    pip = [sys.executable, "-m", "pip", "install", "--no-deps", "--target", site, "--quiet", src]
    env = dict(os.environ)
    r = run(pip[:5] + ["--no-build-isolation"] + pip[5:], env, tmp)
    if r.returncode != 0:
        r = run(pip, env, tmp)
    assert r.returncode == 0, r.stderr[-3000:]
    assert (site / "nearest_tone.py").exists()
    env["PYTHONPATH"] = os.pathsep.join([str(site)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    # run everything from a folder holding only the plug-in's test and preset, so the plug-in can
    # only come from the install (the build leaves its metadata in the source folder)
    work = tmp / "work"
    work.mkdir()
    for name in ("nearest-tone.toml", "test_nearest_tone.py"):
        (work / name).write_text(files[name])
    return work, env


def test_the_document_holds_the_whole_plugin():
    files = doc_files()
    assert set(FILES) <= set(files)
    assert '[project.entry-points."sonify.encoders"]' in files["pyproject.toml"]
    assert 'encoder = "nearest-tone"' in files["nearest-tone.toml"]
    # the plug-in imports only the one public place (and numpy): what the document promises suffices
    imports = re.findall(r"^(?:from|import) (\S+)", files["nearest_tone.py"], flags=re.M)
    assert set(imports) == {"__future__", "dataclasses", "numpy", "sonify.encoders"}


def test_the_entry_point_registers_the_plugin(installed):
    src, env = installed
    r = run([sys.executable, "-m", "sonify", "encoders"], env, src)
    assert r.returncode == 0, r.stderr
    assert re.search(r"nearest-tone\b.*nearest obstacle", r.stdout), r.stdout
    r = run([sys.executable, "-m", "sonify", "encoders"], dict(os.environ), src)
    assert r.returncode == 0 and "tonal" in r.stdout
    assert "nearest-tone" not in r.stdout            # installed only where PYTHONPATH says


def test_the_plugin_passes_check_encoder_as_registered_and_its_own_tests(installed):
    src, env = installed
    code = ("from sonify.encoders import get\nfrom sonify.testing import check_encoder\n"
            "cls = get('nearest-tone')\nassert cls.__module__ == 'nearest_tone', cls.__module__\n"
            "print(check_encoder(cls))\n")
    r = run([sys.executable, "-c", code], env, src)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "nearest-tone:" in r.stdout and "very_near" in r.stdout
    r = run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_nearest_tone.py"], env, src)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "2 passed" in r.stdout


def test_a_preset_file_renders_the_plugins_tone(installed, tmp_path):
    src, env = installed
    (tmp_path / "scene.toml").write_text(SCENE)
    out = tmp_path / "out.wav"
    r = run([sys.executable, "-m", "sonify", "render", "scene.toml", "-o", out, "--preset",
             src / "nearest-tone.toml"], env, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    audio, sr = sf.read(str(out))
    steady = audio[int(0.3 * sr):]
    assert dominant_freq(steady[:, 0] + steady[:, 1], sr) == pytest.approx(700.0, rel=0.005)  # the preset's freq_hz
    left, right = (float(np.sqrt(np.mean(steady[:, c] ** 2))) for c in (0, 1))
    assert right > 1.5 * left                        # the pole is ahead-right
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["encoder"] == "nearest-tone"
    assert side["preset"]["parameters"]["encoder"]["freq_hz"] == 700.0
    assert side["preset"]["parameters"]["encoder"]["far_m"] == 5.0


def test_a_misspelt_key_for_the_plugin_is_one_line_and_exit_2(installed, tmp_path):
    src, env = installed
    (tmp_path / "scene.toml").write_text(SCENE)
    r = run([sys.executable, "-m", "sonify", "render", "scene.toml", "-o", "out.wav", "--preset",
             src / "nearest-tone.toml", "--set", "encoder.freq=880"], env, tmp_path)
    assert r.returncode == 2
    assert "unknown key 'freq'" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "out.wav").exists()


def test_the_documents_sonify_commands_run_as_written(installed):
    """docs/encoders.md's `sonify ...` lines ("Install and use it"), run by a shell in the plug-in's
    folder, with scene.toml a copy of samples/scenes/street.toml as the document says."""
    from doctools import doc_commands

    work, env = installed
    commands = [c for _, c in doc_commands(DOC.read_text())]
    assert commands == ["sonify encoders", "sonify render scene.toml -o out.wav --preset nearest-tone.toml"]
    assert "a copy of sonify's `samples/scenes/street.toml`" in DOC.read_text()
    (work / "scene.toml").write_text((ROOT / "samples" / "scenes" / "street.toml").read_text())
    outs = []
    for command in commands:
        r = subprocess.run(command, shell=True, cwd=work, env=env, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, f"{command}: {r.stderr[-3000:]}"
        outs.append(r.stdout)
    assert re.search(r"^\s*nearest-tone\b", outs[0], flags=re.M), outs[0]   # "lists nearest-tone"
    side = json.loads((work / "out.json").read_text())
    assert side["encoder"] == "nearest-tone" and (work / "out.wav").is_file()
