"""Live options: each mistake is one line naming the option, found before anything opens."""

import pytest

from sonify.errors import InputError, ParameterError
from sonify.live.options import DEFAULT_BLOCK, LiveOptions


@pytest.mark.parametrize("kw, message", [
    ({"block": 8}, "--block 8 is not allowed: must be 16..8192 samples"),
    ({"block": 9000}, "--block 9000"),
    ({"block": 256.0}, "--block 256.0"),
    ({"duration_s": 0.0}, "--duration 0.0 is not allowed"),
    ({"duration_s": float("nan")}, "--duration nan"),
    ({"duration_s": 24 * 3600 + 1}, "--duration 86401"),
    ({"fps": 0.0}, "--fps 0.0 is not allowed"),
    ({"fps": 241.0}, "--fps 241.0"),
    ({"record": "walk.flac"}, "walk.flac: --record must end in .wav"),
    ({"stats": "stats.txt"}, "stats.txt: --stats must end in .json"),
    ({"belt_record": "belt.json"}, "belt.json: --belt-record must end in .csv"),
    ({"record_grids": "grids.csv"}, "grids.csv: --record-grids must end in .npz"),
    ({"belt_out": "belt:3"}, "--belt-out 'belt:3' is not allowed"),
    ({"belt_out": "serial:/dev/ttyUSB0,0"}, "--belt-out serial:/dev/ttyUSB0,0: the baud rate"),
])
def test_out_of_range_options_name_themselves(kw, message):
    with pytest.raises(ParameterError) as e:
        LiveOptions(source="scene:x.toml", **kw).check()
    assert message in str(e.value) and "\n" not in str(e.value)


def test_outputs_need_an_existing_folder_and_stats_must_not_overwrite_the_sidecar(tmp_path):
    with pytest.raises(InputError, match="output folder .*nope does not exist"):
        LiveOptions(record=str(tmp_path / "nope" / "walk.wav")).check()
    with pytest.raises(ParameterError, match="would overwrite the sidecar"):
        LiveOptions(record=str(tmp_path / "walk.wav"), stats=str(tmp_path / "walk.json")).check()
    LiveOptions(record=str(tmp_path / "walk.wav"), stats=str(tmp_path / "stats.json")).check()


def test_defaults_pass_and_the_limits_themselves_are_allowed():
    LiveOptions().check()
    assert LiveOptions().block == DEFAULT_BLOCK == 256
    LiveOptions(block=16, duration_s=24 * 3600.0, fps=240.0).check()
    LiveOptions(block=8192, duration_s=0.001, fps=0.5).check()


def test_remote_is_on_when_a_port_a_script_or_a_map_is_named():
    assert not LiveOptions().remote
    assert LiveOptions(midi="nanoKEY").remote
    assert LiveOptions(remote_script="presses.mid").remote
    assert LiveOptions(remote_map="map.toml").remote
