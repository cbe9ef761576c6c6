"""Shared fixtures; measuring helpers live in tests/measure.py (on the pytest pythonpath)."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

# CI (.ci/run sets SONIFY_HYPOTHESIS_PROFILE=ci) draws the same examples every run, so a run's
# verdict is reproducible; elsewhere each run draws new ones and a failure prints its example.
settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
if os.environ.get("SONIFY_HYPOTHESIS_PROFILE"):
    settings.load_profile(os.environ["SONIFY_HYPOTHESIS_PROFILE"])


@pytest.fixture
def run_cli(capsys):
    """Run ``sonify`` in-process: returns (exit status, stdout, stderr)."""
    from sonify.cli.main import main

    def run(*args: str):
        code = main([str(a) for a in args])
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


@pytest.fixture(scope="session")
def jack_server():
    """A paced JACK dummy server (48 kHz, 256-frame periods) of our own, named uniquely; yields
    its name, set as JACK_DEFAULT_SERVER (for this process's PortAudio and for subprocesses).
    Skips with the reason when PortAudio or jackd is missing or the server will not start."""
    import os
    import shutil
    import subprocess
    import time

    try:
        import sounddevice as sd
    except OSError as e:
        pytest.skip(f"no PortAudio library (apt-get install libportaudio2): {e}")
    if shutil.which("jackd") is None:
        pytest.skip("no JACK server (apt-get install jackd2)")
    name = f"sonify-test-{os.getpid()}"
    proc = subprocess.Popen(["jackd", "-t", "2000", "-n", name, "-d", "dummy", "-r", "48000", "-p", "256"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    old = os.environ.get("JACK_DEFAULT_SERVER")
    os.environ["JACK_DEFAULT_SERVER"] = name
    os.environ["JACK_NO_START_SERVER"] = "1"
    ok = False
    if shutil.which("jack_wait"):
        ok = subprocess.run(["jack_wait", "-s", name, "-w", "-t", "10"], capture_output=True, timeout=20).returncode == 0
    else:
        time.sleep(2.0)
        ok = proc.poll() is None
    if ok:  # PortAudio finds JACK only when it initialises with the server running
        sd._terminate()
        sd._initialize()
        ok = any("JACK" in api["name"] for api in sd.query_hostapis())
    if not ok:
        proc.kill()
        err = proc.communicate(timeout=5)[1].decode(errors="replace").strip().splitlines()[-1:]
        pytest.skip(f"the JACK dummy server did not start: {err}")
    try:
        yield name
    finally:
        sd._terminate()
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
        if old is None:
            os.environ.pop("JACK_DEFAULT_SERVER", None)
        else:
            os.environ["JACK_DEFAULT_SERVER"] = old
        os.environ.pop("JACK_NO_START_SERVER", None)
        sd._initialize()
