"""sonify.api: the Python API renders what `sonify render` renders (the same samples, belt
schedule, events and sidecar), from paths, grids and lists of grids; the examples run."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from sonify import api
from sonify.cli.main import main
from sonify.errors import ParameterError
from sonify.grid import DepthGrid, save_grids

ROOT = Path(__file__).resolve().parents[1]


def cli(*argv):
    assert main([str(a) for a in argv]) == 0


def test_the_demo_street_renders_to_the_samples_sonify_render_writes(tmp_path):
    scene = api.demo_scene()
    assert scene.is_file() and scene.name == "demo-street.toml"
    cli("render", scene, "-o", tmp_path / "cli.wav")
    wav, sr = sf.read(str(tmp_path / "cli.wav"), dtype="float32", always_2d=True)
    r = api.render(scene)
    assert r.audio.dtype == np.float32 and r.audio.shape == wav.shape and r.sample_rate == sr
    assert np.abs(r.audio).max() > 0.01                            # not two silences
    assert float(np.max(np.abs(r.audio - wav))) == 0.0
    side = json.loads((tmp_path / "cli.json").read_text())
    assert r.sidecar == side and r.events == side["events"]
    assert r.belt is None                                           # visual-system drives no belt
    assert r.resolved.preset.name == "visual-system"


def test_a_belt_preset_with_an_override_gives_the_clis_belt_schedule_and_samples(tmp_path):
    scene, sets = api.demo_scene(), ["encoder.no_free_path_m=2.0", "audio.master_gain_db=-6"]
    cli("render", scene, "-o", tmp_path / "b.wav", "--preset", "varde-belt", *sum([["--set", s] for s in sets], []),
        "--belt", tmp_path / "b.belt.csv", "--duration", 6)
    r = api.render(scene, "varde-belt", sets, duration=6)
    assert r.belt is not None and r.belt.motors > 0 and len(r.belt) > 4
    assert r.belt.csv_text() == (tmp_path / "b.belt.csv").read_text()
    wav, _ = sf.read(str(tmp_path / "b.wav"), dtype="float32", always_2d=True)
    assert float(np.max(np.abs(r.audio - wav))) == 0.0
    assert [e["name"] for e in r.events] and r.events == json.loads((tmp_path / "b.json").read_text())["events"]
    assert r.sidecar["preset"]["overrides"] == sets


def _approach(n=20, fps=15.0):
    out = []
    for i in range(n):
        d = np.full((15, 16), np.inf, np.float32)
        d[:, 4:12] = 4.0 - 3.0 * i / (n - 1)
        d[0, 5] = np.nan
        out.append(DepthGrid(d, np.where(np.isnan(d), 0, 1).astype(np.float32), 60.0, 45.0, t=i / fps))
    return out


def test_grids_in_memory_render_as_their_grid_file_does(tmp_path):
    grids = _approach()
    save_grids(tmp_path / "seq.npz", grids)
    cli("render", tmp_path / "seq.npz", "-o", tmp_path / "seq.wav", "--preset", "scan")
    wav, _ = sf.read(str(tmp_path / "seq.wav"), dtype="float32", always_2d=True)
    r = api.render(grids, "scan")
    assert np.abs(wav).max() > 0.01 and float(np.max(np.abs(r.audio - wav))) == 0.0
    assert r.sidecar["input"]["kind"] == "grids" and r.sidecar["input"]["frames"] == 20
    # one grid is held and re-timed at fps, as a single-grid file is
    grids[5].save(tmp_path / "one.npz")
    cli("render", tmp_path / "one.npz", "-o", tmp_path / "one.wav", "--fps", 10, "--duration", 1.5)
    one, _ = sf.read(str(tmp_path / "one.wav"), dtype="float32", always_2d=True)
    assert float(np.max(np.abs(api.render(grids[5], fps=10, duration=1.5).audio - one))) == 0.0


def test_encoder_runs_with_its_defaults_and_no_preset_file(tmp_path):
    cli("render", api.demo_scene(), "-o", tmp_path / "e.wav", "--encoder", "nearest", "--duration", 2)
    wav, _ = sf.read(str(tmp_path / "e.wav"), dtype="float32", always_2d=True)
    r = api.render(api.demo_scene(), encoder="nearest", duration=2)
    assert float(np.max(np.abs(r.audio - wav))) == 0.0
    side = json.loads((tmp_path / "e.json").read_text())
    assert side["encoder"] == "nearest" and side["preset"]["origin"] == "--encoder nearest"
    from sonify.encoders import get
    from sonify.params import to_table

    assert side["preset"]["parameters"]["encoder"] == to_table(get("nearest").Params())


@pytest.mark.parametrize("call, message", [
    (lambda: api.render(api.demo_scene(), "no-such-preset"), "unknown preset 'no-such-preset'"),
    (lambda: api.render(api.demo_scene(), "scan", encoder="tonal"), "not both"),
    (lambda: api.render(api.demo_scene(), encoder="no-such"), "unknown encoder 'no-such'"),
    (lambda: api.render(api.demo_scene(), overrides="encoder.nope=1"), "unknown key 'nope'"),
    (lambda: api.render(_approach()[::-1]), "increase strictly"),
    (lambda: api.render([]), "empty list"),
    (lambda: api.render(42), "cannot render a int"),
    (lambda: api.render(_approach()[0], fps=0), "--fps 0.0 is not allowed"),
])
def test_mistakes_are_one_line_errors(call, message):
    with pytest.raises(ParameterError, match=message) as e:
        call()
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("example, outputs", [("render_scene.py", ("street.wav", "street.belt.csv")),
                                               ("render_grid.py", ("approach.wav",))])
def test_the_examples_run_and_write_what_they_say(tmp_path, example, outputs):
    r = subprocess.run([sys.executable, str(ROOT / "examples" / example), str(tmp_path)], capture_output=True,
                       text=True, timeout=300, cwd=tmp_path, env=dict(os.environ))
    assert r.returncode == 0, r.stderr[-3000:]
    for name in outputs:
        assert (tmp_path / name).stat().st_size > 200
    if example == "render_scene.py":
        wav, _ = sf.read(str(tmp_path / "street.wav"), dtype="float32", always_2d=True)
        assert float(np.max(np.abs(api.render(api.demo_scene()).audio - wav))) == 0.0
        assert "belt: 4 motors" in r.stdout
    else:
        levels = [float(x) for x in r.stdout.split("rms per half second:")[1].split()]
        assert len(levels) == 6 and all(b > a for a, b in zip(levels, levels[1:]))   # nearer is louder


def test_set_preset_encoder_swaps_the_encoder_from_its_defaults(tmp_path, capsys):
    """The preset's own [encoder] table was written for its encoder: --set preset.encoder=NAME
    starts NAME from its defaults (and the encoder.* sets given with it), in any order."""
    from sonify.encoders import get
    from sonify.params import to_table
    from sonify.preset import load_preset

    base = load_preset("visual-system")
    assert "a4_hz" in base.tables["encoder"]                       # a tonal key, unknown to varde-belt
    for sets in (["preset.encoder=varde-belt", "encoder.motors=4"], ["encoder.motors=4", "preset.encoder=varde-belt"]):
        pre = base.with_overrides(sets)
        assert pre.encoder == "varde-belt" and pre.tables["encoder"] == {"motors": 4} and pre.overrides == sets
        r = api.resolve_preset("visual-system", sets)
        assert to_table(r.encoder.params) == {**to_table(get("varde-belt").Params()), "motors": 4}
    same = base.with_overrides(["preset.encoder=tonal", "encoder.octave_low=3"])
    assert same.tables["encoder"] == {**base.tables["encoder"], "octave_low": 3}   # the same encoder keeps its table
    assert main(["render", str(api.demo_scene()), "-o", str(tmp_path / "v.wav"), "--duration", "1",
                 "--set", "preset.encoder=varde-belt", "--belt", str(tmp_path / "v.belt.csv")]) == 0
    assert (tmp_path / "v.belt.csv").read_text().startswith("t_s,motor,duty\n")


def test_encoder_and_preset_together_is_one_line_and_exit_2(tmp_path, capsys):
    code = main(["render", str(api.demo_scene()), "-o", str(tmp_path / "x.wav"), "--preset", "scan",
                 "--encoder", "tonal"])
    err = capsys.readouterr().err
    assert code == 2 and err == "sonify: error: give --preset scan or --encoder tonal, not both\n"
    assert not (tmp_path / "x.wav").exists()
