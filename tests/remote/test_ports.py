"""Live ports: a port that disappears is reopened and the state kept; no MIDI backend is a
one-line DeviceError; what C libraries print on fd 2 while listing is silenced."""

import os

import mido
import pytest

from sonify.errors import DeviceError
from sonify.remote.control import RemoteControl
from sonify.remote.map import Action
from sonify.remote.ports import PortReader, list_midi_inputs, open_midi_input

from livetools import MemoryPort, pc, program_map

def test_port_that_disappears_is_reopened_and_state_kept():
    import time

    rc = RemoteControl(program_map())
    plugged = {"on": True, "port": None}

    def opener():  # like mido.open_input: a new port object each time, or an error
        if not plugged["on"]:
            raise OSError("no such port")
        plugged["port"] = MemoryPort("remote")
        return plugged["port"]

    reader = PortReader(opener, rc, retry_s=0.05, log=lambda line: None).start()
    try:
        _wait(lambda: plugged["port"] is not None)
        plugged["port"].send(pc(1))
        _wait(lambda: rc.counts["actions"] == 1)
        plugged["port"].unplug()
        plugged["on"] = False
        _wait(lambda: reader.counts["lost"] >= 1)
        time.sleep(0.2)
        plugged["on"] = True
        _wait(lambda: reader.counts["opened"] >= 2)
        plugged["port"].send(pc(2))
        _wait(lambda: rc.counts["actions"] == 2)
    finally:
        reader.stop()
    assert rc.drain() == [Action("preset", 1), Action("preset", 2)]


def _wait(cond, timeout=5.0):
    import time

    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.01)


def test_a_port_that_goes_quiet_is_reopened_when_present_says_it_is_gone():
    """A real rtmidi port that is unplugged stops delivering rather than failing: ``present()``
    is what notices, and the reader reopens the port."""
    rc = RemoteControl(program_map())
    opened = []
    there = {"on": True}

    def opener():
        opened.append(MemoryPort(f"quiet {len(opened)}"))
        return opened[-1]

    reader = PortReader(opener, rc, present=lambda: there["on"], retry_s=0.05, log=lambda line: None).start()
    try:
        _wait(lambda: len(opened) == 1)
        there["on"] = False
        _wait(lambda: reader.counts["lost"] >= 1)
        there["on"] = True
        _wait(lambda: reader.counts["opened"] >= 2)
        opened[-1].send(pc(1))
        _wait(lambda: rc.counts["actions"] == 1)
    finally:
        reader.stop()
    assert opened[0].closed and opened[-1].closed  # the reader closes what it opened


def test_no_backend_is_one_line(monkeypatch):
    def broken():
        raise RuntimeError("ALSA: cannot open /dev/snd/seq")

    monkeypatch.setattr(mido, "get_input_names", broken)
    with pytest.raises(DeviceError) as e:
        list_midi_inputs()
    assert "\n" not in str(e.value) and "/dev/snd/seq" in str(e.value)

    def missing():
        raise ImportError("No module named 'rtmidi'")

    monkeypatch.setattr(mido, "get_input_names", missing)
    with pytest.raises(DeviceError, match="pip install python-rtmidi"):
        list_midi_inputs()


def test_open_by_part_of_the_name_and_a_missing_port_lists_the_others(monkeypatch):
    opened = []
    monkeypatch.setattr(mido, "get_input_names", lambda: ["Midi Through:0", "nanoKEY2:nanoKEY2 MIDI 1 24:0"])
    monkeypatch.setattr(mido, "open_input", lambda name: opened.append(name) or name)
    assert open_midi_input("nanokey") == "nanoKEY2:nanoKEY2 MIDI 1 24:0"
    assert open_midi_input("Midi Through:0") == "Midi Through:0"
    with pytest.raises(DeviceError, match="'foot' not found; available: Midi Through:0, nanoKEY2"):
        open_midi_input("foot")


def test_c_stderr_is_silenced_while_listing_and_restored_after(capfd, monkeypatch):
    def noisy():  # what libasound does when there is no ALSA sequencer
        os.write(2, b"ALSA lib seq_hw.c: cannot open\n")
        return ["port"]

    monkeypatch.setattr(mido, "get_input_names", noisy)
    assert list_midi_inputs() == ["port"]
    os.write(2, b"after\n")
    err = capfd.readouterr().err
    assert "ALSA" not in err and "after" in err
