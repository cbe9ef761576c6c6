"""Every input is an input (issue 25, item 2; docs/reliability.md): an output may not be any file a
command reads — a frame or the timestamps of a pairs or depth folder, a WAV prompt or preset a
remote map names, a trial's preset, a page of the contact sheet — and is refused in one line,
exit 2, with nothing written; ``demo -o`` never writes through a hard link into a file outside.
Each case runs the real command line (in-process) and compares every file before and after."""

import hashlib
import os
import shutil
from pathlib import Path

import mido
import pytest

from sonify.remote.script import write_midi_script

S = Path(__file__).resolve().parents[2] / "samples" / "stereo"
SCENE = '[scene]\nduration_s = 0.3\n[[object]]\nkind = "pole"\nx_m = 0.3\ny_m = 2.0\n'


def snapshot(d: Path) -> dict[str, str]:
    """Every file under ``d`` (relative name -> sha256), hidden temporaries included."""
    return {str(p.relative_to(d)): hashlib.sha256(p.read_bytes()).hexdigest() for p in d.rglob("*") if p.is_file()}


def refused(run_cli, d: Path, argv, needle: str):
    before = snapshot(d)
    code, out, err = run_cli(*argv)
    assert code == 2 and out == "" and len(err.splitlines()) == 1, (code, out, err)
    assert err.startswith("sonify: error: ") and needle in err and "Traceback" not in err, err
    assert snapshot(d) == before  # nothing written, nothing replaced, no temporary left
    return err


def pairs(d: Path, n: int = 2) -> Path:
    folder = d / "pairs"
    folder.mkdir()
    for i in range(n):
        for side in ("left", "right"):
            shutil.copy(S / f"street_{side}.png", folder / f"{i:03d}_{side}.png")
    (folder / "timestamps.csv").write_text("stem,t_s\n" + "".join(f"{i:03d},{i / 10}\n" for i in range(n)))
    return folder


def test_png_onto_a_frame_of_the_input_pairs_folder_is_refused(tmp_path, run_cli):
    p = pairs(tmp_path)
    err = refused(run_cli, tmp_path, ["render", p, "--calib", S / "street_calib.json", "-o", tmp_path / "o.wav",
                                      "--png", p / "000_left.png"], "000_left.png, a file of the input INPUT")
    assert "--png would overwrite" in err


def test_belt_onto_the_timestamps_of_the_pairs_folder_is_refused(tmp_path, run_cli):
    p = pairs(tmp_path)
    refused(run_cli, tmp_path, ["render", f"pairs:{p}", "--calib", S / "street_calib.json", "-o", tmp_path / "o.wav",
                                "--preset", "varde-belt", "--belt", p / "timestamps.csv"],
            "--belt would overwrite " + str(p / "timestamps.csv"))


def test_a_hard_link_or_symlink_to_a_frame_is_the_frame(tmp_path, run_cli):
    p = pairs(tmp_path)
    os.link(p / "001_right.png", tmp_path / "linked.png")
    os.symlink(p / "001_left.png", tmp_path / "sym.png")
    for name in ("linked.png", "sym.png"):
        refused(run_cli, tmp_path, ["render", p, "--calib", S / "street_calib.json", "-o", tmp_path / "o.wav",
                                    "--png", tmp_path / name], "a file of the input INPUT")


def test_grid_png_onto_a_depth_frame_is_refused(tmp_path, run_cli):
    p = pairs(tmp_path)
    depth = tmp_path / "depth"
    depth.mkdir()
    (depth / "000.png").write_bytes((S / "street_left.png").read_bytes())
    (depth / "timestamps.csv").write_text("stem,t_s\n000,0\n")
    refused(run_cli, tmp_path, ["grid", p, "--calib", S / "street_calib.json", "--depth", depth,
                                "-o", tmp_path / "g.npz", "--png", depth / "000.png"],
            "a file of the input --depth")
    refused(run_cli, tmp_path, ["grid", p, "--calib", S / "street_calib.json", "--depth", depth,
                                "-o", tmp_path / "g.npz", "--png", depth / "timestamps.csv"], "--png")


def remote_map(d: Path) -> Path:
    """A remote map announcing presets with WAV prompts (p.wav) and naming a preset file."""
    import numpy as np
    import soundfile as sf

    (d / "prompts").mkdir()
    sf.write(str(d / "prompts" / "p.wav"), 0.1 * np.sin(np.arange(4800) / 5.0), 48000)
    shutil.copy(d / "prompts" / "p.wav", d / "q.wav")
    m = d / "map.toml"
    m.write_text('[remote]\npresets = ["visual-system", "default"]\nannounce = "wav"\n'
                 f'[prompts]\n"visual-system" = "prompts/p.wav"\n"default" = "{d / "q.wav"}"\n')
    write_midi_script(d / "s.mid", [(0.1, mido.Message("program_change", program=1))])
    (d / "s.toml").write_text(SCENE)
    return m


def test_render_output_onto_a_remote_map_prompt_is_refused(tmp_path, run_cli):
    m = remote_map(tmp_path)
    for victim in (tmp_path / "prompts" / "p.wav", tmp_path / "q.wav"):
        refused(run_cli, tmp_path, ["render", tmp_path / "s.toml", "-o", victim, "--remote-script",
                                    tmp_path / "s.mid", "--remote-map", m], "would overwrite the input the prompt")


def test_live_record_onto_a_remote_map_prompt_is_refused_before_the_device(tmp_path, run_cli):
    m = remote_map(tmp_path)
    refused(run_cli, tmp_path, ["live", "--source", f"scene:{tmp_path / 's.toml'}", "--remote-map", m,
                                "--record", tmp_path / "prompts" / "p.wav"], "--record would overwrite the input the prompt")


def test_render_output_onto_a_preset_file_a_remote_map_lists_is_refused(tmp_path, run_cli):
    """The map lists a preset file mine.json; -o mine.wav would make its sidecar that file."""
    (tmp_path / "s.toml").write_text(SCENE)
    write_midi_script(tmp_path / "s.mid", [(0.1, mido.Message("program_change", program=1))])
    preset_json = tmp_path / "mine.json"
    preset_json.write_text("{}")
    (tmp_path / "map.toml").write_text(f'[remote]\npresets = ["visual-system", "{preset_json}"]\n')
    refused(run_cli, tmp_path, ["render", tmp_path / "s.toml", "-o", tmp_path / "mine.wav", "--remote-script",
                                tmp_path / "s.mid", "--remote-map", tmp_path / "map.toml"],
            "would overwrite the input the preset")


def stim_table(d: Path, n: int, extra: str = "") -> str:
    return ("trial_id,preset,azimuth_deg,elevation_deg,distance_m,duration_s,left,right,calib\n"
            + "".join(f"t{i:02d},visual-system,0,0,2,0.3,,,\n" for i in range(n)) + extra)


def test_a_contact_sheet_page_onto_a_trial_image_is_refused(tmp_path, run_cli):
    shutil.copy(S / "street_left.png", tmp_path / "s-p02.png")
    shutil.copy(S / "street_right.png", tmp_path / "r.png")
    shutil.copy(S / "street_calib.json", tmp_path / "c.json")
    table = tmp_path / "t.csv"
    table.write_text(stim_table(tmp_path, 30, f"st,visual-system,,,,,{tmp_path / 's-p02.png'},"
                                              f"{tmp_path / 'r.png'},{tmp_path / 'c.json'}\n"))
    out = tmp_path / "out"
    out.mkdir()
    refused(run_cli, tmp_path, ["stimuli", table, "-o", out, "--sheet", tmp_path / "s.png"],
            "the contact-sheet page s-p02.png would overwrite the input the left of")


def test_a_contact_sheet_page_onto_the_trial_table_is_refused(tmp_path, run_cli):
    table = tmp_path / "s-p01.png"  # a table with an odd name is still the table
    table.write_text(stim_table(tmp_path, 26))
    out = tmp_path / "out"
    out.mkdir()
    refused(run_cli, tmp_path, ["stimuli", table, "-o", out, "--sheet", tmp_path / "s.png"],
            "the contact-sheet page s-p01.png would overwrite the input the trial table")


def test_a_trial_preset_file_is_an_input(tmp_path, run_cli):
    out = tmp_path / "out"
    out.mkdir()
    preset = out / "t00.json"  # a trial's sidecar would replace the preset file its row names
    preset.write_text("{}")
    table = tmp_path / "t.csv"
    table.write_text("trial_id,preset,azimuth_deg,elevation_deg,distance_m,duration_s\n"
                     f"t00,{tmp_path / 'p.toml'},0,0,2,0.3\n")
    os.link(preset, tmp_path / "p.toml")
    refused(run_cli, tmp_path, ["stimuli", table, "-o", out], "would overwrite the input the preset of")


def test_demo_never_writes_through_a_hard_link(tmp_path, run_cli):
    out = tmp_path / "out"
    out.mkdir()
    names = ["demo.wav", "demo.json", "demo.png", "demo.belt.csv", "demo.belt.wav", "demo.belt.json"]
    victims = {}
    for n in names:
        v = tmp_path / f"outside-{n}"
        v.write_text(f"the user's own {n}")
        os.link(v, out / n)
        victims[v] = v.read_text()
    code, stdout, err = run_cli("demo", "-o", out)
    assert code == 0, err
    for v, text in victims.items():
        assert v.read_text() == text and v.stat().st_nlink == 1  # untouched, no longer linked
    for n in names:
        assert (out / n).stat().st_nlink == 1 and (out / n).stat().st_size > 0
        assert f"wrote {out / n}" in stdout
    assert not list(out.glob(".*.tmp"))
