"""`sonify render`: its flags and defaults, and the output checks made before any work."""

import pytest

from sonify.cli.main import build_parser


def parse(*argv):
    return build_parser().parse_args(["render", *argv])


def test_defaults():
    a = parse("in.npz", "-o", "o.wav")
    assert (a.input, a.out, a.preset, a.encoder, a.overrides, a.fps, a.duration, a.subtype) == \
        ("in.npz", "o.wav", None, None, [], 15.0, None, "FLOAT")   # no --preset: visual-system (sonify.api)
    assert (a.png, a.belt, a.belt_wav, a.seed, a.left, a.right, a.calib, a.remote_script, a.remote_map) == (None,) * 9


def test_every_flag():
    a = parse("-o", "o.wav", "--left", "l.png", "--right", "r.png", "--calib", "c.json", "--preset", "p.toml",
              "--set", "encoder.octave_low=3", "--set", "audio.ramp_ms=5", "--fps", "10", "--duration", "2.5",
              "--subtype", "PCM_16", "--png", "o.png", "--belt", "b.csv", "--belt-wav", "b.wav", "--seed", "7",
              "--remote-script", "s.mid", "--remote-map", "m.toml")
    assert a.input is None and a.overrides == ["encoder.octave_low=3", "audio.ramp_ms=5"]
    assert (a.fps, a.duration, a.subtype, a.seed) == (10.0, 2.5, "PCM_16", 7)
    assert (a.belt, a.belt_wav, a.remote_script, a.remote_map) == ("b.csv", "b.wav", "s.mid", "m.toml")


@pytest.mark.parametrize("argv, needle", [
    (["x.npz"], "the following arguments are required: -o/--out"),
    (["x.npz", "-o", "o.wav", "--subtype", "PCM_8"], "argument --subtype: invalid choice: 'PCM_8'"),
    (["x.npz", "-o", "o.wav", "--fps", "fast"], "argument --fps: invalid float value: 'fast'"),
])
def test_argparse_errors_one_line(capsys, argv, needle):
    with pytest.raises(SystemExit) as e:
        parse(*argv)
    err = capsys.readouterr().err
    assert e.value.code == 2 and len(err.splitlines()) == 1
    assert err.startswith("sonify render: error: ") and needle in err


@pytest.mark.parametrize("argv, needle", [
    (["x.npz", "-o", "{d}/o.mp3"], "{d}/o.mp3: the output must end in .wav"),
    (["x.npz", "-o", "{d}/no/o.wav"], "{d}/no/o.wav: output folder {d}/no does not exist"),
    (["x.npz", "-o", "{d}/o.wav", "--png", "{d}/o.jpg"], "{d}/o.jpg: --png must end in .png"),
    (["x.npz", "-o", "{d}/o.wav", "--belt", "{d}/b.txt"], "{d}/b.txt: --belt must end in .csv"),
    (["x.npz", "-o", "{d}/o.wav", "--belt-wav", "{d}/o.wav"], "{d}/o.wav: --belt-wav would be the same file as the output ({d}/o.wav)"),
    (["x.npz", "-o", "{d}/o.wav", "--remote-map", "m.toml"], "--remote-map needs --remote-script FILE.mid"),
    (["-o", "{d}/o.wav", "--left", "l.png"], "--left and --right go together"),
    (["{d}/missing.npz", "-o", "{d}/o.wav"], "missing.npz"),
])
def test_user_errors_one_line_nothing_written(run_cli, tmp_path, argv, needle):
    code, out, err = run_cli("render", *[a.format(d=tmp_path) for a in argv])
    assert code == 2 and out == "" and len(err.splitlines()) == 1
    assert err.startswith("sonify: error: ") and needle.format(d=tmp_path) in err
    assert list(tmp_path.iterdir()) == []
