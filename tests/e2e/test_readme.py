"""README.md starts with the two commands that work on a fresh machine; keep them true. And every
`sonify ...` example in README.md's and docs/*.md's command blocks (indented or fenced) runs as
written, in a scratch folder holding a link to samples/, in the document's order (an example may
use what an earlier one wrote, e.g. CALIB.json). The exceptions, each still checked:

- hardware (a camera, a MIDI port, a belt on a serial port or GPIO pins): the arguments parse,
  a camera names --calib (a file an earlier example writes) and the text names the extra to install;
- `sonify live` on a scene, or --list-devices: run on ALSA's null device with `--device default
  --allow-unpaced --duration 1` added (skipped, saying why, without PortAudio or the null device);
- `sonify bench` (about 8 minutes): the arguments parse;
- docs/encoders.md's plug-in block: run by tests/e2e/test_plugin.py, with the plug-in installed.
"""

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from doctools import doc_commands
from livetools import alsa_null_home

ROOT = Path(__file__).resolve().parents[2]


def first_commands():
    lines = [line.strip() for line in (ROOT / "README.md").read_text().splitlines()[:2]]
    return lines


def test_readme_starts_with_demo_and_test_commands():
    demo, tests = first_commands()
    assert "sonify demo" in demo and "pytest" in tests


def test_ci_runs_the_readme_test_command():
    _, tests = first_commands()
    test_command = tests.split("&&")[-1].strip()
    assert f"python3 -m {test_command.split('python -m ', 1)[1]}" in (ROOT / ".ci" / "run").read_text()


def test_readme_demo_command_works(tmp_path):
    demo, _ = first_commands()
    command = shlex.split(demo.split("&&")[-1])  # the install step is what CI already did
    r = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = tmp_path / command[command.index("-o") + 1]
    assert {p.name for p in out.iterdir()} >= {"demo.wav", "demo.json", "demo.png"}


DOCS = ["README.md", *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md"))]
#: what a hardware example names: a camera, a MIDI port, a belt driver
HARDWARE = ("camera:", "--midi", "--list-midi", "--belt-out")
#: sources that run the stereo front end, so they need a calibration
STEREO_SOURCES = ("camera:", "video:", "pairs:")
#: the extra a MIDI remote needs, as the text may name it
LIVE_EXTRA = ('.[live]"', "sonify[live]")
#: added to a `sonify live` scene example so it runs on ALSA's null device, briefly
NULL_DEVICE = ["--device", "default", "--allow-unpaced", "--duration", "1"]


def kind(doc: str, command: str) -> str:
    """How a test runs it: 'run' (as written), 'live' (on the null device), 'hardware', 'slow'
    (parsed only) or 'plugin' (tests/e2e/test_plugin.py)."""
    if doc == "docs/encoders.md":
        return "plugin"
    if any(h in command for h in HARDWARE):
        return "hardware"
    if command.startswith("sonify bench"):
        return "slow"
    if command.startswith("sonify live"):
        return "live"
    return "run"


def examples(doc: str) -> list[tuple[int, str, str]]:
    """(line, command, kind) of a document's examples; a chain `a && b` is one command (of the
    kind of its most demanding part)."""
    return [(n, c, kind(doc, c)) for n, c in doc_commands((ROOT / doc).read_text())]


def parts(command: str) -> list[list[str]]:
    return [shlex.split(p) for p in command.split("&&")]


def sections(text: str) -> list[tuple[int, int]]:
    """(first, last) line numbers of each `#` section of a markdown text."""
    heads = [n for n, line in enumerate(text.splitlines(), 1) if line.startswith("#")] or [1]
    ends = heads[1:] + [len(text.splitlines()) + 1]
    return [(a, b - 1) for a, b in zip([1] + heads[1:], ends)]


def section_of(text: str, line: int) -> str:
    lines = text.splitlines()
    a, b = next((a, b) for a, b in sections(text) if a <= line <= b)
    return "\n".join(lines[a - 1:b])


def outputs_before(text: str, line: int) -> set[str]:
    """The files the examples above ``line`` write with -o / --out."""
    out = set()
    for n, command in doc_commands(text):
        if n < line:
            for argv in parts(command):
                for i, a in enumerate(argv[:-1]):
                    if a in ("-o", "--out"):
                        out.add(argv[i + 1])
    return out


def hardware_problems(text: str) -> list[str]:
    """What a hardware example of ``text`` lacks: arguments the parser refuses, a stereo source
    without --calib (or naming a file neither shipped nor written by an earlier example), --midi
    or --list-midi where the section never names the `live` extra, a --belt-out driver that does
    not parse, a --remote-map that does not exist."""
    from sonify.cli.main import build_parser
    from sonify.live.belt_out import parse_belt_out
    from sonify.live.sources import parse_source

    problems = []
    for n, command in doc_commands(text):
        if not any(h in command for h in HARDWARE):
            continue
        for argv in parts(command):
            assert argv[0] == "sonify", command
            try:
                args = build_parser().parse_args(argv[1:])
            except SystemExit:
                problems.append(f"line {n}: the parser refuses {' '.join(argv)}")
                continue
            if args.command != "live":
                continue
            if args.source:
                parse_source(args.source)
                if args.source.startswith(STEREO_SOURCES):
                    if not args.calib:
                        problems.append(f"line {n}: --source {args.source} without --calib")
                    elif not ((ROOT / args.calib).is_file() or args.calib in outputs_before(text, n)):
                        problems.append(f"line {n}: --calib {args.calib}: neither shipped nor written above")
            if (args.midi or args.list_midi) and not any(x in section_of(text, n) for x in LIVE_EXTRA):
                problems.append(f"line {n}: a MIDI port, but its section never names the live extra")
            if args.belt_out:
                parse_belt_out(args.belt_out)
            if args.remote_map and not (ROOT / args.remote_map).is_file():
                problems.append(f"line {n}: --remote-map {args.remote_map} does not exist")
    return problems


def scratch(tmp_path: Path) -> Path:
    work = tmp_path / "work"
    work.mkdir()
    (work / "samples").symlink_to(ROOT / "samples")
    return work


def sh(command: str, cwd: Path, env=None, timeout=300):
    """Run ``command`` as a shell would (globs, quotes, &&)."""
    return subprocess.run(command, shell=True, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def test_the_collector_reads_indented_fenced_and_continued_blocks():
    text = ("Run `sonify render x.toml -o inline.wav` inline.\n\n    sonify encoders\n"
            "    sonify render a.toml \\\n        -o a.wav\n\n```sh\npip install .\n"
            "sonify presets list          # a comment\n```\n    not sonify\n")
    assert doc_commands(text) == [(3, "sonify encoders"), (4, "sonify render a.toml -o a.wav"),
                                  (9, "sonify presets list")]


def test_every_example_is_collected_and_has_a_way_to_run():
    found = {doc: examples(doc) for doc in DOCS}
    readme = found["README.md"]
    commands = [c for _, c, _ in readme]
    assert len(readme) >= 20
    assert any(c.startswith("sonify calibrate --left samples/calib/") for c in commands)
    assert any("--remote-script samples/remote/" in c and c.startswith("sonify render") for c in commands)
    kinds = {k for _, _, k in readme}
    assert kinds == {"run", "live", "hardware", "slow"}, kinds
    assert [c for _, c, k in readme if k == "slow"] == ["sonify bench"]
    plugin = [c for doc, ex in found.items() for _, c, k in ex if k == "plugin"]
    assert plugin and all(c.startswith("sonify ") for c in plugin)
    # and no example names a placeholder in capitals as its input (GRID.npz): nothing could run it
    for doc, ex in found.items():
        for n, c, k in ex:
            if k in ("run", "live"):
                for argv in parts(c):
                    inputs = [a for a in argv[2:3] if not a.startswith("-")]
                    assert not any(re.fullmatch(r"[A-Z_]+\.\w+", a) for a in inputs), f"{doc}:{n}: {c}"


@pytest.mark.parametrize("doc", DOCS)
def test_document_examples_run(tmp_path, doc):
    """Every example of kind 'run' in ``doc``, as written, in order, in one scratch folder; each
    file it names with -o exists afterwards."""
    work = scratch(tmp_path)
    ran = 0
    for n, command, k in examples(doc):
        if k != "run":
            continue
        r = sh(command, work)
        assert r.returncode == 0, f"{doc}:{n}: {command}: {r.stderr}"
        for argv in parts(command):
            for i, a in enumerate(argv[:-1]):
                if a in ("-o", "--out"):
                    assert (work / argv[i + 1]).exists(), f"{doc}:{n}: {command} wrote no {argv[i + 1]}"
        ran += 1
    assert ran >= (11 if doc == "README.md" else 0)


def calib_truth() -> dict[str, str]:
    """``key = value`` lines of samples/calib/README.txt."""
    text = (ROOT / "samples" / "calib" / "README.txt").read_text()
    return dict(re.findall(r"^\s+(\w+) = ([^(\n]+?)\s*(?:\(.*)?$", text, flags=re.M))


def test_the_calibrate_example_recovers_the_sample_rigs_true_parameters(tmp_path):
    work = scratch(tmp_path)
    (command,) = [c for _, c, _ in examples("README.md") if c.startswith("sonify calibrate")]
    readme_txt = (ROOT / "samples" / "calib" / "README.txt").read_text()
    assert command in readme_txt, "README.md and samples/calib/README.txt give different commands"
    r = sh(command, work)
    assert r.returncode == 0, r.stderr
    argv = shlex.split(command)
    cal = json.loads((work / argv[argv.index("-o") + 1]).read_text())
    truth = calib_truth()
    f, b = float(truth["focal_px"]), float(truth["baseline_m"])
    w, h = (int(x) for x in truth["image_size"].split("x"))
    assert cal["image_size"] == [w, h]
    for k in ("K1", "K2"):
        fx, fy = cal[k][0][0], cal[k][1][1]
        assert abs(fx - f) / f <= 0.02 and abs(fy - f) / f <= 0.02, (k, fx, fy, f)
    t = np.asarray(cal["T"], np.float64).ravel()
    assert abs(np.linalg.norm(t) - b) / b <= 0.02, (t, b)
    p2 = np.asarray(cal["P2"], np.float64)
    assert abs(-p2[0, 3] / p2[0, 0] - b) / b <= 0.02       # the rectified baseline
    assert cal["rms_px"] < 1.0
    # and the true parameters README.txt states are the generator's
    sys.path.insert(0, str(ROOT / "samples" / "calib"))
    try:
        import make_calib
    finally:
        sys.path.pop(0)
    assert make_calib.RIG["focal_px"] == f and make_calib.RIG["baseline_m"] == b
    assert make_calib.RIG["image_size"] == (w, h)


def test_the_shipped_chessboard_views_are_what_the_script_makes():
    """Two of the eight pairs rendered again by samples/calib/make_calib.py, pixel for pixel; all
    sixteen files are there and the set is small."""
    import cv2

    sys.path.insert(0, str(ROOT / "samples" / "calib"))
    try:
        import make_calib
    finally:
        sys.path.pop(0)
    folder = ROOT / "samples" / "calib"
    n = len(make_calib.POSES)
    names = {f"{s}_{i:02d}.png" for s in ("left", "right") for i in range(1, n + 1)}
    assert names == {p.name for p in folder.glob("*.png")}
    assert sum(p.stat().st_size for p in folder.iterdir()) < 300_000
    for i in (1, n):
        left, right = make_calib.pair(i)
        assert np.array_equal(cv2.imread(str(folder / f"left_{i:02d}.png"), cv2.IMREAD_UNCHANGED), left)
        assert np.array_equal(cv2.imread(str(folder / f"right_{i:02d}.png"), cv2.IMREAD_UNCHANGED), right)


def test_the_remote_script_example_switches_presets_as_the_readme_says(tmp_path):
    import mido

    work = scratch(tmp_path)
    (command,) = [c for _, c, k in examples("README.md") if "--remote-script" in c and k == "run"]
    r = sh(command, work)
    assert r.returncode == 0, r.stderr
    argv = shlex.split(command)
    side = json.loads((work / argv[argv.index("-o") + 1]).with_suffix(".json").read_text())
    switches = [(e["t"], e["index"], e["preset"]) for e in side["events"] if e["name"] == "preset"]
    assert switches == [(2.0, 2, "default"), (5.0, 3, "quiet")]     # README: 2 s -> default, 5 s -> quiet
    assert side["remote"]["switches"] == 2 and side["remote"]["messages"]["unmapped"] == 0
    # the file holds what samples/remote/make_presses.py writes
    sys.path.insert(0, str(ROOT / "samples" / "remote"))
    try:
        import make_presses
    finally:
        sys.path.pop(0)
    make_presses.main([str(tmp_path / "again.mid")])
    assert (tmp_path / "again.mid").read_bytes() == (ROOT / argv[argv.index("--remote-script") + 1]).read_bytes()
    assert [m.type for m in mido.MidiFile(str(tmp_path / "again.mid")) if not m.is_meta] == \
        ["program_change", "note_on", "note_off"]


def test_readme_live_examples_run_on_the_null_device(tmp_path):
    """`sonify live` on a scene (and --list-devices) as written, on ALSA's null device: the scene
    examples with NULL_DEVICE added, each writing what it names."""
    home = alsa_null_home(tmp_path)                                  # skips without PortAudio
    env = dict(os.environ, HOME=str(home), JACK_NO_START_SERVER="1")
    work = scratch(tmp_path)
    live = [(n, c) for n, c, k in examples("README.md") if k == "live"]
    assert any("--list-devices" in c for _, c in live) and sum("--source scene:" in c for _, c in live) >= 2
    for n, command in live:
        extra = " " + " ".join(NULL_DEVICE) if "--source" in command else ""
        r = sh(command + extra, work, env=env, timeout=120)
        if r.returncode == 2 and "audio device" in r.stderr:
            pytest.skip(f"no ALSA null device here: {r.stderr.strip()}")
        assert r.returncode == 0, f"README.md:{n}: {command}{extra}: {r.stderr}"
        argv = shlex.split(command)
        for flag in ("--record", "--stats"):
            if flag in argv:
                assert (work / argv[argv.index(flag) + 1]).is_file(), f"README.md:{n}: no {flag} file"


@pytest.mark.parametrize("doc", DOCS)
def test_hardware_examples_parse_and_name_what_they_need(doc):
    assert sum(k == "hardware" for _, _, k in examples(doc)) >= (5 if doc == "README.md" else 0)
    assert hardware_problems((ROOT / doc).read_text()) == []


def test_the_hardware_check_sees_a_missing_calib_and_an_unnamed_extra():
    text = (ROOT / "README.md").read_text()
    no_calib = text.replace("--source camera:0 --calib CALIB.json --midi", "--source camera:0 --midi", 1)
    assert any("camera:0 without --calib" in p for p in hardware_problems(no_calib))
    elsewhere = text.replace("--source camera:0 --calib CALIB.json --midi", "--source camera:0 --calib other.json --midi", 1)
    assert any("other.json" in p for p in hardware_problems(elsewhere))
    no_extra = text
    for x in LIVE_EXTRA:
        no_extra = no_extra.replace(x, "")
    assert any("live extra" in p for p in hardware_problems(no_extra))
    assert any("refuses" in p for p in hardware_problems(text.replace("--belt-out gpio:", "--belt-oot gpio:", 1)))


def test_the_slow_example_parses():
    from sonify.cli.main import build_parser

    for n, command, k in examples("README.md"):
        if k == "slow":
            args = build_parser().parse_args(shlex.split(command)[1:])
            assert args.command == "bench", f"README.md:{n}"
