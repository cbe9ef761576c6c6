"""Helpers for the live and remote tests: a static scene, the voices the encoder gives it, band
envelopes; a remote map and MIDI message builders, and an in-memory MIDI port (a test double, so
it lives here and not in the package)."""

from __future__ import annotations

import mido
import mido.ports
import numpy as np

#: The presets of :func:`program_map` (preset 1, 2, 3).
PRESETS = ("visual-system", "default", "quiet")


def program_map(**kw):
    """A remote map with Program Change + Bank Select, CC7 volume, CC20/21 volume steps and notes
    60/62/64 for next/previous/mute; ``kw`` replaces whole tables."""
    from sonify.remote.map import RemoteMap

    table = {"remote": {"presets": list(PRESETS), "channel": "any"}, "program": {"enabled": True, "bank_select": True},
             "cc": {"7": "volume", "20": "volume_up", "21": "volume_down"},
             "notes": {"60": "next", "62": "previous", "64": "mute"}}
    table.update(kw)
    return RemoteMap.from_table(table, "test map")


def pc(program, channel=0):
    return mido.Message("program_change", program=program, channel=channel)


def cc(control, value, channel=0):
    return mido.Message("control_change", control=control, value=value, channel=channel)


class MemoryPort(mido.ports.BaseIOPort):
    """An in-memory MIDI port: ``send`` a message and it can be received; ``send_raw`` puts raw
    bytes through mido's parser; ``unplug``/``plug`` make it vanish and return (reading a vanished
    port raises OSError, as a real one does)."""

    def _open(self, **kwargs):
        self.present = True

    def _send(self, msg):
        self._messages.append(msg)

    def send_raw(self, data):
        with self._lock:
            self._parser.feed(bytes(data))

    def _receive(self, block=True):
        if not self.present:
            raise OSError(f"MIDI port {self.name!r} is gone")
        return None

    def unplug(self):
        self.present = False

    def plug(self):
        self.present = True

STATIC_SCENE = """
[scene]
name = "static test scene"
duration_s = {duration}
[camera]
height_m = 1.2
pitch_deg = 10.0
max_range_m = 8.0
[[object]]
kind = "box"
x_m = -1.0
y_m = 2.0
width_m = 0.3
length_m = 0.3
height_m = 0.8
[[object]]
kind = "pole"
x_m = 1.2
y_m = 3.0
radius_m = 0.1
height_m = 2.5
"""


def write_scene(path, duration=3.0):
    path.write_text(STATIC_SCENE.format(duration=duration))
    return path


WALL_APPROACHED = """
[scene]
name = "a wall approached"
duration_s = {duration}
[camera]
height_m = 1.0
pitch_deg = 10.0
max_range_m = 8.0
[[object]]
kind = "wall"
start_m = [-0.4, {y}]
end_m = [3.0, {y}]
height_m = 2.0
thickness_m = 0.3
velocity_mps = [0.0, {v}]
"""


def wall_scene(path, duration=4.0, y=7.0, v=-1.5):
    """A wall ``y`` m ahead across the path, coming at ``-v`` m/s (a belt's scene: the motors
    rise as it nears)."""
    path.write_text(WALL_APPROACHED.format(duration=duration, y=y, v=v))
    return path


def expected_voices(scene_path, preset="visual-system"):
    """{freq_hz: (left_gain, right_gain)} of the static scene under ``preset`` (pooled per pitch)."""
    from sonify.pipeline import resolve
    from sonify.preset import load_preset
    from sonify.scene import Scene
    from sonify.audio.pan import pan_gains

    r = resolve(load_preset(preset))
    g = r.grid
    grid = Scene.load(scene_path).grid(g.rows, g.cols, 0.0, supersample=g.supersample)
    bank = r.encoder.encode(grid, r.new_encoder_state()).bank
    gl, gr = pan_gains(r.audio, bank.azimuth_deg)
    out: dict[float, list[float]] = {}
    for f, a, l, rr in zip(bank.freq_hz, bank.gain, gl, gr):
        acc = out.setdefault(round(float(f), 3), [0.0, 0.0])
        acc[0] += a * l
        acc[1] += a * rr
    return {f: tuple(v) for f, v in out.items()}


def tone_levels_db(x, sr, freqs):
    """Level (dB) of each frequency in each channel of ``x`` (frames, 2), by a windowed FFT peak."""
    w = np.hanning(len(x))
    spec = np.abs(np.fft.rfft(x * w[:, None], axis=0)) / (w.sum() / 2)
    out = {}
    for f in freqs:
        k = int(round(f * len(x) / sr))
        out[f] = 20 * np.log10(spec[k - 2:k + 3].max(axis=0) + 1e-12)
    return out


def band_envelope(x, sr, f, hop=256, win=2048, window=np.hanning):
    """Magnitude of frequency ``f`` (mono sum) over time: (times_s, dB). ``np.blackman`` keeps
    a loud tone a few bins away out (sidelobes under -58 dB)."""
    mono = x.sum(axis=1) if x.ndim == 2 else x
    n = (len(mono) - win) // hop
    t = np.arange(n) * hop / sr + win / 2 / sr
    w = window(win)
    k = f * win / sr
    basis = np.exp(-2j * np.pi * k * np.arange(win) / win) * w
    frames = np.lib.stride_tricks.sliding_window_view(mono, win)[::hop][:n]
    mag = np.abs(frames @ basis) / (w.sum() / 2)
    return t, 20 * np.log10(mag + 1e-12)


def onset(t, db, threshold_db, after=0.0):
    """First time >= ``after`` at which the envelope reaches ``threshold_db``."""
    idx = np.flatnonzero((db >= threshold_db) & (t >= after))
    return float(t[idx[0]]) if len(idx) else None


def alsa_null_home(tmp_path):
    """A HOME folder (``tmp_path / "home"``) whose ``~/.asoundrc`` makes ALSA's default device the
    null device, for running ``sonify live`` through PortAudio without a sound card (it plays far
    faster than real time). Skips the calling test when the PortAudio library is missing."""
    import pytest

    try:
        import sounddevice  # noqa: F401
    except OSError as e:
        pytest.skip(f"no PortAudio library (apt-get install libportaudio2): {e}")
    home = tmp_path / "home"
    home.mkdir()
    (home / ".asoundrc").write_text("pcm.!default {\n  type null\n}\nctl.!default {\n  type hw\n  card 0\n}\n")
    return home
