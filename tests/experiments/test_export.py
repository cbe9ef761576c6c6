"""``sonify trials export --psychopy`` and the batch's ``methods.json``/``methods.md``, read back as
an experiment builder and a methods section would."""

import csv
import json
import re

import numpy as np
import pytest
import soundfile as sf

from sonify.files import sha256_file


def psychopy_accepts(names):
    """PsychoPy's importConditions header rule, reimplemented: no empty name, no duplicate, and
    each a valid variable name: a string that does not start with a digit and has no character
    matched by the regular expression ``\\W`` (punctuation or space)."""
    if not all(names) or len(set(names)) != len(names):
        return False
    return all(isinstance(n, str) and not n[0].isdigit() and not re.search(r"\W", n) for n in names)


def test_the_rule_itself():
    assert psychopy_accepts(["trial_id", "meta_rep", "sound_file"])
    assert not psychopy_accepts(["trial_id", "meta.rep"]) and not psychopy_accepts(["a b"])
    assert not psychopy_accepts(["0x"]) and not psychopy_accepts(["a", "a"]) and not psychopy_accepts(["a", ""])


TABLE = ("trial_id,preset,azimuth_deg,elevation_deg,distance_m,duration_s,set.audio.pan_law,meta.rep,meta.label\n"
         "a,visual-system,-20,0,1,0.2,itd_ild,1,=left\nb,visual-system,20,0,2,0.2,equal_power,2,right\n")


def test_a_rendered_table_exports_to_a_conditions_file_psychopy_and_csv_read(tmp_path, run_cli):
    (tmp_path / "t.csv").write_text(TABLE)
    exp = tmp_path / "experiment"
    assert run_cli("stimuli", tmp_path / "t.csv", "-o", exp / "stim", "--progress", "none")[0] == 0
    original = next(csv.reader(open(tmp_path / "t.csv")))
    assert not psychopy_accepts(original)  # why the export exists: the table's own header is refused
    code, out, err = run_cli("trials", "export", "--psychopy", tmp_path / "t.csv", "--stimuli", exp / "stim",
                             "-o", exp / "conditions.csv")
    assert code == 0 and "wrote" in out, err
    with open(exp / "conditions.csv", newline="") as f:
        header = next(csv.reader(f))
        f.seek(0)
        rows = list(csv.DictReader(f))
    assert psychopy_accepts(header)
    assert header == ["trial_id", "preset", "azimuth_deg", "elevation_deg", "distance_m", "duration_s",
                      "set_audio_pan_law", "meta_rep", "meta_label", "sound_file"]
    assert [r["trial_id"] for r in rows] == ["a", "b"] and [r["meta_rep"] for r in rows] == ["1", "2"]
    assert rows[0]["meta_label"] == "'=left"  # a formula-like cell stays text (sonify.csvcells)
    manifest = {r["trial_id"]: r for r in csv.DictReader(open(exp / "stim" / "manifest.csv"))}
    for r in rows:  # relative to the experiment folder, the trial's own WAV
        assert r["sound_file"] == f"stim/{r['trial_id']}.wav"
        assert sha256_file(exp / r["sound_file"]) == manifest[r["trial_id"]]["sha256"]


def test_headers_that_would_collide_or_missing_sounds_are_one_line_errors(tmp_path, run_cli):
    (tmp_path / "t.csv").write_text("trial_id,preset,distance_m,meta.a_b,meta.a.b\nx,visual-system,1,1,2\n")
    code, out, err = run_cli("trials", "export", "--psychopy", tmp_path / "t.csv", "--stimuli", tmp_path,
                             "-o", tmp_path / "c.csv")
    assert code == 2 and err.count("\n") == 1 and "would both be 'meta_a_b'" in err, err
    (tmp_path / "u.csv").write_text("trial_id,preset,distance_m\nx,visual-system,1\n")
    code, out, err = run_cli("trials", "export", "--psychopy", tmp_path / "u.csv", "-o", tmp_path / "c.csv")
    assert code == 2 and "row 1 (trial x)" in err and "no such stimulus; render the table first" in err
    code, out, err = run_cli("trials", "export", tmp_path / "u.csv", "-o", tmp_path / "c.csv")
    assert code == 2 and "needs a format: --psychopy" in err
    assert not (tmp_path / "c.csv").exists()


def test_methods_json_states_what_the_wavs_hold(tmp_path, run_cli):
    (tmp_path / "t.csv").write_text(TABLE)
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"headphone": "HD 650", "db_spl_at_0dbfs": {"left": 100, "right": 100}}))
    out = tmp_path / "stim"
    assert run_cli("stimuli", tmp_path / "t.csv", "-o", out, "--calibration", cal, "--progress", "none")[0] == 0
    m = json.loads((out / "methods.json").read_text())
    import sonify

    assert m["software"]["sonify"] == sonify.__version__ and m["sample_rate_hz"] == [48000]
    assert m["calibration"]["db_spl_at_0dbfs"] == {"left": 100.0, "right": 100.0} and m["reference_spl"] == [88.0]
    assert m["ramp"]["ms"] == [10.0] and "raised cosine" in m["ramp"]["shape"]
    assert "Woodworth" in m["pan_laws"]["itd_ild"] and "no ITD" in m["pan_laws"]["equal_power"]
    md = (out / "methods.md").read_text()
    assert "HD 650" in md and "Woodworth" in md and "| a | -20 | 0 | 329.628 |" in md
    for s in m["stimuli"]:  # each stimulus's tone and ILD, measured on its WAV's steady part
        (tone,) = s["tones"]
        x, sr = sf.read(str(out / s["file"]))
        x = x[len(x) // 4: 3 * len(x) // 4]
        spectrum = np.abs(np.fft.rfft(x[:, 0] * np.hanning(len(x))))
        assert np.fft.rfftfreq(len(x), 1 / sr)[spectrum.argmax()] == pytest.approx(tone["freq_hz"], abs=sr / len(x))
        rms = np.sqrt(np.mean(x ** 2, axis=0))
        assert 20 * np.log10(rms[1] / rms[0]) == pytest.approx(tone["ild_db"], abs=0.05)
        peak = np.abs(x).max(axis=0)  # the sidecar's vocabulary: the peak per ear, dBFS
        assert 20 * np.log10(peak) == pytest.approx([tone["left_dbfs"], tone["right_dbfs"]], abs=0.05)
    assert m["stimuli"][0]["onset_delay_us"]["right"] > 0 and m["stimuli"][1]["onset_delay_us"] is None
