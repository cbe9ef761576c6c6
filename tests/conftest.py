"""Shared fixtures; measuring helpers live in tests/measure.py (on the pytest pythonpath)."""

from __future__ import annotations

import pytest


@pytest.fixture
def run_cli(capsys):
    """Run ``sonify`` in-process: returns (exit status, stdout, stderr)."""
    from sonify.cli import main

    def run(*args: str):
        code = main([str(a) for a in args])
        out = capsys.readouterr()
        return code, out.out, out.err

    return run
