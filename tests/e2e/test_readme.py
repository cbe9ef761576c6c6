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
