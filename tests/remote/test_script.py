"""Scripted presses: a MIDI file round-trips with its times; played on a clock, each message is
fed when its time comes, not before."""

import threading
import time

import mido
import pytest

from sonify.errors import InputError
from sonify.remote.control import RemoteControl
from sonify.remote.map import Action
from sonify.remote.script import MidiScript, write_midi_script

from livetools import cc, pc, program_map

def test_midi_script_round_trip(tmp_path):
    path = tmp_path / "s.mid"
    write_midi_script(path, [(0.5, pc(1)), (1.25, cc(7, 64)), (2.0, mido.Message("note_on", note=60, velocity=80))])
    script = MidiScript(path)
    assert [round(t, 3) for t, _ in script.events] == [0.5, 1.25, 2.0]
    rc = RemoteControl(program_map())
    assert script.feed_until(1.0, rc) == 1 and rc.drain() == [Action("preset", 1)]
    assert script.feed_until(5.0, rc) == 2
    bad = tmp_path / "bad.mid"
    bad.write_bytes(b"MThd garbage")
    with pytest.raises(InputError, match="bad.mid"):
        MidiScript(bad)


def test_missing_midi_file_is_one_line():
    with pytest.raises(InputError, match="no such MIDI file"):
        MidiScript("nope.mid")


def test_tempo_does_not_change_the_times(tmp_path):
    path = tmp_path / "slow.mid"
    write_midi_script(path, [(0.75, pc(2)), (3.0, pc(0))], tempo_bpm=47.0)
    assert [round(t, 3) for t, _ in MidiScript(path).events] == [0.75, 3.0]


def test_play_feeds_each_message_when_its_time_comes(tmp_path):
    path = tmp_path / "s.mid"
    write_midi_script(path, [(0.2, pc(1)), (0.5, pc(2))])
    script = MidiScript(path)
    rc = RemoteControl(program_map())
    now = {"t": 0.0}
    stop = threading.Event()
    th = script.play(rc, lambda: now["t"], stop)
    try:
        time.sleep(0.15)
        assert rc.counts["received"] == 0  # the clock has not reached 0.2 s
        now["t"] = 0.3
        _wait(lambda: rc.counts["received"] == 1)
        time.sleep(0.15)
        assert rc.counts["received"] == 1
        now["t"] = 0.5
        _wait(lambda: rc.counts["received"] == 2)
    finally:
        stop.set()
        th.join(2.0)
    assert not th.is_alive() and rc.drain() == [Action("preset", 1), Action("preset", 2)]


def _wait(cond, timeout=5.0):
    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.01)
