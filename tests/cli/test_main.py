"""The parser assembly and dispatch of `sonify`: every command registered in order, one-line
errors with exit 2, Ctrl-C 130, a closed pipe 0, and `python -m sonify` runs the same main."""

import subprocess
import sys

import pytest

import sonify
from sonify.cli import main as cli_main
from sonify.errors import InputError

ORDER = ["demo", "render", "grid", "calibrate", "live", "presets", "encoders", "stimuli", "trials", "bench"]


def test_commands_in_help_order():
    assert list(cli_main.COMMANDS) == ORDER
    help_text = cli_main.build_parser().format_help()
    positions = [help_text.index(f"    {name}") for name in ORDER]
    assert positions == sorted(positions)


#: The least each command needs to parse.
MINIMAL = {"render": ["-o", "x.wav"], "grid": ["-o", "x.npz"], "calibrate": ["--left", "a", "--right", "b", "-o", "c"],
           "trials": ["make", "-o", "x.csv"]}


def test_each_module_registers_its_own_name():
    parser = cli_main.build_parser()
    for name, module in cli_main.COMMANDS.items():
        assert module.NAME == name and callable(module.register) and callable(module.run)
        assert parser.parse_args([name] + MINIMAL.get(name, [])).command == name


def test_no_command_prints_help_and_exits_2(capsys):
    assert cli_main.main([]) == 2
    assert "COMMAND" in capsys.readouterr().out


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        cli_main.main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"sonify {sonify.__version__}"


def test_unknown_command_is_one_line_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        cli_main.main(["nope"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and len(err.strip().splitlines()) == 1
    assert err.startswith("sonify: error: argument COMMAND: invalid choice: 'nope'") and "(see sonify --help)" in err


@pytest.mark.parametrize("raised, code, err", [
    (InputError("x.npz: no such file"), 2, "sonify: error: x.npz: no such file\n"),
    (KeyboardInterrupt(), 130, "sonify: interrupted\n"),
])
def test_dispatch_turns_exceptions_into_one_line(monkeypatch, capsys, raised, code, err):
    def boom(args):
        raise raised

    monkeypatch.setattr(cli_main.COMMANDS["encoders"], "run", boom)
    assert cli_main.main(["encoders"]) == code
    assert capsys.readouterr().err == err


def test_broken_pipe_is_not_an_error(monkeypatch):
    closed = []

    class Err:
        def close(self):
            closed.append(True)

    def boom(args):
        raise BrokenPipeError

    monkeypatch.setattr(cli_main.COMMANDS["encoders"], "run", boom)
    monkeypatch.setattr(sys, "stderr", Err())
    assert cli_main.main(["encoders"]) == 0 and closed == [True]


def test_unexpected_errors_are_not_swallowed(monkeypatch, capsys):
    """A bug keeps its traceback (and asks to be reported), exit 1: never dressed as a user error."""
    def boom(args):
        raise ZeroDivisionError("division by zero in a bug")

    monkeypatch.setattr(cli_main.COMMANDS["encoders"], "run", boom)
    assert cli_main.main(["encoders"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "ZeroDivisionError: division by zero in a bug" in err
    assert err.splitlines()[-1].startswith("sonify: internal error (a bug in sonify") and "please report it" in err


@pytest.mark.parametrize("module", ["sonify", "sonify.cli.main"])
def test_python_m_runs_main(module):
    r = subprocess.run([sys.executable, "-m", module, "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == f"sonify {sonify.__version__}"


def test_importing_the_cli_loads_no_heavy_module():
    """`sonify --help` and argument errors answer at once: the command modules import their
    engines (numpy, OpenCV, sounddevice, ...) only when they run."""
    code = ("import sys, sonify.cli.main\n"
            "heavy = sorted(m for m in ('numpy', 'scipy', 'cv2', 'sounddevice', 'soundfile', 'mido') if m in sys.modules)\n"
            "ours = sorted(m for m in sys.modules if m.startswith('sonify.') and not m.startswith('sonify.cli'))\n"
            "print(heavy, ours)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "[] ['sonify.errors']", r.stdout + r.stderr
