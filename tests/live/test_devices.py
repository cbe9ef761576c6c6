"""The audio output side: sounddevice is imported only when audio starts (nothing else in
``sonify.live`` needs PortAudio), a missing library or device is one line saying what to do, and
the device list marks the default output."""

import subprocess
import sys
import types

import pytest

from sonify.errors import DeviceError
from sonify.live.devices import import_sounddevice, list_devices, open_output


def test_importing_the_live_package_does_not_import_sounddevice():
    code = ("import sys\n"
            "import sonify.live.session, sonify.live.sources, sonify.live.options, sonify.live.devices\n"
            "import sonify.live.recorder, sonify.live.realtime, sonify.cli.main\n"
            "assert 'sounddevice' not in sys.modules, 'sounddevice imported'\n"
            "import sonify.live.devices as d\n"
            "d.import_sounddevice()\n"
            "assert 'sounddevice' in sys.modules\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]


class _Raising:
    """A meta-path finder that makes ``import sounddevice`` fail as a wheel without PortAudio does."""

    def find_spec(self, name, path=None, target=None):
        if name == "sounddevice":
            raise OSError("PortAudio library not found")
        return None


def test_no_portaudio_library_is_one_line_naming_the_package(monkeypatch):
    monkeypatch.delitem(sys.modules, "sounddevice", raising=False)
    monkeypatch.setattr(sys, "meta_path", [_Raising()] + sys.meta_path)
    with pytest.raises(DeviceError) as e:
        import_sounddevice()
    assert "apt-get install libportaudio2" in str(e.value) and "\n" not in str(e.value)


def test_no_sounddevice_is_one_line_naming_the_pip_package(monkeypatch):
    monkeypatch.setitem(sys.modules, "sounddevice", None)  # import raises ImportError
    with pytest.raises(DeviceError, match="pip install sounddevice"):
        import_sounddevice()


def fake_sounddevice(refuse=False):
    sd = types.ModuleType("sounddevice")
    apis = [{"name": "ALSA"}, {"name": "JACK Audio Connection Kit"}]
    devices = [
        {"index": 0, "name": "mic", "hostapi": 0, "max_output_channels": 0, "default_samplerate": 44100.0},
        {"index": 1, "name": "hw:0", "hostapi": 0, "max_output_channels": 2, "default_samplerate": 44100.0},
        {"index": 2, "name": "system", "hostapi": 1, "max_output_channels": 8, "default_samplerate": 48000.0},
    ]
    sd.query_hostapis = lambda index=None: apis if index is None else apis[index]
    sd.query_devices = lambda device=None: devices if device is None else devices[device]
    sd.default = types.SimpleNamespace(device=[0, 2])

    class PortAudioError(Exception):
        pass

    class OutputStream:
        def __init__(self, **kw):
            if refuse:
                raise PortAudioError("Invalid number of channels")
            self.kw, self.device = kw, 2

    sd.PortAudioError, sd.OutputStream = PortAudioError, OutputStream
    return sd


def test_list_devices_shows_outputs_only_and_marks_the_default(monkeypatch):
    monkeypatch.setitem(sys.modules, "sounddevice", fake_sounddevice())
    assert list_devices() == ["1: hw:0 [ALSA], 2 out, 44100 Hz",
                              "2: system [JACK Audio Connection Kit], 8 out, 48000 Hz (default)"]


def test_open_output_asks_for_stereo_float32_blocks_and_names_the_device():
    sd = fake_sounddevice()
    cb = lambda *a: None
    stream, name = open_output(sd, 48000, 256, "JACK", "low", cb)
    assert name == "system [JACK Audio Connection Kit]"
    assert stream.kw == {"samplerate": 48000, "blocksize": 256, "device": "JACK", "channels": 2,
                         "dtype": "float32", "callback": cb, "latency": "low"}


def test_a_refused_device_is_one_line_pointing_at_the_list():
    with pytest.raises(DeviceError) as e:
        open_output(fake_sounddevice(refuse=True), 48000, 256, 7, "low", lambda *a: None)
    msg = str(e.value)
    assert msg.startswith("audio device 7: Invalid number of channels") and "--list-devices" in msg
    with pytest.raises(DeviceError, match=r"audio device \(default\)"):
        open_output(fake_sounddevice(refuse=True), 48000, 256, None, "low", lambda *a: None)


def test_no_device_and_a_name_that_matches_none_are_plain_words():
    """PortAudio's "Error querying device -1" (no output device at all) and sounddevice's "No
    output device matching" become a line that says what to do."""
    from sonify.live.devices import device_error

    msg = str(device_error(None, Exception("Error querying device -1")))
    assert msg.startswith("no audio output device found: ") and "--device" in msg and "sonify render" in msg
    assert "-1" not in msg
    msg = str(device_error("usb", ValueError("No output device matching 'usb'")))
    assert msg == "no audio output device matches --device 'usb': see sonify live --list-devices for the ones there are"
    assert str(device_error(7, Exception("Invalid number of channels"))).startswith("audio device 7: Invalid")
