"""One safety timeline offline and live: sensor_lost/sensor_resumed come from the input's own
timestamps by the live rule (no frame for more than DEFAULT_TIMEOUT_S), with or without a remote
script."""

import shutil
from pathlib import Path

import mido
import numpy as np
import pytest

from sonify.grid import DepthGrid, save_grids
from sonify.inputs.open import open_input
from sonify.pipeline import resolve
from sonify.preset import load_preset
from sonify.remote.map import RemoteMap
from sonify.remote.script import MidiScript, write_midi_script
from sonify.render.offline import render_offline
from sonify.render.scripted import render_offline_remote
from sonify.session.mixer import DEFAULT_TIMEOUT_S, LOST_REPEAT_S

STEREO = Path(__file__).resolve().parents[2] / "samples" / "stereo"


def _grid(t):
    d = np.full((15, 16), 3.0, np.float32)
    return DepthGrid(d, np.ones_like(d), 60.0, 45.0, t=t)


def _safety(events):
    return [(e["name"], e["t"]) for e in events if e["name"] in ("sensor_lost", "sensor_resumed")]


def _scripted(tl, r, tmp_path):
    """The same render with an unrelated remote script (a volume press: no switch)."""
    rmap = RemoteMap.default()
    path = tmp_path / "vol.mid"
    write_midi_script(path, [(0.05, mido.Message("note_on", note=1, velocity=1))])
    return render_offline_remote(tl, r, MidiScript(path), rmap)


def test_a_gap_in_a_grid_sequence_sounds_sensor_lost_then_resumed_with_or_without_a_script(tmp_path):
    times = [k / 15 for k in range(15)] + [3.1 + k / 15 for k in range(15)]  # 2.17 s without a frame
    save_grids(tmp_path / "gap.npz", [_grid(t) for t in times])
    r = resolve(load_preset("visual-system"))
    plain = render_offline(open_input(str(tmp_path / "gap.npz"), r), r)
    ev = _safety(plain.sidecar["events"])
    last, back = times[14], times[15]
    # lost at the first block after the timeout, repeated every LOST_REPEAT_S, resumed at the frame
    assert ev[0][0] == "sensor_lost" and last + DEFAULT_TIMEOUT_S < ev[0][1] <= last + DEFAULT_TIMEOUT_S + 1 / 15 + 1e-6
    assert ev[-1] == ("sensor_resumed", pytest.approx(back, abs=1e-4))
    assert [n for n, _ in ev] == ["sensor_lost"] * (1 + int((back - ev[0][1]) // LOST_REPEAT_S)) + ["sensor_resumed"]
    sr = plain.rendered.sample_rate
    voices = plain.rendered.audio
    quiet = voices[int((ev[0][1] + 0.8) * sr):int((back - 0.1) * sr)]  # after the earcon, before the return
    assert np.abs(quiet).max() < 0.01 * np.abs(voices[int(0.5 * sr):int(0.9 * sr)]).max()  # the voices faded out
    assert _safety(_scripted(open_input(str(tmp_path / "gap.npz"), r), r, tmp_path).sidecar["events"]) == ev


def test_a_steady_sequence_has_no_safety_events(tmp_path):
    save_grids(tmp_path / "steady.npz", [_grid(k / 15) for k in range(30)])
    r = resolve(load_preset("visual-system"))
    assert _safety(render_offline(open_input(str(tmp_path / "steady.npz"), r), r).sidecar["events"]) == []


def test_a_pairs_directory_with_a_2_1_s_gap_in_its_timestamps_renders_sensor_lost_and_resumed(tmp_path):
    pairs = tmp_path / "pairs"
    (pairs / "left").mkdir(parents=True)
    (pairs / "right").mkdir()
    times = [0.0, 0.1, 0.2, 2.3, 2.4]
    for i in range(len(times)):
        shutil.copy(STEREO / "street_left.png", pairs / "left" / f"{i:03d}.png")
        shutil.copy(STEREO / "street_right.png", pairs / "right" / f"{i:03d}.png")
    (pairs / "timestamps.csv").write_text("stem,t_s\n" + "".join(f"{i:03d},{t}\n" for i, t in enumerate(times)))
    r = resolve(load_preset("visual-system"))
    calib = str(STEREO / "street_calib.json")
    plain = render_offline(open_input(str(pairs), r, calib=calib), r)
    ev = _safety(plain.sidecar["events"])
    assert [n for n, _ in ev] == ["sensor_lost", "sensor_resumed"]
    assert 0.2 + DEFAULT_TIMEOUT_S < ev[0][1] < 0.2 + DEFAULT_TIMEOUT_S + 0.11 and ev[1][1] == pytest.approx(2.3, abs=1e-4)
    assert _safety(_scripted(open_input(str(pairs), r, calib=calib), r, tmp_path).sidecar["events"]) == ev
