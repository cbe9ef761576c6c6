"""The helpers several commands share: INPUT vs --left/--right, output path checks, the one-line
parser error, the render report and the refusal of belt outputs for a preset without motors."""

from argparse import Namespace
from pathlib import Path

import pytest

from sonify.cli._common import Parser, check_out, input_args, plan_render, report, resolve_preset, write_outputs
from sonify.errors import SonifyError


def ns(input=None, left=None, right=None, calib=None):
    return Namespace(input=input, left=left, right=right, calib=calib)


def test_input_args_forms():
    assert input_args(ns("a.npz")) == ("a.npz", {"calib": None})
    assert input_args(ns("v.mp4", calib="c.json")) == ("v.mp4", {"calib": "c.json"})
    assert input_args(ns(left="l.png", right="r.png", calib="c.json")) == ("l.png", {"right": "r.png", "calib": "c.json"})


@pytest.mark.parametrize("args, message", [
    (ns(left="l.png"), "--left and --right go together (one stereo pair)"),
    (ns(right="r.png"), "--left and --right go together (one stereo pair)"),
    (ns("a.npz", left="l.png", right="r.png"), "give either INPUT (a.npz) or --left/--right, not both"),
    (ns(), "an INPUT (grid .npz, scene .toml, pairs directory, video) or --left/--right is needed"),
])
def test_input_args_errors(args, message):
    with pytest.raises(SonifyError) as e:
        input_args(args)
    assert str(e.value) == message


def test_check_out(tmp_path):
    assert check_out(str(tmp_path / "a.WAV"), ".wav", "the output") == tmp_path / "a.WAV"
    with pytest.raises(SonifyError, match=r"a\.mp3: the output must end in \.wav$"):
        check_out(str(tmp_path / "a.mp3"), ".wav", "the output")
    with pytest.raises(SonifyError, match=r"output folder .*nope does not exist"):
        check_out(str(tmp_path / "nope" / "a.wav"), ".wav", "the output")


def test_parser_error_is_one_line_exit_2(capsys):
    p = Parser(prog="sonify x")
    p.add_argument("--n", type=int)
    with pytest.raises(SystemExit) as e:
        p.parse_args(["--n", "two"])
    err = capsys.readouterr().err
    assert e.value.code == 2
    assert err == "sonify x: error: argument --n: invalid int value: 'two' (see sonify x --help)\n"


class Sched:
    motors = 0


class Result:
    def __init__(self, peak):
        self.schedule = Sched()
        self.sidecar = {"peak_dbfs": peak, "duration_s": 2.5, "sample_rate": 48000, "frames": 38,
                        "events": [{"name": "hole"}]}


def test_report_lines(capsys, tmp_path):
    report(Result(-7.25), plan_render(str(tmp_path / "o.wav")))
    assert capsys.readouterr().out.splitlines() == [
        f"wrote {tmp_path / 'o.wav'} (2.50 s, 48000 Hz, peak -7.2 dBFS, 38 frames, 1 events)",
        f"wrote {tmp_path / 'o.json'} (sidecar)"]
    report(Result(None), plan_render(str(tmp_path / "o.wav"), str(tmp_path / "p.png")))
    out = capsys.readouterr().out.splitlines()
    assert "silent" in out[0] and out[2] == f"wrote {tmp_path / 'p.png'} (picture)"


def test_belt_outputs_refused_without_motors_before_anything_is_written(tmp_path):
    resolved = resolve_preset("visual-system", [])
    with pytest.raises(SonifyError) as e:
        write_outputs(Result(-6.0), resolved, plan_render(str(tmp_path / "o.wav"), belt=str(tmp_path / "b.csv")),
                      "FLOAT", "t")
    assert str(e.value).startswith("preset visual-system (encoder tonal) drives no belt motors; use a belt preset")
    assert list(tmp_path.iterdir()) == []


def test_resolve_preset_applies_overrides():
    r = resolve_preset("visual-system", ["encoder.octave_low=3", "audio.ramp_ms=5"])
    assert r.encoder.params.octave_low == 3 and r.audio.ramp_ms == 5.0
    with pytest.raises(SonifyError):
        resolve_preset("visual-system", ["encoder.octave_low=99"])
