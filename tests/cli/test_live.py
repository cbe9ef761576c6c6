"""`sonify live`: its flags, --device as an index or a name, the closing summary line, the listing
actions, and the one-line error without a source."""

import pytest

from sonify.cli.live import device_arg, summary
from sonify.cli.main import build_parser


def test_defaults():
    a = build_parser().parse_args(["live"])
    assert (a.source, a.preset, a.overrides, a.midi, a.remote_map, a.remote_script, a.calib, a.device) == \
        (None, "visual-system", [], None, None, None, None, None)
    assert (a.block, a.duration, a.record, a.stats, a.fps, a.timeout, a.list_devices, a.list_midi) == \
        (256, None, None, None, 15.0, 0.5, False, False)


def test_every_flag():
    a = build_parser().parse_args(["live", "--source", "scene:s.toml", "--preset", "lechal", "--set", "audio.ramp_ms=5",
                                   "--midi", "nano", "--remote-map", "m.toml", "--remote-script", "s.mid",
                                   "--calib", "c.json", "--device", "3", "--block", "512", "--duration", "2",
                                   "--record", "r.wav", "--stats", "s.json", "--fps", "15", "--timeout", "1"])
    assert (a.source, a.preset, a.overrides, a.midi, a.remote_map, a.remote_script, a.calib) == \
        ("scene:s.toml", "lechal", ["audio.ramp_ms=5"], "nano", "m.toml", "s.mid", "c.json")
    assert (a.device, a.block, a.duration, a.record, a.stats, a.fps, a.timeout) == \
        ("3", 512, 2.0, "r.wav", "s.json", 15.0, 1.0)


@pytest.mark.parametrize("text, value", [(None, None), ("3", 3), ("12", 12), ("JACK", "JACK"), ("hw:1", "hw:1"),
                                         ("-1", "-1")])
def test_device_arg(text, value):
    assert device_arg(text) == value


def stats(load_p99, lat_p99):
    return {"wall_s": 2.04, "frames": {"applied": 60}, "underruns": 1, "callback_load": {"p99": load_p99},
            "latency_s": {"p99": lat_p99}, "sensor_lost": 0, "preset": {"end": "lechal"}}


def test_summary():
    assert summary(stats(0.0412, 0.0305)) == ("stopped after 2.0 s: 60 frames, 1 underruns, callback load p99 4.1 %, "
                                              "latency p99 30.5 ms, sensor lost 0 times, preset lechal")
    assert "callback load p99 n/a, latency p99 n/a," in summary(stats(None, None))


def test_needs_a_source(run_cli):
    code, out, err = run_cli("live")
    assert code == 2 and out == "" and err == ("sonify: error: sonify live needs --source SRC (camera:0, video:FILE, "
                                               "pairs:DIR, scene:FILE, recording:FILE)\n")


def test_list_devices_and_midi_when_there_are_none(run_cli, monkeypatch):
    import sonify.live.devices as devices
    import sonify.remote.ports as ports

    monkeypatch.setattr(devices, "list_devices", lambda: [])
    monkeypatch.setattr(ports, "list_midi_inputs", lambda: [])
    assert run_cli("live", "--list-devices") == (0, "no audio output devices\n", "")
    assert run_cli("live", "--list-midi") == (0, "no MIDI input ports\n", "")
    monkeypatch.setattr(ports, "list_midi_inputs", lambda: ["0: nanoKONTROL", "1: Through"])
    assert run_cli("live", "--list-midi") == (0, "0: nanoKONTROL\n1: Through\n", "")
