"""Presets shipped by a plug-in through the ``sonify.presets`` entry point: the distribution's
files are taken verbatim from docs/encoders.md (plus, in the test's copy, three entry points that
must be skipped), built and installed with pip into a folder of their own (as tests/e2e/
test_plugin.py does), then selected by name, listed with their distribution and rendered."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "encoders.md"
FILES = ("pyproject.toml", "street_presets/__init__.py", "street_presets/calm_street.toml")
#: entry points the test's copy adds: a shipped preset's name, a file that is not there, a bad value
BROKEN = ('scan = "street_presets:calm_street.toml"\nmissing-file = "street_presets:nope.toml"\n'
          'no-file = "street_presets"\n')
SCENE = """[scene]
name = "a pole ahead"
duration_s = 1.0

[[object]]
kind = "pole"
x_m = 0.3
y_m = 2.0
radius_m = 0.1
height_m = 2.0
"""


def run(args, env, cwd, timeout=300):
    return subprocess.run([str(a) for a in args], env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def doc_files() -> dict[str, str]:
    text = DOC.read_text()
    found = re.findall(r"<!-- preset-file: (\S+) -->\n```\w*\n(.*?)\n```", text, flags=re.S)
    return {name: body + "\n" for name, body in found}


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(a work folder without the distribution's sources, environment with it on PYTHONPATH)."""
    tmp = tmp_path_factory.mktemp("presets")
    src, site = tmp / "src", tmp / "site"
    files = doc_files()
    assert set(FILES) <= set(files), f"docs/encoders.md lacks {set(FILES) - set(files)}"
    for name in FILES:
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        (src / name).write_text(files[name] + (BROKEN if name == "pyproject.toml" else ""))
    pip = [sys.executable, "-m", "pip", "install", "--no-deps", "--target", site, "--quiet", src]
    env = dict(os.environ)
    r = run(pip[:5] + ["--no-build-isolation"] + pip[5:], env, tmp)
    if r.returncode != 0:
        r = run(pip, env, tmp)
    assert r.returncode == 0, r.stderr[-3000:]
    assert (site / "street_presets" / "calm_street.toml").is_file()
    env["PYTHONPATH"] = os.pathsep.join([str(site)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    work = tmp / "work"
    work.mkdir()
    (work / "scene.toml").write_text(SCENE)
    return work, env


def test_the_document_names_a_file_inside_the_package():
    files = doc_files()
    assert set(FILES) <= set(files)
    entry = re.search(r'\[project.entry-points."sonify.presets"\]\n(\S+) = "(\w+):(\w+\.toml)"', files["pyproject.toml"])
    assert entry and entry.groups() == ("calm-street", "street_presets", "calm_street.toml")
    assert "name =" not in files["street_presets/calm_street.toml"].split("[encoder]")[0]   # takes the entry point's


def test_presets_list_shows_the_plugins_preset_with_its_distribution_after_the_shipped_ones(installed):
    work, env = installed
    r = run([sys.executable, "-m", "sonify", "presets", "list"], env, work)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[-1] == ("calm-street: The nearest obstacle in the walking corridor, up to 3 m, quieter "
                         "(encoder nearest; from plug-in sonify-street-presets 0.1.0)"), r.stdout
    assert [ln.split(":")[0] for ln in lines].count("scan") == 1            # the shipped scan, not the plug-in's
    warnings = r.stderr.splitlines()
    assert len(warnings) == 3 and all(w.startswith("sonify: warning: plug-in preset ") for w in warnings), r.stderr
    assert any("'scan'" in w and "sonify-street-presets 0.1.0" in w and "shipped presets" in w for w in warnings)
    assert any("'missing-file'" in w and "nope.toml is not in 'street_presets'" in w for w in warnings)
    assert any("'no-file'" in w and "is not 'package:FILE.toml'" in w for w in warnings)
    r = run([sys.executable, "-m", "sonify", "presets", "list"], dict(os.environ), work)
    assert r.returncode == 0 and "calm-street" not in r.stdout            # installed only where PYTHONPATH says


def test_preset_name_renders_with_the_plugins_preset_and_the_sidecar_names_it(installed):
    work, env = installed
    r = run([sys.executable, "-m", "sonify", "render", "scene.toml", "-o", "out.wav", "--preset", "calm-street",
             "--set", "encoder.rate_far_hz=2"], env, work)
    assert r.returncode == 0, r.stderr[-3000:]
    side = json.loads((work / "out.json").read_text())
    pre = side["preset"]
    assert (pre["name"], pre["encoder"], pre["package"]) == ("calm-street", "nearest",
                                                              {"name": "sonify-street-presets", "version": "0.1.0"})
    assert pre["parameters"]["encoder"]["max_distance_m"] == 3.0 and pre["parameters"]["audio"]["master_gain_db"] == -18.0
    assert pre["parameters"]["encoder"]["rate_far_hz"] == 2.0
    assert "plug-in preset from sonify-street-presets 0.1.0" in pre["origin"]
    r = run([sys.executable, "-m", "sonify", "presets", "show", "calm-street"], env, work)
    assert r.returncode == 0 and "max_distance_m = 3" in r.stdout, r.stdout + r.stderr


def test_a_skipped_name_fails_only_when_asked_for_with_its_reason(installed):
    work, env = installed
    r = run([sys.executable, "-m", "sonify", "render", "scene.toml", "-o", "bad.wav", "--preset", "missing-file"],
            env, work)
    assert r.returncode == 2 and not (work / "bad.wav").exists()
    assert r.stderr == ("sonify: error: plug-in preset 'missing-file' (street_presets:nope.toml) from distribution "
                        "sonify-street-presets 0.1.0 cannot be used: nope.toml is not in 'street_presets' "
                        "(ship it as package data)\n"), r.stderr
    r = run([sys.executable, "-m", "sonify", "render", "scene.toml", "-o", "s.wav", "--preset", "scan",
             "--duration", "0.5"], env, work)
    assert r.returncode == 0 and json.loads((work / "s.json").read_text())["preset"]["origin"] == "scan"
    assert "package" not in json.loads((work / "s.json").read_text())["preset"]
