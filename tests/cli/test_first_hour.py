"""A newcomer's first hour (issue 24): ``python -m sonify`` from any folder, a hint for a misspelt
name, every option's help with its default, one frame-rate default, the [[modifier]] tables in
``presets show``."""

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

import sonify.inputs.timeline as timeline
import sonify.live.sources as sources
from sonify.cli.main import build_parser

ROOT = Path(__file__).resolve().parents[2]


def python_m_sonify(cwd, *args):
    return subprocess.run([sys.executable, "-m", "sonify", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=120)


@pytest.mark.parametrize("shadow", ["clone", "empty folder"])
def test_python_m_sonify_works_beside_a_folder_named_sonify(tmp_path, shadow):
    """Python puts the current folder first on sys.path, so a folder named sonify there (the clone
    itself, seen from the folder above it) is imported as a namespace package in place of sonify."""
    if shadow == "clone":
        (tmp_path / "sonify").symlink_to(ROOT, target_is_directory=True)
    else:
        (tmp_path / "sonify").mkdir()
    r = python_m_sonify(tmp_path, "--version")
    assert (r.returncode, r.stdout.strip(), r.stderr) == (0, "sonify 0.1.0", "")
    r = python_m_sonify(tmp_path, "presets", "show", "flashlight")
    assert r.returncode == 0 and r.stdout.startswith("preset flashlight"), r.stderr
    r = python_m_sonify(tmp_path, "rendr")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "did you mean 'render'?" in r.stderr


def parsers(parser, name="sonify"):
    """(command line, parser) of sonify and every command and sub-action."""
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub, p in action.choices.items():
                yield from parsers(p, f"{name} {sub}")


def options():
    skip = (argparse._HelpAction, argparse._VersionAction, argparse._SubParsersAction)
    for name, p in parsers(build_parser()):
        for a in p._actions:
            if not isinstance(a, skip):
                yield name, p, a


def test_the_walk_sees_every_command():
    names = {name for name, _ in parsers(build_parser())}
    assert {"sonify render", "sonify live", "sonify bench", "sonify trials make", "sonify trials check"} <= names
    assert sum(1 for _ in options()) > 80


def test_every_option_has_help_and_states_its_default():
    """A default that is not 'nothing' (None, off, an empty list) is stated in the help as the
    value itself (``%(default)s`` or written out), so ``--help`` tells what happens untouched."""
    missing, silent = [], []
    for name, p, a in options():
        flag = f"{name} {'/'.join(a.option_strings) or a.dest}"
        if not (a.help and a.help.strip()):
            missing.append(flag)
            continue
        if a.default in (None, False, [], argparse.SUPPRESS):
            continue
        text = p._get_formatter()._expand_help(a)
        forms = {str(a.default)} | ({format(a.default, "g")} if isinstance(a.default, float) else set())
        if "default" not in text or not any(f in text for f in forms):
            silent.append(f"{flag} (default {a.default!r}): {text}")
    assert not missing, "options without help: " + ", ".join(missing)
    assert not silent, "help that does not state the default: " + "; ".join(silent)


def test_render_grid_and_live_share_one_frame_rate_default():
    fps = {cmd: build_parser().parse_args(argv).fps for cmd, argv in [
        ("render", ["render", "x.toml", "-o", "x.wav"]), ("grid", ["grid", "x.toml", "-o", "x.npz"]),
        ("live", ["live", "--source", "scene:x.toml"])]}
    assert set(fps.values()) == {15.0} == {timeline.DEFAULT_FPS, sources.DEFAULT_FPS}, fps
    assert "--fps`, default 15" in (ROOT / "README.md").read_text()


@pytest.mark.parametrize("args, hint", [
    (["render", "samples/scenes/street.toml", "-o", "{d}/a.wav", "--set", "audio.celing_dbfs=0"],
     "unknown key 'celing_dbfs' (did you mean 'ceiling_dbfs'?)"),
    (["render", "samples/scenes/street.toml", "-o", "{d}/a.wav", "--set", "adio.pan_law=linear"],
     "unknown section 'adio' (did you mean 'audio'?)"),
    (["render", "samples/scenes/street.toml", "-o", "{d}/a.wav", "--preset", "visual-sytem"],
     "unknown preset 'visual-sytem' (did you mean 'visual-system'?)"),
    (["presets", "show", "varde-blet"], "did you mean 'varde-belt'?"),
    (["render", "samples/scenes/street.toml", "-o", "{d}/a.wav", "--set", "preset.encoder=tonl"],
     "unknown encoder 'tonl' (did you mean 'tonal'?)"),
    (["rendr", "x.toml"], "invalid choice: 'rendr' (did you mean 'render'?)"),
    (["presets", "shwo", "default"], "invalid choice: 'shwo' (did you mean 'show'?)"),
    (["render", "x.toml", "-o", "{d}/a.wav", "--subtype", "pcm_24"], "(did you mean 'PCM_24'?)"),
])
def test_a_misspelt_name_gets_the_nearest_one(run_cli, tmp_path, capsys, args, hint):
    args = [a.replace("{d}", str(tmp_path)) for a in args]
    try:
        code, _, err = run_cli(*args)
    except SystemExit as e:  # argparse's own refusals exit from the parser
        code, err = e.code, capsys.readouterr().err
    assert code == 2 and hint in err and len(err.splitlines()) == 1, err
    assert not any(tmp_path.iterdir())


def test_no_hint_when_nothing_is_close(run_cli):
    code, _, err = run_cli("presets", "show", "xyzzy")
    assert code == 2 and "did you mean" not in err and "shipped presets: " in err


def test_presets_show_prints_the_modifier_tables(run_cli):
    code, out, _ = run_cli("presets", "show", "flashlight")
    lines = out.splitlines()
    at = lines.index("[[modifier]] 1 of 1 (--set modifier.1.KEY=VALUE)")
    assert lines[at + 1].startswith('  name = "flashlight"  (')
    assert lines[at + 2].startswith("  width_deg = 30.0  (a number in degrees; > 0 and <= 180")
    assert lines[:at].count("[encoder]") == 1  # after the other tables
    code, out, _ = run_cli("presets", "show", "visual-system")
    assert code == 0 and out.splitlines()[-1] == "[[modifier]]: none (the encoder sees the whole grid)"


def test_presets_show_reflects_a_files_modifier_chain(run_cli, tmp_path):
    p = tmp_path / "two.toml"
    p.write_text('[preset]\nname = "two"\nencoder = "tonal"\n\n[[modifier]]\nname = "max-range"\ndistance_m = 2.5\n\n'
                 '[[modifier]]\nname = "frontal-selector"\n')
    code, out, err = run_cli("presets", "show", p)
    assert code == 0, err
    lines = out.splitlines()
    assert "[[modifier]] 1 of 2 (--set modifier.1.KEY=VALUE)" in lines and "  distance_m = 2.5  (" in out
    first = next(i for i, line in enumerate(lines) if line.startswith('  name = "max-range"  ('))
    assert lines.index("[[modifier]] 2 of 2 (--set modifier.2.KEY=VALUE)") > first  # in the order they apply
    assert "  ahead_deg = 5.0  (" in out


def test_demo_refuses_a_wav_as_its_folder(run_cli, tmp_path):
    code, _, err = run_cli("demo", "-o", tmp_path / "x.wav")
    assert code == 2 and "names a folder" in err and not (tmp_path / "x.wav").exists()
