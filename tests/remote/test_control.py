"""Messages to actions and actions to state: Program Change with Bank Select, controls, notes,
channels; garbage never raises and never changes state wrongly."""

import mido
import pytest
from hypothesis import example, given, settings, strategies as st

from sonify.remote.control import ControlState, RemoteControl
from sonify.remote.map import QUIET, Action

from livetools import MemoryPort, PRESETS, cc, pc, program_map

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


def test_quiet_selects_the_quiet_preset_only_when_there_is_one():
    s = ControlState(n_presets=3, index=0, quiet_index=2)
    assert s.apply(Action(QUIET)) == "preset" and s.index == 2
    assert s.apply(Action(QUIET)) is None  # already quiet
    s = ControlState(n_presets=3, index=1)
    assert s.apply(Action(QUIET)) is None and s.index == 1


def test_volume_control_spans_the_map_range_and_unmute_only_unmutes():
    s = ControlState(n_presets=1, volume_min_db=-30.0, volume_max_db=6.0)
    assert s.apply(Action("volume", 0)) == "volume" and s.volume_db == -30.0
    assert s.apply(Action("volume", 127)) == "volume" and s.volume_db == 6.0
    assert s.volume_gain == pytest.approx(10 ** (6 / 20))
    assert s.apply(Action("volume", 127)) is None  # no change, no event
    assert s.apply(Action("volume", 128)) is None and s.volume_db == 6.0
    assert s.apply(Action("unmute")) is None and not s.muted
    assert s.apply(Action("mute")) == "mute" and s.muted
    assert s.apply(Action("unmute")) == "mute" and not s.muted


def test_feed_bytes_parses_a_stream_and_counts_stray_bytes():
    rc = RemoteControl(program_map())
    assert rc.feed_bytes(bytes([0xC0, 1, 0x90, 60, 100])) == 2
    assert rc.drain() == [Action("preset", 1), Action("next")]
    assert rc.feed_bytes(bytes([0x45, 0xC0, 2])) == 1  # a stray data byte first
    assert rc.counts["ignored"] == 1 and rc.drain() == [Action("preset", 2)]
    assert rc.feed_bytes(object()) == 0 and rc.counts["ignored"] == 2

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
@example("sysex", 0, 247, 0)       # found by hypothesis: F0 00 F7 is a whole sysex, not a bad byte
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
        # F0 … F7 is a whole sysex message: 0xF7 (247) there ends it, it is no bad data byte
        ends_sysex = kind == "sysex" and raw[-1] == 0xF7 and all(0 <= x <= 127 for x in raw[1:-1])
        if any(not 0 <= x <= 127 for x in raw[1:]) and not ends_sysex:
            assert rc.counts["ignored"] == before["ignored"] + 1
        return
    before = (s.index, s.volume_db, s.muted)
    for act in [rc.feed(msg)] + rc.drain():
        if act is not None:
            s.apply(act)
    if kind in ("pitchwheel", "sysex") or (kind == "program_change" and a >= 3):
        assert (s.index, s.volume_db, s.muted) == before
