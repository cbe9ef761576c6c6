"""The remote map: sample and built-in maps load, every bad map names its file and key, and the
values a map holds are the ones the file says (channel 1..16 stored 0-based, prompts relative to
the map's folder)."""

from pathlib import Path

import pytest

from sonify.errors import ParameterError
from sonify.remote.map import CC_ACTIONS, NOTE_ACTIONS, QUIET, TRIGGERS, RemoteMap

from livetools import PRESETS

def test_sample_maps_load():
    for name in ("four-button", "program-change"):
        m = RemoteMap.load(f"samples/remote/{name}.toml")
        assert m.presets and (m.cc or m.notes)
    assert RemoteMap.default().presets == PRESETS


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


def test_channel_is_stored_zero_based_and_any_is_none():
    assert RemoteMap.from_table({"remote": {"channel": 1}}, "m").channel == 0
    assert RemoteMap.from_table({"remote": {"channel": 16}}, "m").channel == 15
    assert RemoteMap.from_table({"remote": {"channel": "any"}}, "m").channel is None
    for bad in (0, 17, True, "2"):
        with pytest.raises(ParameterError, match="channel"):
            RemoteMap.from_table({"remote": {"channel": bad}}, "m")


def test_prompts_are_relative_to_the_map_file(tmp_path):
    (tmp_path / "maps").mkdir()
    path = tmp_path / "maps" / "m.toml"
    path.write_text('[remote]\npresets = ["default"]\nannounce = "wav"\n'
                    '[prompts]\ndefault = "prompts/default.wav"\nquiet = "/abs/quiet.wav"\n')
    m = RemoteMap.load(path)
    assert m.announce == "wav" and m.origin == str(path)
    assert Path(m.prompts["default"]) == tmp_path / "maps" / "prompts" / "default.wav"
    assert m.prompts["quiet"] == "/abs/quiet.wav"


def test_bank_select_off_frees_controls_0_and_32_and_volume_limits_are_checked():
    m = RemoteMap.from_table({"program": {"bank_select": False}, "cc": {"0": "next", "32": "volume"}}, "m")
    assert m.cc == {0: "next", 32: "volume"} and not m.bank_select and m.program
    m = RemoteMap.from_table({"volume": {"min_db": -12, "max_db": 0, "step_db": 4}}, "m")
    assert (m.volume_min_db, m.volume_max_db, m.volume_step_db) == (-12.0, 0.0, 4.0)
    with pytest.raises(ParameterError, match="step_db = 13"):
        RemoteMap.from_table({"volume": {"min_db": -12, "max_db": 0, "step_db": 13}}, "m")


def test_the_action_vocabulary():
    """Notes can trigger every trigger; only a control change can set the volume continuously."""
    assert QUIET in TRIGGERS and set(NOTE_ACTIONS) == set(TRIGGERS)
    assert set(CC_ACTIONS) - set(NOTE_ACTIONS) == {"volume"}
    with pytest.raises(ParameterError, match="'volume'"):
        RemoteMap.from_table({"notes": {"60": "volume"}}, "m")
