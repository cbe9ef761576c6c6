"""Live says what happened: an unpaced device and a recording that falls behind each get a
warning line (and counts in the stats), events carry wall seconds beside audio seconds, every
remote action is one line on stderr, and pitches dropped at ``max_oscillators`` are counted.
Each test failed before these were reported."""

import json
import os
import subprocess
import sys
from pathlib import Path

import mido
import numpy as np
import pytest

from sonify.audio.engine import AudioEngine, AudioParams
from sonify.cues import Cues, Voice
from sonify.live.remote_log import LoggedState
from sonify.remote.control import ControlState
from sonify.remote.map import Action
from sonify.remote.script import write_midi_script

from livetools import alsa_null_home, write_scene

ROOT = Path(__file__).resolve().parents[2]


def test_an_unpaced_device_and_a_lagging_recording_are_said_and_counted(tmp_path):
    """The ALSA null device (as a user's ~/.asoundrc can make the default) runs far faster than
    real time: the console says so, the recording's zero-fill is said and counted, and events
    carry wall times that fall far behind their audio times."""
    home = alsa_null_home(tmp_path)      # skips without PortAudio
    scene = write_scene(tmp_path / "scene.toml", duration=3.0)
    script = tmp_path / "switch.mid"
    write_midi_script(script, [(0.5, mido.Message("program_change", program=1))])  # at 0.5 s of wall time
    rmap = tmp_path / "map.toml"
    rmap.write_text('[remote]\npresets = ["visual-system", "quiet"]\n')
    env = dict(os.environ, HOME=str(home), JACK_NO_START_SERVER="1",
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-m", "sonify", "live", "--source", f"scene:{scene}", "--device", "default", "--allow-unpaced",
                        "--duration", "1.0", "--record", str(tmp_path / "rec.wav"), "--stats", str(tmp_path / "st.json"),
                        "--remote-script", str(script), "--remote-map", str(rmap)],
                       env=env, capture_output=True, text=True, timeout=120)
    if r.returncode == 2 and "audio device" in r.stderr:
        pytest.skip(f"no ALSA null device here: {r.stderr.strip()}")
    assert r.returncode == 0, r.stderr
    stats = json.loads((tmp_path / "st.json").read_text())
    if stats["audio_s"] < 3 * stats["wall_s"]:
        pytest.skip(f"this null device ran near real time ({stats['audio_s']} s in {stats['wall_s']} s)")
    lines = r.stderr.splitlines()
    unpaced = [line for line in lines if "not paced" in line]
    assert len(unpaced) == 1 and unpaced[0].startswith("sonify: warning:"), r.stderr
    assert stats["unpaced"] is True and stats["warnings"]["unpaced"] == 1
    assert stats["pace"] == pytest.approx(stats["audio_s"] / stats["wall_s"], rel=0.05) and stats["pace"] > 3
    if stats["record_overflow_samples"]:
        behind = [line for line in lines if "recording fell behind" in line]
        assert 1 <= len(behind) <= 2 and stats["warnings"]["record_behind"] == len(behind), r.stderr
        assert stats["record_overflows"] >= 1
        assert f"{stats['record_overflow_samples']} samples" in behind[-1]   # the last line has the total
    ev = stats["events"]
    assert ev and all("t_wall" in e for e in ev)
    side = json.loads((tmp_path / "rec.json").read_text())
    assert side["events"] == ev and all(0 <= e["t_wall"] <= stats["wall_s"] + 0.5 for e in ev)
    assert "events" not in side["live"]["stats"]
    switch = [e for e in ev if e["name"] == "preset"]
    assert len(switch) == 1 and 0.45 <= switch[0]["t_wall"] <= 0.8, switch   # when it was pressed
    assert switch[0]["t"] > 2 * switch[0]["t_wall"]           # the audio clock far ahead by then
    assert "remote: preset 2 -> quiet" in lines


@pytest.mark.live
def test_a_paced_device_warns_of_nothing_and_its_events_keep_wall_time(tmp_path, jack_server):
    """On a paced JACK server: no warning, pace ~1, the scripted switch logged as one remote
    line, its event's wall time within a few blocks and the device latency of its audio time."""
    from sonify.live.session import LiveOptions, LiveSession

    script = tmp_path / "switch.mid"
    write_midi_script(script, [(1.0, mido.Message("program_change", program=1))])
    rmap = tmp_path / "map.toml"
    rmap.write_text('[remote]\npresets = ["visual-system", "quiet"]\n')
    lines = []
    opts = LiveOptions(source=f"scene:{write_scene(tmp_path / 'scene.toml', 3.0)}", device="JACK",
                       record=str(tmp_path / "rec.wav"), stats=str(tmp_path / "st.json"), duration_s=2.0,
                       remote_script=str(script), remote_map=str(rmap))
    stats = LiveSession(opts, log=lines.append).run()
    assert not [line for line in lines if "warning" in line], lines
    assert stats["unpaced"] is False and stats["warnings"] == {"unpaced": 0, "record_behind": 0}
    assert 0.8 < stats["pace"] < 1.3
    assert [line for line in lines if line.startswith("remote:")] == ["remote: preset 2 -> quiet"]
    ev = [e for e in stats["events"] if e["name"] == "preset"]
    assert len(ev) == 1 and abs(ev[0]["t_wall"] - ev[0]["t"]) < 0.2
    side = json.loads((tmp_path / "rec.json").read_text())
    assert [e["t_wall"] for e in side["events"] if e["name"] == "preset"] == [ev[0]["t_wall"]]


def test_every_remote_action_is_one_plain_line():
    lines = []
    s = LoggedState.of(ControlState(n_presets=3, index=0), ["visual-system", "varde-belt", "quiet"], lines.append)
    for a in (Action("next"), Action("next"), Action("previous"), Action("preset", 1), Action("volume_up"),
              Action("volume_down"), Action("volume_down"), Action("mute"), Action("unmute"), Action("unmute"),
              Action("volume", 127)):
        s.apply(a)
    assert lines == ["remote: next preset -> varde-belt", "remote: next preset -> quiet",
                     "remote: previous preset -> varde-belt", "remote: preset 2 -> varde-belt (again, announced)",
                     "remote: volume up -> +3 dB", "remote: volume down -> +0 dB", "remote: volume down -> -3 dB",
                     "remote: mute -> on", "remote: unmute -> off",
                     "remote: unmute -> no change (varde-belt, -3 dB)", "remote: volume 127/127 -> +6 dB"]
    assert (s.index, s.volume_db, s.muted) == (1, 6.0, False)   # the state itself as ControlState sets it


def test_pitches_dropped_at_the_oscillator_limit_are_counted_and_the_samples_unchanged():
    e = AudioEngine(AudioParams(max_oscillators=16), block=256)
    assert e.oscillator_limit() == {"max_oscillators": 16, "frames_over_limit": 0, "dropped_pitches": 0,
                                    "dropped_max": 0}
    crowd = Cues(0, [Voice(i, 100.0 + 7 * i, 0.01) for i in range(40)])
    e.set_cues(crowd)
    first = e.render(256).copy()
    e.set_cues(Cues(0.1, [Voice(i, 100.0 + 7 * i, 0.01) for i in range(10)]))  # within the limit
    e.render(256)
    e.set_cues(crowd)
    e.render(256)
    assert e.active_oscillators == 16
    assert e.oscillator_limit() == {"max_oscillators": 16, "frames_over_limit": 2, "dropped_pitches": 48,
                                    "dropped_max": 24}
    e.reset()
    assert e.oscillator_limit()["dropped_pitches"] == 48           # a session's totals
    # the samples are what the first 16 pitches alone would sound
    ref = AudioEngine(AudioParams(max_oscillators=16), block=256)
    ref.set_cues(Cues(0, [Voice(i, 100.0 + 7 * i, 0.01) for i in range(16)]))
    assert np.array_equal(first, ref.render(256))


def test_the_session_sums_the_limit_over_its_presets():
    from types import SimpleNamespace

    from sonify.live.session import oscillator_limit

    a, b = AudioEngine(AudioParams(max_oscillators=16), block=256), AudioEngine(AudioParams(), block=256)
    a.set_cues(Cues(0, [Voice(i, 200.0 + 5 * i, 0.01) for i in range(20)]))
    slots = [SimpleNamespace(name="a", engine=a), SimpleNamespace(name="b", engine=b)]
    assert oscillator_limit(slots) == {"frames_over_limit": 1, "dropped_pitches": 4, "dropped_max": 4,
                                       "max_oscillators": {"a": 16, "b": 256}}
