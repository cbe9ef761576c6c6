"""The command line, end to end: grid/scene files in, WAV + sidecar out, measured by FFT."""

import json
import subprocess
import sys

import numpy as np
import pytest
import soundfile as sf

from sonify.encoders.tonal import TonalParams, row_frequencies
from sonify.grid import DepthGrid, save_grids
from sonify.audio.engine import AudioParams
from sonify.audio.pan import pan_gains

from measure import dominant_freq, rms_db

ROWS, COLS = 15, 16


def one_obstacle(path, r, c, z, rows=ROWS, cols=COLS):
    d = np.full((rows, cols), np.inf, np.float32)
    d[r, c] = z
    DepthGrid(d, np.ones((rows, cols)), 60.0, 45.0).save(path)
    return path


def read(path):
    x, sr = sf.read(str(path), dtype="float64")
    return x[int(0.05 * sr):], sr  # past the first glide


@pytest.mark.parametrize("r, c", [(0, 0), (3, 12), (7, 8), (14, 15), (10, 2)])
def test_single_obstacle_pitch_and_side(tmp_path, run_cli, r, c):
    grid = one_obstacle(tmp_path / "g.npz", r, c, 1.0)
    code, out, err = run_cli("render", grid, "-o", tmp_path / "o.wav", "--duration", "1")
    assert code == 0, err
    x, sr = read(tmp_path / "o.wav")
    want = row_frequencies(TonalParams(), ROWS)[r]
    assert dominant_freq(x.sum(axis=1), sr) == pytest.approx(want, rel=0.01)
    az = DepthGrid.load(grid).azimuths_deg()[c]
    gl, gr = pan_gains(AudioParams(), np.array([az]))
    assert rms_db(x[:, 0]) - rms_db(x[:, 1]) == pytest.approx(20 * np.log10(gl[0] / gr[0]), abs=0.5)


@pytest.mark.parametrize("law", ["equal_power", "linear"])
def test_pan_law_switch_from_the_command_line(tmp_path, run_cli, law):
    grid = one_obstacle(tmp_path / "g.npz", 5, 3, 1.0)
    assert run_cli("render", grid, "-o", tmp_path / "o.wav", "--duration", "1", "--set", f"audio.pan_law={law}")[0] == 0
    x, _ = read(tmp_path / "o.wav")
    gl, gr = pan_gains(AudioParams(pan_law=law), DepthGrid.load(grid).azimuths_deg()[3:4])
    assert rms_db(x[:, 0]) - rms_db(x[:, 1]) == pytest.approx(20 * np.log10(gl[0] / gr[0]), abs=0.5)


def test_level_falls_with_distance_by_the_configured_span(tmp_path, run_cli):
    levels = []
    zs = [0.3, 0.8, 1.5, 2.5, 3.5, 4.5, 5.0]
    for z in zs:
        grid = one_obstacle(tmp_path / "g.npz", 7, 7, z)
        assert run_cli("render", grid, "-o", tmp_path / "o.wav", "--duration", "1")[0] == 0
        levels.append(rms_db(read(tmp_path / "o.wav")[0]))
    rel = np.array(levels) - levels[0]
    assert np.all(np.diff(rel) < 0)
    want = -30.0 * (np.array(zs) - 0.3) / 4.7
    assert np.max(np.abs(rel - want)) <= 1.0


def test_nearest_voice_is_not_touched_by_the_limiter(tmp_path, run_cli):
    grid = one_obstacle(tmp_path / "g.npz", 7, 0, 0.3)
    run_cli("render", grid, "-o", tmp_path / "o.wav", "--duration", "1")
    side = json.loads((tmp_path / "o.json").read_text())
    assert side["limited_blocks"] == 0
    x, _ = read(tmp_path / "o.wav")
    gl, _ = pan_gains(AudioParams(), DepthGrid.load(grid).azimuths_deg()[:1])
    assert 20 * np.log10(np.abs(x[:, 0]).max()) == pytest.approx(-12 + 20 * np.log10(gl[0]), abs=0.05)


def test_same_input_renders_byte_identical_files(tmp_path, run_cli):
    import time

    for name in ("a", "b"):
        time.sleep(1.1 if name == "b" else 0)  # a timestamp in the header would now differ
        assert run_cli("render", "samples/scenes/street.toml", "-o", tmp_path / f"{name}.wav", "--duration", "3")[0] == 0
    assert (tmp_path / "a.wav").read_bytes() == (tmp_path / "b.wav").read_bytes()


def test_sidecar_records_what_was_rendered(tmp_path, run_cli):
    run_cli("render", "samples/scenes/street.toml", "-o", tmp_path / "s.wav", "--duration", "2",
            "--set", "encoder.max_distance_m=4", "--seed", "7")
    side = json.loads((tmp_path / "s.json").read_text())
    assert side["software"]["name"] == "sonify" and side["sample_rate"] == 48000
    assert side["preset"]["name"] == "visual-system" and side["encoder"] == "tonal"
    assert side["preset"]["parameters"]["encoder"]["max_distance_m"] == 4
    assert side["preset"]["overrides"] == ["encoder.max_distance_m=4"]
    assert side["input"]["path"].endswith("street.toml") and len(side["input"]["sha256"]) == 64
    assert side["seed"] == 7 and side["frames"] == 30


def test_sequence_grid_file_follows_its_times(tmp_path, run_cli):
    grids = []
    for i, r in enumerate([14, 0]):
        d = np.full((ROWS, COLS), np.inf, np.float32)
        d[r, 8] = 1.0
        grids.append(DepthGrid(d, np.ones((ROWS, COLS)), 60, 45, t=10.0 + i))
    save_grids(tmp_path / "seq.npz", grids)
    assert run_cli("render", tmp_path / "seq.npz", "-o", tmp_path / "o.wav")[0] == 0
    x, sr = sf.read(str(tmp_path / "o.wav"))
    assert len(x) == 2 * sr
    ladder = row_frequencies(TonalParams(), ROWS)
    assert dominant_freq(x[int(0.1 * sr):sr, 0], sr) == pytest.approx(ladder[14], rel=0.01)
    assert dominant_freq(x[int(1.1 * sr):, 0], sr) == pytest.approx(ladder[0], rel=0.01)


@pytest.mark.parametrize("subtype", ["PCM_24", "PCM_16"])
def test_pcm_output(tmp_path, run_cli, subtype):
    assert run_cli("render", "samples/scenes/street.toml", "-o", tmp_path / "p.wav", "--duration", "1",
                   "--subtype", subtype)[0] == 0
    assert sf.info(str(tmp_path / "p.wav")).subtype == subtype


def test_demo_writes_its_files(tmp_path, run_cli):
    code, out, err = run_cli("demo", "-o", tmp_path / "d")
    assert code == 0, err
    for name in ("demo.wav", "demo.json", "demo.png"):
        assert (tmp_path / "d" / name).stat().st_size > 0
    assert "lamp post" in out and "wrote" in out
    x, sr = sf.read(str(tmp_path / "d" / "demo.wav"))
    assert len(x) == 8 * sr and 20 * np.log10(np.abs(x).max()) <= -6.0 + 1e-3
    # the pedestrian walks up to the camera and fills the lowest rows (C2 = 65.4 Hz) at the end,
    # which nothing else in the scene reaches at the start
    def band_db(seg, f):
        spec = np.abs(np.fft.rfft(seg.sum(axis=1) * np.hanning(len(seg))))
        k = int(round(f * len(seg) / sr))
        return 20 * np.log10(spec[k - 2:k + 3].max() / spec.max())
    assert band_db(x[7 * sr:], 65.41) > -30 > band_db(x[int(0.1 * sr):sr], 65.41)


def corrupt_npz(tmp_path):
    p = tmp_path / "corrupt.npz"
    p.write_bytes(b"PK\x03\x04 garbage")
    return p


def int_grid(tmp_path):
    p = tmp_path / "int.npz"
    np.savez(p, distance=np.ones((4, 4), np.int32), confidence=np.ones((4, 4)), hfov_deg=60.0, vfov_deg=45.0)
    return p


def bad_shape(tmp_path):
    p = tmp_path / "shape.npz"
    np.savez(p, distance=np.ones((4, 4), np.float32), confidence=np.ones((3, 3)), hfov_deg=60.0, vfov_deg=45.0)
    return p


def text_file(tmp_path):
    p = tmp_path / "notes.txt"
    p.write_text("not an input")
    return p


def bad_preset(key_value):
    def make(tmp_path):
        p = tmp_path / "bad-preset.toml"
        p.write_text('[preset]\nname = "x"\nencoder = "tonal"\n[encoder]\n' + key_value + "\n")
        return p
    return make


@pytest.mark.parametrize("make_args, message", [
    (lambda t: ["render", corrupt_npz(t), "-o", t / "o.wav"], "corrupt.npz"),
    (lambda t: ["render", int_grid(t), "-o", t / "o.wav"], "dtype int32"),
    (lambda t: ["render", bad_shape(t), "-o", t / "o.wav"], "shape"),
    (lambda t: ["render", t / "missing.npz", "-o", t / "o.wav"], "missing.npz"),
    (lambda t: ["render", "samples/scenes/street.toml", "-o", t / "o.wav", "--preset", bad_preset("wobble = 1")(t)],
     "unknown key 'wobble'"),
    (lambda t: ["render", "samples/scenes/street.toml", "-o", t / "o.wav", "--preset", bad_preset("max_distance_m = -2")(t)],
     "max_distance_m = -2"),
    (lambda t: ["render", "samples/scenes/street.toml", "-o", t / "o.wav", "--preset", "no-such-preset"], "unknown preset"),
    (lambda t: ["render", "samples/scenes/street.toml", "-o", t / "o.wav", "--set", "audio.ceiling_dbfs=3"], "ceiling_dbfs = 3"),
    (lambda t: ["render", "samples/scenes/street.toml", "-o", t / "o.wav", "--set", "nodot=3"], "section.key=value"),
    (lambda t: ["render", "samples/scenes/street.toml", "-o", t / "o.wav", "--fps", "0"], "--fps"),
    (lambda t: ["render", "samples/scenes/street.toml", "-o", t / "o.mp3"], "must end in .wav"),
    (lambda t: ["render", "samples/scenes/street.toml", "-o", t / "nodir" / "o.wav"], "does not exist"),
    (lambda t: ["render", text_file(t), "-o", t / "o.wav"], "unknown input kind"),
    (lambda t: ["render", "--bogus"], "error"),
])
def test_bad_inputs_exit_2_with_one_line_and_no_output(tmp_path, run_cli, capsys, make_args, message):
    try:
        code, out, err = run_cli(*make_args(tmp_path))
    except SystemExit as e:  # argparse's own errors
        code, err = e.code, capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in err
    leftovers = [p.name for p in tmp_path.rglob("*") if p.suffix in (".wav", ".json", ".tmp", ".png")]
    assert leftovers == []


def test_argparse_errors_also_exit_2_in_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sonify", "render", "x.npz"], capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "-o" in r.stderr


def test_console_script_runs():
    r = subprocess.run(["sonify", "encoders"], capture_output=True, text=True)
    assert r.returncode == 0 and "tonal:" in r.stdout


def test_presets_commands(run_cli, tmp_path):
    code, out, _ = run_cli("presets", "list")
    assert code == 0 and "visual-system:" in out and "default:" in out
    code, out, _ = run_cli("presets", "show", "visual-system")
    assert code == 0 and "octave_low = 2" in out and "[audio]" in out
    assert run_cli("presets", "check", "presets/default.toml")[0] == 0
    code, _, err = run_cli("presets", "check", bad_preset("level_far_db = 5")(tmp_path))
    assert code == 2 and "level_far_db = 5" in err


def test_presets_show_prints_frontend_and_belt_with_units_and_ranges(run_cli):
    code, out, err = run_cli("presets", "show", "varde-belt")
    assert code == 0 and err == ""
    lines = out.splitlines()
    sections = [line for line in lines if line.startswith("[") and not line.startswith("[[")]
    assert sections == ["[grid]", "[camera]", "[frontend]", "[encoder]", "[audio]", "[belt]"]
    frontend = lines[lines.index("[frontend]") + 1:lines.index("[encoder]")]
    after = lines[lines.index("[belt]") + 1:]
    belt = after[: next((i for i, line in enumerate(after) if line.startswith("[[")), len(after))]  # (then [[modifier]])
    # a frontend key and a belt key, each with its value, unit and allowed range
    assert "  min_range_m = 0.5  (a number in metres; > 0.05 and <= 100.0; " in "\n".join(frontend)
    assert any(line.startswith("  pwm_hz = 200.0  (a number in Hz; > 0 and <= 96000; ") for line in belt)
    # the preset's own [belt] value, not the default
    assert any(line.startswith("  kick_ms = 20.0  (a number in milliseconds; >= 0 and <= 500; ") for line in belt)
    # every key of both tables is listed, once
    from sonify.haptics.params import BeltParams
    from sonify.stereo import FrontEndParams
    import dataclasses

    for block, cls in ((frontend, FrontEndParams), (belt, BeltParams)):
        assert [line.split(" = ")[0].strip() for line in block] == [f.name for f in dataclasses.fields(cls)]


def test_presets_show_frontend_reflects_the_preset_file(run_cli, tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('[preset]\nname = "p"\nencoder = "tonal"\n[frontend]\nmin_range_m = 1.5\n[belt]\npwm_hz = 300.0\n')
    code, out, _ = run_cli("presets", "show", path)
    assert code == 0 and "  min_range_m = 1.5  (a number in metres;" in out and "  pwm_hz = 300.0  (a number in Hz;" in out
    path.write_text('[preset]\nname = "p"\nencoder = "tonal"\n[frontend]\nmin_range_m = 0.01\n')
    code, _, err = run_cli("presets", "show", path)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "min_range_m = 0.01" in err
