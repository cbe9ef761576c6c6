"""The audio output: sounddevice (PortAudio) is imported here only, and only when live audio starts
or the devices are listed, so that everything else runs on a machine without PortAudio."""

from __future__ import annotations

from typing import Any, Callable

from sonify.errors import DeviceError


def import_sounddevice():
    """sounddevice with PortAudio, or a one-line DeviceError saying what to install."""
    try:
        import sounddevice as sd
    except OSError as e:  # the wheel bundles no PortAudio on Linux
        raise DeviceError(f"live audio needs the PortAudio library: apt-get install libportaudio2 ({e})") from None
    except ImportError:
        raise DeviceError("live audio needs sounddevice: pip install sounddevice") from None
    return sd


def list_devices() -> list[str]:
    """One line per output device: index, name, host API, channels, default rate."""
    sd = import_sounddevice()
    apis = sd.query_hostapis()
    lines = []
    try:
        default_out = sd.default.device[1]
    except (TypeError, IndexError):
        default_out = sd.default.device
    for d in sd.query_devices():
        if d["max_output_channels"] > 0:
            mark = " (default)" if d["index"] == default_out else ""
            lines.append(f"{d['index']}: {d['name']} [{apis[d['hostapi']]['name']}], {d['max_output_channels']} out, "
                         f"{d['default_samplerate']:g} Hz{mark}")
    return lines


def device_error(device: Any, e: BaseException) -> DeviceError:
    """PortAudio's refusal in plain words: no output device at all (PortAudio says "Error querying
    device -1"), a name that matches none, or the device's own reason."""
    text = str(e)
    if "device -1" in text or "No Default" in text or "no default" in text.lower():
        return DeviceError("no audio output device found" + (f" for --device {device}" if device is not None else "")
                           + ": connect earphones or a sound card (or start the sound server), choose one with "
                           "--device (see sonify live --list-devices), or render offline with sonify render")
    if "No output device matching" in text or "No device matching" in text:
        return DeviceError(f"no audio output device matches --device {device!r}: "
                           "see sonify live --list-devices for the ones there are")
    return DeviceError(f"audio device {device if device is not None else '(default)'}: {text}; "
                       "see sonify live --list-devices")


def open_output(sd: Any, sample_rate: int, block: int, device: Any, latency: Any,
                callback: Callable[..., None]) -> tuple[Any, str]:
    """A stereo float32 OutputStream (not started) asking for ``block`` frames per callback at
    ``sample_rate`` Hz, and the device's name with its host API; a device PortAudio refuses is a
    one-line DeviceError. ``device``: an index, a name (or part of it), None for the default;
    ``latency``: seconds, or PortAudio's "low"/"high"."""
    try:
        stream = sd.OutputStream(samplerate=sample_rate, blocksize=block, device=device, channels=2,
                                 dtype="float32", callback=callback, latency=latency)
    except (sd.PortAudioError, ValueError, TypeError) as e:
        raise device_error(device, e) from None
    info = sd.query_devices(stream.device)
    return stream, f"{info['name']} [{sd.query_hostapis(info['hostapi'])['name']}]"
