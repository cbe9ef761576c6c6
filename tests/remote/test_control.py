"""The MIDI remote: mapping files, messages to actions, garbage never changes state wrongly."""

import mido
import pytest
from hypothesis import given, settings, strategies as st

from sonify.errors import InputError, ParameterError
from sonify.remote.control import (Action, ControlState, MemoryPort, MidiScript, PortReader, RemoteControl, RemoteMap,
                           write_midi_script)

PRESETS = ("visual-system", "default", "quiet")


def program_map(**kw):
    table = {"remote": {"presets": list(PRESETS), "channel": "any"}, "program": {"enabled": True, "bank_select": True},
             "cc": {"7": "volume", "20": "volume_up", "21": "volume_down"},
             "notes": {"60": "next", "62": "previous", "64": "mute"}}
    table.update(kw)
    return RemoteMap.from_table(table, "test map")


def pc(program, channel=0):
    return mido.Message("program_change", program=program, channel=channel)


def cc(control, value, channel=0):
    return mido.Message("control_change", control=control, value=value, channel=channel)


def test_sample_maps_load():
    for name in ("four-button", "program-change"):
        m = RemoteMap.load(f"samples/remote/{name}.toml")
        assert m.presets and (m.cc or m.notes)
    assert RemoteMap.default().presets == PRESETS


def test_program_change_with_bank_select_picks_the_index():
    rc = RemoteControl(program_map(), n_presets=300)
    assert rc.feed(pc(2)) == Action("preset", 2)
    rc.feed(cc(0, 0))
    rc.feed(cc(32, 1))       # bank 1: index = 128 + program
    assert rc.feed(pc(5)) == Action("preset", 133)
    rc.feed(cc(32, 3))
    assert rc.feed(pc(0)) is None and rc.counts["unmapped"] == 1  # 384 is beyond the list


def test_cc_notes_and_state():
    rm = program_map()
    rc = RemoteControl(rm)
    s = ControlState.for_map(rm, 3, 0, quiet_index=2)
    for msg in (mido.Message("note_on", note=60, velocity=90), mido.Message("note_off", note=60),
                mido.Message("note_on", note=60, velocity=0), cc(7, 127), cc(21, 100), cc(21, 10),
                mido.Message("note_on", note=64, velocity=1)):
        rc.feed(msg)
    results = [s.apply(a) for a in rc.drain()]
    assert results == ["preset", "volume", "volume", "mute"]
    assert s.index == 1 and s.volume_db == pytest.approx(6.0 - 3.0) and s.muted
    assert s.apply(Action("next")) == "preset" and s.apply(Action("next")) == "preset" and s.index == 0
    assert s.apply(Action("previous")) == "preset" and s.index == 2
    assert s.apply(Action("preset", 2)) == "announce"  # asking for the current one says it again
    for _ in range(40):
        s.apply(Action("volume_up"))
    assert s.volume_db == rm.volume_max_db


def test_channel_filter_and_unmapped_counts():
    rm = program_map(remote={"presets": list(PRESETS), "channel": 2})
    rc = RemoteControl(rm)
    assert rc.feed(pc(1, channel=0)) is None
    assert rc.feed(pc(1, channel=1)) == Action("preset", 1)
    rc.feed(mido.Message("sysex", data=[1, 2, 3]))
    rc.feed(mido.Message("clock"))
    rc.feed(cc(99, 100, channel=1))
    assert rc.counts == {"received": 5, "actions": 1, "ignored": 0, "unmapped": 4}


@pytest.mark.parametrize("table, message", [
    ({"remote": {"channel": 17}}, "channel = 17"),
    ({"remote": {"announce": "shout"}}, "announce = 'shout'"),
    ({"cc": {"7": "louder"}}, "7 = 'louder'"),
    ({"cc": {"0": "volume"}}, "Bank Select"),
    ({"notes": {"200": "next"}}, "key '200'"),
    ({"volume": {"min_db": 5, "max_db": 0}}, "max_db = 0"),
    ({"wobble": {}}, "unknown table [wobble]"),
    ({"remote": {"announce": "wav"}}, "needs a [prompts] table"),
])
def test_bad_maps_name_the_key(table, message):
    with pytest.raises(ParameterError, match=None) as e:
        RemoteMap.from_table(table, "m.toml")
    assert message in str(e.value) and "m.toml" in str(e.value)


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


# --- garbage -------------------------------------------------------------------------------------------

junk = st.one_of(st.binary(max_size=12), st.lists(st.integers(-300, 300), max_size=6), st.none(), st.integers(),
                 st.text(max_size=5), st.floats(allow_nan=True), st.dictionaries(st.text(max_size=3), st.integers()))


def mapped_effect(state, action):
    before = (state.index, state.volume_db, state.muted)
    state.apply(action)
    return before != (state.index, state.volume_db, state.muted)


@settings(max_examples=300, deadline=None)
@given(st.lists(junk, max_size=30))
def test_garbage_objects_and_bytes_never_raise_and_never_act_wrongly(items):
    """Anything fed in: no exception; every action it yields is one the map allows; the counts add
    up; and the state stays within its limits."""
    rm = program_map()
    rc = RemoteControl(rm)
    s = ControlState.for_map(rm, 3, 0, quiet_index=2)
    for x in items:
        rc.feed(x)
        if isinstance(x, bytes):
            rc.feed_bytes(x)
    c = rc.counts
    assert c["actions"] + c["ignored"] + c["unmapped"] <= c["received"]
    for a in rc.drain():
        assert a.kind in ("preset", "volume", "volume_up", "volume_down", "next", "previous", "mute")
        if a.kind == "preset":
            assert 0 <= a.value < 3
        s.apply(a)
    assert 0 <= s.index < 3 and rm.volume_min_db <= s.volume_db <= rm.volume_max_db


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(0, 255), max_size=64))
def test_random_byte_streams_through_a_port_only_do_what_their_messages_say(data):
    """Random bytes through a port's parser: the actions taken are exactly those of the valid
    mapped messages the parser found, in order; everything else changes nothing."""
    rm = program_map()
    port = MemoryPort("garbage")
    port.send_raw(bytes(data))
    msgs = list(port.iter_pending())
    rc = RemoteControl(rm)
    for m in msgs:
        rc.feed(m)
    expected = []
    bank = {}
    for m in msgs:
        ch = getattr(m, "channel", None)
        if m.type == "control_change" and m.control in (0, 32):
            bank.setdefault(ch, [0, 0])[0 if m.control == 0 else 1] = m.value
        elif m.type == "program_change":
            msb, lsb = bank.get(ch, [0, 0])
            index = (msb * 128 + lsb) * 128 + m.program
            if index < 3:
                expected.append(Action("preset", index))
        elif m.type == "control_change" and m.control == 7:
            expected.append(Action("volume", m.value))
        elif m.type == "control_change" and m.control in (20, 21) and m.value >= 64:
            expected.append(Action("volume_up" if m.control == 20 else "volume_down"))
        elif m.type == "note_on" and m.velocity > 0 and m.note in (60, 62, 64):
            expected.append(Action({60: "next", 62: "previous", 64: "mute"}[m.note]))
    assert rc.drain() == expected


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(["program_change", "control_change", "note_on", "pitchwheel", "sysex"]),
       st.integers(-1000, 1000), st.integers(-1000, 1000), st.integers(-5, 20))
def test_out_of_range_values_are_ignored_without_a_state_change(kind, a, b, channel):
    """Messages with values mido refuses (it raises ValueError/TypeError) never reach the state;
    given as bytes, out-of-range data bytes are counted as ignored."""
    rm = program_map()
    rc = RemoteControl(rm)
    s = ControlState.for_map(rm, 3, 1)
    fields = {"program_change": {"program": a}, "control_change": {"control": a, "value": b},
              "note_on": {"note": a, "velocity": b}, "pitchwheel": {"pitch": a * 10}, "sysex": {"data": [a, b]}}[kind]
    if kind != "sysex":
        fields["channel"] = channel
    try:
        msg = mido.Message(kind, **fields)
    except (ValueError, TypeError):
        status = {"program_change": 0xC0, "control_change": 0xB0, "note_on": 0x90, "pitchwheel": 0xE0,
                  "sysex": 0xF0}[kind]
        raw = [status | (channel & 0x0F), a, b][: 2 if kind == "program_change" else 3]
        before = dict(rc.counts)
        assert rc.feed(raw) is None or all(0 <= x <= 127 for x in raw[1:])
        if any(not 0 <= x <= 127 for x in raw[1:]):
            assert rc.counts["ignored"] == before["ignored"] + 1
        return
    before = (s.index, s.volume_db, s.muted)
    for act in [rc.feed(msg)] + rc.drain():
        if act is not None:
            s.apply(act)
    if kind in ("pitchwheel", "sysex") or (kind == "program_change" and a >= 3):
        assert (s.index, s.volume_db, s.muted) == before
