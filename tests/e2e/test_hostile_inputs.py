"""Hostile inputs and files (issue 25, items 3, 4 and 8; docs/reliability.md): every file opened
is a regular file or refused at once; every malformed input is one line and exit 2; output names
that cannot be recorded are refused before anything is written; CSV text cells never run in a
spreadsheet. The fuzz tests feed each input format random variations: exit 0 or one line exit 2,
never a traceback, and nothing outside the command's outputs changes."""

import io
import json
import os
import re
import struct
import threading
import time
import zlib
from pathlib import Path

import mido
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sonify.cli.main import main
from sonify.remote.script import write_midi_script

SCENE = '[scene]\nduration_s = 0.3\n[[object]]\nkind = "pole"\nx_m = 0.3\ny_m = 2.0\n'
CAL = {"focal_px": 40.0, "baseline_m": 0.12, "cx": 15.5, "cy": 11.5, "doffs": 0.0, "image_size": [32, 24]}
FUZZ = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                      HealthCheck.too_slow])


def one_line(code, err, needle=""):
    assert code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith("sonify: error: ") and needle in err, err
    assert "Traceback" not in err and "internal error" not in err, err


def ok_or_one_line(code, err, report_of=None):
    """Exit 0, or exit 2 with one ``sonify: error:`` line. ``report_of``: a checker's file whose
    bad rows may each come on a line of their own (naming the file) before that summary line."""
    assert code in (0, 2), err
    assert "Traceback" not in err and "internal error" not in err, err
    if code == 2:
        lines = err.splitlines()
        assert lines and lines[-1].startswith("sonify: error: "), err
        if report_of is None or len(lines) == 1:
            assert len(lines) == 1, err
        else:
            assert all(line.startswith(f"{report_of} row ") for line in lines[:-1]), err
            assert re.search(rf"{re.escape(str(report_of))}: {len(lines) - 1} bad rows of \d+$", lines[-1]), err


def snapshot(folder: Path) -> dict:
    return {p.name: (p.stat().st_mtime_ns, p.stat().st_size) for p in folder.iterdir() if not p.is_fifo()}


def png(path: Path, width: int, height: int, body: bytes = b"\0" * 64) -> Path:
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
                     + chunk(b"IDAT", zlib.compress(body)) + chunk(b"IEND", b""))
    return path


def grid_file(path, t=None, **over):
    shape = (6, 8)
    arrays = dict(distance=np.full((2, *shape), 3.0, np.float32), confidence=np.ones((2, *shape), np.float32),
                  t=np.array([0.0, 0.2]) if t is None else t, hfov_deg=60.0, vfov_deg=45.0, max_range_m=8.0)
    arrays.update(over)
    np.savez(path, **arrays)
    return path


def full_calibration(K1=None):
    K = [[40.0, 0.0, 15.5], [0.0, 40.0, 11.5], [0.0, 0.0, 1.0]]
    eye = np.eye(3).tolist()
    P1 = [[40.0, 0.0, 15.5, 0.0], [0.0, 40.0, 11.5, 0.0], [0.0, 0.0, 1.0, 0.0]]
    P2 = [[40.0, 0.0, 15.5, -4.8], [0.0, 40.0, 11.5, 0.0], [0.0, 0.0, 1.0, 0.0]]
    Q = [[1, 0, 0, -15.5], [0, 1, 0, -11.5], [0, 0, 0, 40.0], [0, 0, 1 / 0.12, 0]]
    return {"K1": K1 or K, "D1": [0.0] * 5, "K2": K, "D2": [0.0] * 5, "R": eye, "T": [-0.12, 0.0, 0.0],
            "image_size": [32, 24], "rms_px": 0.2, "R1": eye, "R2": eye, "P1": P1, "P2": P2, "Q": Q}


@pytest.fixture
def files(tmp_path):
    (tmp_path / "s.toml").write_text(SCENE)
    (tmp_path / "c.json").write_text(json.dumps(CAL))
    png(tmp_path / "v.png", 32, 24, bytes(range(256)) * 4)
    write_midi_script(tmp_path / "x.mid", [(0.1, mido.Message("note_on", note=60, velocity=100))])
    return tmp_path


def refused_at_once(run_cli, fifo: Path, *argv):
    """Run the command in-process; if it ever blocked on the FIFO, a writer opens it after 5 s so
    the test ends (and fails) instead of hanging."""
    done = threading.Event()

    def unblock():
        if not done.wait(5.0):
            fd = os.open(fifo, os.O_WRONLY)  # releases a reader blocked in open()
            os.close(fd)

    th = threading.Thread(target=unblock, daemon=True)
    th.start()
    t0 = time.monotonic()
    try:
        code, out, err = run_cli(*argv)
    finally:
        done.set()
    assert time.monotonic() - t0 < 5.0, "blocked on the FIFO"
    one_line(code, err, "not a regular file")
    return err


def test_every_fifo_is_refused_at_once(files, run_cli):
    d = files
    for name in ("p.toml", "t.csv", "cal.json", "map.toml", "prompt.wav", "m.mid", "l.png", "g.npz"):
        os.mkfifo(d / name)
    refused_at_once(run_cli, d / "p.toml", "render", d / "s.toml", "--preset", d / "p.toml", "-o", d / "o.wav")
    refused_at_once(run_cli, d / "p.toml", "presets", "check", d / "p.toml")
    refused_at_once(run_cli, d / "t.csv", "trials", "check", d / "t.csv")
    refused_at_once(run_cli, d / "cal.json", "render", "--left", d / "v.png", "--right", d / "v.png", "--calib",
                    d / "cal.json", "-o", d / "o.wav")
    refused_at_once(run_cli, d / "map.toml", "render", d / "s.toml", "--remote-script", d / "x.mid",
                    "--remote-map", d / "map.toml", "-o", d / "o.wav")
    refused_at_once(run_cli, d / "m.mid", "render", d / "s.toml", "--remote-script", d / "m.mid", "-o", d / "o.wav")
    (d / "map2.toml").write_text('[remote]\npresets = ["visual-system", "default"]\nannounce = "wav"\n'
                                 '[prompts]\n"visual-system" = "prompt.wav"\n"default" = "prompt.wav"\n')
    err = refused_at_once(run_cli, d / "prompt.wav", "render", d / "s.toml", "--remote-script", d / "x.mid",
                          "--remote-map", d / "map2.toml", "-o", d / "o.wav")
    assert "prompt.wav" in err
    table = d / "rows.csv"
    table.write_text("trial_id,preset,left,right,calib\na,visual-system,l.png,v.png,c.json\n")
    refused_at_once(run_cli, d / "l.png", "trials", "check", table)
    table.write_text("trial_id,preset,grid\na,visual-system,g.npz\n")
    refused_at_once(run_cli, d / "g.npz", "trials", "check", table)
    assert not (d / "o.wav").exists()


def test_the_reported_malformed_inputs_are_one_line(files, run_cli):
    d = files
    grid_file(d / "tstr.npz", t=np.array(["a", "b"]))
    for cmd in (("render", d / "tstr.npz", "-o", d / "o.wav"), ("grid", d / "tstr.npz", "-o", d / "g.npz")):
        one_line(*run_cli(*cmd)[::2], "array t has dtype <U1; a grid file holds only numbers")
    grid_file(d / "hfov.npz", hfov_deg=np.array("60"))
    one_line(*run_cli("render", d / "hfov.npz", "-o", d / "o.wav")[::2], "array hfov_deg has dtype")
    deep = "[" * 3000 + "]" * 3000
    (d / "deep.toml").write_text(f"x = {deep}\n")
    (d / "deepscene.toml").write_text(SCENE + f"deep = {deep}\n")
    (d / "deep33.toml").write_text("x = " + "[" * 33 + "]" * 33 + "\n")  # 34 with the file's own table
    one_line(*run_cli("render", d / "deepscene.toml", "-o", d / "o.wav")[::2], "nested too deeply")
    one_line(*run_cli("render", d / "deep33.toml", "-o", d / "o.wav")[::2], "more than 32 levels")
    one_line(*run_cli("render", d / "s.toml", "--preset", d / "deep.toml", "-o", d / "o.wav")[::2], "nested too deeply")
    one_line(*run_cli("render", d / "s.toml", "--set", f"grid.rows={deep}", "-o", d / "o.wav")[::2],
             "nested too deeply")
    one_line(*run_cli("render", d / "s.toml", "--remote-script", d / "x.mid", "--remote-map", d / "deep.toml",
                      "-o", d / "o.wav")[::2], "nested too deeply")
    (d / "deep.json").write_text(json.dumps({**CAL, "x": json.loads("[" * 40 + "]" * 40)}))
    one_line(*run_cli("render", "--left", d / "v.png", "--right", d / "v.png", "--calib", d / "deep.json",
                      "-o", d / "o.wav")[::2], "nested too deeply")
    (d / "sing.json").write_text(json.dumps(full_calibration(K1=[[40.0, 40.0, 15.5], [40.0, 40.0, 11.5], [0, 0, 1]])))
    one_line(*run_cli("render", "--left", d / "v.png", "--right", d / "v.png", "--calib", d / "sing.json",
                      "-o", d / "o.wav")[::2], "K1 is not allowed")
    png(d / "huge.png", 100_000, 100_000)
    one_line(*run_cli("render", "--left", d / "huge.png", "--right", d / "huge.png", "--calib", d / "c.json",
                      "-o", d / "o.wav")[::2], "huge.png: image file header says 100000 x 100000 pixels")
    raw = bytearray((d / "x.mid").read_bytes())
    raw[12:14] = b"\0\0"  # ticks per beat 0: every time divides by it
    (d / "zero.mid").write_bytes(bytes(raw))
    one_line(*run_cli("render", d / "s.toml", "--remote-script", d / "zero.mid", "-o", d / "o.wav")[::2],
             "zero.mid: not a readable MIDI file")
    for bad in ("nan", "1e12", "0", "-5"):
        one_line(*run_cli("bench", "--seconds", bad)[::2], "--seconds")
    assert not (d / "o.wav").exists() and not (d / "g.npz").exists()


def test_symlink_loops_are_one_line(files, run_cli):
    d = files
    os.symlink("loop_b", d / "loop_a")
    os.symlink("loop_a", d / "loop_b")
    os.symlink("self.wav", d / "self.wav")
    one_line(*run_cli("render", d / "loop_a", "-o", d / "o.wav")[::2], "symlink loop")
    one_line(*run_cli("render", d / "s.toml", "--calib", d / "loop_a", "-o", d / "o.wav")[::2], "symlink loop")
    one_line(*run_cli("render", d / "s.toml", "-o", d / "self.wav")[::2], "symlink loop")
    assert not (d / "o.wav").exists()


def test_output_names_that_cannot_be_recorded_are_refused(files, run_cli):
    d = files
    before = snapshot(d)
    for name, needle in ((os.fsdecode(b"caf\xe9.wav"), "not valid UTF-8 (byte 0xE9)"),
                         ("a\nb.wav", "control character (U+000A)"), ("tab\t.wav", "control character (U+0009)"),
                         ("x" * 252 + ".wav", "name is 256 bytes")):  # its sidecar x...x.json would be 256
        one_line(*run_cli("render", d / "s.toml", "-o", d / name)[::2], needle)
    one_line(*run_cli("render", d / "s.toml", "-o", d / "o.wav", "--png", d / "p\x1b.png")[::2], "control character")
    assert snapshot(d) == before


def test_long_legal_names_get_short_temporaries(files, run_cli):
    d = files
    for n in (231, 250):  # the WAV's name is n + 4 bytes, its sidecar's n + 5 (<= 255)
        code, out, err = run_cli("render", d / "s.toml", "-o", d / ("é" * (n // 2) + "y" * (n % 2) + ".wav"))
        assert code == 0, err
    from sonify.files import OutputSet, clean_stale, temp_prefix

    name = "z" * 250 + ".wav"
    assert len(temp_prefix(name).encode()) + 12 <= 255 and f".~{os.getpid()}." in temp_prefix(name)
    outs = OutputSet()
    outs.output(d / name, "the output")
    with outs:
        tmp = outs.temp(d / name)
        assert len(tmp.name.encode()) <= 255
        stale = d / tmp.name.replace(f".~{os.getpid()}.", ".~999999999.")  # a dead process's leftover
        stale.write_bytes(b"")
        assert clean_stale(d) == [stale]
    assert (d / name).exists() and not list(d.glob(".*.tmp"))


def test_csv_text_cells_never_run_as_formulas(files, run_cli):
    d = files
    code, out, err = run_cli("trials", "make", "--factor", "distance_m=0.5,1", "--const", "meta.note==HYPERLINK(1)",
                             "--const", "meta.a=-x", "--const", "meta.b=@sum", "--const", "meta.n=-0.5",
                             "--const", "meta.p=+3", "-o", d / "t.csv")
    assert code == 0, err
    text = (d / "t.csv").read_text()
    head, row = text.splitlines()[:2]
    cells = dict(zip(head.split(","), row.split(",")))
    assert cells["meta.note"] == "'=HYPERLINK(1)" and cells["meta.a"] == "'-x" and cells["meta.b"] == "'@sum"
    assert cells["meta.n"] == "-0.5" and cells["meta.p"] == "+3"  # numbers stay numbers
    from sonify.experiments.trials import read_rows

    rows = read_rows(d / "t.csv")[1]
    assert rows[0]["meta.note"] == "=HYPERLINK(1)" and rows[0]["meta.n"] == "-0.5"  # read back as made


def test_manifest_quotes_text_cells(tmp_path):
    from sonify.experiments.manifest import MANIFEST_COLUMNS, write_manifest

    row = {k: None for k in MANIFEST_COLUMNS}
    row.update(trial_id="=cmd()", preset="-p.toml", duration_s=-0.5)
    write_manifest(tmp_path / "manifest.csv", [row])
    line = (tmp_path / "manifest.csv").read_text().splitlines()[1]
    assert line.startswith("'=cmd(),") and ",'-p.toml," in line and ",-0.5," in line


# --- fuzz: one small hypothesis test per input format -------------------------------------------------
def fuzz_run(run_cli, folder: Path, outputs: set[str], *argv, report_of=None):
    before = snapshot(folder)
    code, out, err = run_cli(*argv)
    ok_or_one_line(code, err, report_of)
    after = snapshot(folder)
    changed = {n for n in set(before) | set(after) if before.get(n) != after.get(n)}
    assert changed <= outputs, changed
    if code != 0:
        assert not (changed & outputs) or all(n in before for n in changed), changed
    return code


npz_values = st.one_of(st.just("text"), st.just(b"bytes"), st.floats(allow_nan=True, allow_infinity=True),
                       st.integers(-3, 3), st.just(1 + 2j), st.lists(st.floats(-5, 5), min_size=0, max_size=3),
                       st.just(np.datetime64("2024-01-01")), st.booleans())


@FUZZ
@given(key=st.sampled_from(["t", "distance", "confidence", "hfov_deg", "vfov_deg", "max_range_m", "camera_height_m",
                            "mask_x", "col_y"]), value=npz_values)
def test_fuzz_npz_grid_file(files, run_cli, key, value):
    path = files / "f.npz"
    try:
        grid_file(path, **{key: np.asarray(value)})
    except (TypeError, ValueError):
        return
    fuzz_run(run_cli, files, {"f.npz", "g.npz"}, "grid", path, "-o", files / "g.npz")


toml_values = st.recursive(st.one_of(st.integers(-10, 10), st.floats(-1e3, 1e3), st.text(max_size=5), st.booleans()),
                           lambda kids: st.lists(kids, max_size=3), max_leaves=6)


@FUZZ
@given(section=st.sampled_from(["scene", "camera", "object", "grid", "audio", "preset"]),
       key=st.sampled_from(["duration_s", "kind", "x_m", "hfov_deg", "rows", "name", "encoder", "z"]),
       value=toml_values, depth=st.integers(0, 40), garbage=st.sampled_from(["", "[", "x = ", "\x00", "[[object]]"]))
def test_fuzz_toml_scene_and_preset(files, run_cli, section, key, value, depth, garbage):
    text = f"[{section}]\n{key} = {json.dumps(value)}\nnest = {'[' * depth}{']' * depth}\n{garbage}\n"
    (files / "f.toml").write_text(text)
    fuzz_run(run_cli, files, {"f.toml", "g.npz"}, "grid", files / "f.toml", "-o", files / "g.npz", "--duration", "0.2")
    fuzz_run(run_cli, files, {"f.toml"}, "presets", "check", files / "f.toml")


@FUZZ
@given(data=st.dictionaries(st.sampled_from(list(full_calibration()) + ["focal_px", "baseline_m", "cx", "cy", "doffs"]),
                            st.one_of(st.floats(allow_nan=False), st.integers(-2, 2000), st.text(max_size=3),
                                      st.lists(st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=4), max_size=4)),
                            max_size=14),
       base=st.sampled_from(["short", "full", "none"]))
def test_fuzz_calibration_json(files, run_cli, data, base):
    start = {"short": dict(CAL), "full": full_calibration(), "none": {}}[base]
    (files / "f.json").write_text(json.dumps({**start, **data}))
    fuzz_run(run_cli, files, {"f.json", "g.npz"}, "grid", "--left", files / "v.png", "--right", files / "v.png",
             "--calib", files / "f.json", "-o", files / "g.npz")


@FUZZ
@given(cells=st.lists(st.lists(st.one_of(st.sampled_from(["a", "visual-system", "s.toml", "0.3", "-1", "=1+1", "",
                                                          "nan", "x.npz", '"', "v.png"]), st.text(max_size=4)),
                               min_size=1, max_size=6), min_size=0, max_size=4),
       header=st.sampled_from(["trial_id,preset,scene,duration_s", "trial_id,preset,grid", "trial_id,preset,left,right,calib",
                               "x", ""]))
def test_fuzz_trial_csv(files, run_cli, cells, header):
    text = header + "\n" + "\n".join(",".join(r) for r in cells) + "\n"
    (files / "f.csv").write_text(text)
    # trials check names every refused row, then one summary line (README, "trials check")
    fuzz_run(run_cli, files, {"f.csv"}, "trials", "check", files / "f.csv", report_of=files / "f.csv")


@FUZZ
@given(division=st.integers(0, 0xFFFF), tail=st.binary(max_size=24), cut=st.integers(0, 40))
def test_fuzz_midi_remote_script(files, run_cli, division, tail, cut):
    raw = bytearray((files / "x.mid").read_bytes())
    raw[12:14] = struct.pack(">H", division)
    body = bytes(raw[:len(raw) - cut]) + tail
    (files / "f.mid").write_bytes(body)
    fuzz_run(run_cli, files, {"f.mid", "o.wav", "o.json"}, "render", files / "s.toml", "--remote-script",
             files / "f.mid", "-o", files / "o.wav")


@FUZZ
@given(width=st.integers(0, 2**32 - 1), height=st.integers(0, 2**32 - 1), body=st.binary(max_size=64))
def test_fuzz_png_header(files, run_cli, width, height, body):
    png(files / "f.png", width, height, body)
    fuzz_run(run_cli, files, {"f.png", "g.npz"}, "grid", "--left", files / "f.png", "--right", files / "f.png",
             "--calib", files / "c.json", "-o", files / "g.npz")
