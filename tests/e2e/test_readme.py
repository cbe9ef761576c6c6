"""README.md starts with the two commands that work on a fresh machine; keep them true."""

import shlex
import subprocess
from pathlib import Path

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


def readme_examples():
    """Every `sonify ...` command in README's indented blocks (continuations joined), except
    placeholders in capitals, the benchmark and live guidance."""
    lines = (ROOT / "README.md").read_text().splitlines()
    commands, current = [], ""
    for line in lines:
        text = line.strip()
        if current:
            current += " " + text.rstrip("\\").strip()
            if not text.endswith("\\"):
                commands.append(current)
                current = ""
        elif line.startswith("    sonify "):
            if text.endswith("\\"):
                current = text.rstrip("\\").strip()
            else:
                commands.append(text)
    # `sonify live` needs an audio device, a camera or a MIDI port (tests/sonify/test_live.py runs it);
    # `sonify calibrate` needs chessboard photos (tests/e2e/test_stereo_cli.py renders some)
    skip = ("sonify live", "sonify calibrate")
    return [c for c in commands if "GRID.npz" not in c and " bench" not in c and not c.startswith(skip)]


def test_readme_examples_run(tmp_path):
    (tmp_path / "samples").symlink_to(ROOT / "samples")
    examples = readme_examples()
    assert len(examples) >= 5
    for command in examples:
        r = subprocess.run(shlex.split(command), cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, f"{command}: {r.stderr}"
