"""The presets of a session as slots: one switchable preset each (its Resolved, encoder state and
AudioEngine) or the built-in ``quiet`` preset (voices off, a heartbeat tick), with its earcons
(the preset announcement, sensor lost/resumed, heartbeat) made in advance so that the mixer
only copies them.

Dependency direction: -> ``sonify.pipeline`` (resolve), ``sonify.audio.engine``,
``sonify.remote.map`` (presets, announcements), ``sonify.preset``, the contracts.
"""

from __future__ import annotations

import io
import math
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sonify.audio.engine import AudioEngine, AudioParams
from sonify.audio.prepare import Prepared
from sonify.cues import Cues, Event
from sonify.errors import DeviceError, InputError, ParameterError
from sonify.pipeline import Resolved, resolve
from sonify.preset import load_preset
from sonify.remote.map import QUIET, RemoteMap


@dataclass
class Slot:
    """One preset of the session, 1-based ``number`` (what its announcement beeps)."""

    number: int
    name: str
    resolved: Resolved | None  # None for the quiet preset
    engine: AudioEngine
    state: Any = None
    empty: Prepared | None = None
    waves: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def quiet(self) -> bool:
        return self.resolved is None


def load_prompt(path: str | Path, sr: int) -> np.ndarray:
    """A WAV prompt as mono float at ``sr`` (resampled if needed)."""
    import soundfile as sf  # imported when a prompt is loaded: a session without prompts needs neither
    from scipy.signal import resample_poly

    from sonify.reading import read_bytes

    from sonify.limits import check_prompt

    data = read_bytes(path, "WAV prompt", 256 << 20)  # a regular file: a FIFO would block the read
    try:
        info = sf.info(io.BytesIO(data))
        check_prompt(path, info.frames, info.channels, info.samplerate, sr)  # before decoding, resampling
        x, fs = sf.read(io.BytesIO(data), dtype="float64", always_2d=True)
    except (OSError, RuntimeError, sf.LibsndfileError) as e:
        raise InputError(f"{path}: not a readable WAV prompt ({e})") from None
    mono = x.mean(axis=1)
    if fs != sr:
        g = math.gcd(int(fs), int(sr))
        mono = resample_poly(mono, sr // g, int(fs) // g)
    if not mono.size or not np.any(mono):
        raise InputError(f"{path}: the prompt is empty or silent")
    return mono


def speak(text: str, sr: int) -> np.ndarray | None:
    """``text`` spoken by espeak-ng as mono at ``sr``; None when espeak-ng is not installed."""
    exe = shutil.which("espeak-ng")
    if exe is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "say.wav"
        try:
            subprocess.run([exe, "-w", str(out), text], check=True, capture_output=True, timeout=20)
        except (OSError, subprocess.SubprocessError) as e:
            raise DeviceError(f"espeak-ng failed to speak {text!r} ({e})") from None
        return load_prompt(out, sr)


def build_slots(names: list[str], overrides: list[str], block: int, rmap: RemoteMap | None = None,
                log: Callable[[str], None] | None = None) -> list[Slot]:
    """One slot per preset name (a shipped name, a .toml, or "quiet"); all share one sample rate.
    Announcements as the map says: beeps (default), a WAV prompt per preset, or espeak-ng."""
    log = log or (lambda line: sys.stderr.write(line + "\n"))
    if not names:
        raise ParameterError("a session needs at least one preset")
    resolved = [None if n == QUIET else resolve(load_preset(n).with_overrides(overrides)) for n in names]
    real = [r for r in resolved if r is not None]
    audio = real[0].audio if real else AudioParams()
    rates = {r.audio.sample_rate for r in real}
    if len(rates) > 1:
        raise ParameterError(f"presets {', '.join(names)} differ in audio.sample_rate ({sorted(rates)}): "
                             "a live session runs at one rate")
    announce = rmap.announce if rmap is not None else "beeps"
    slots = []
    for i, (name, r) in enumerate(zip(names, resolved)):
        engine = AudioEngine(r.audio if r is not None else audio, block=block)
        number = i + 1
        if announce == "wav" and name in rmap.prompts:
            engine.set_earcon_waveform("preset", number, load_prompt(rmap.prompts[name], engine.sr))
        elif announce == "speech":
            spoken = speak(f"{number}, {Path(name).stem.replace('-', ' ')}", engine.sr)
            if spoken is None:
                if i == 0:
                    log("sonify: espeak-ng is not installed (apt-get install espeak-ng); announcing presets as beeps")
            else:
                engine.set_earcon_waveform("preset", number, spoken)
        slots.append(make_slot(number, r, engine))
    return slots


def make_slot(number: int, resolved: Resolved | None, engine: AudioEngine) -> Slot:
    """Slot ``number`` (1-based) for ``resolved`` (None: the quiet preset) on ``engine`` (as it
    stands: a caller may have pre-rolled it), its earcons made in advance."""
    slot = Slot(number=number, name=resolved.preset.name if resolved is not None else QUIET, resolved=resolved,
                engine=engine, state=resolved.new_encoder_state() if resolved is not None else None)
    slot.empty = engine.prepare(Cues(0.0, ()))
    for kind, data in (("preset", {"index": number}), ("sensor_lost", {}), ("sensor_resumed", {}),
                       ("heartbeat", {})):
        slot.waves[kind] = engine.earcon(Event(kind, 0.0, data))
    return slot


def session_presets(start: str, rmap: RemoteMap | None) -> tuple[list[str], int]:
    """The session's preset list (the map's, or just ``start``) and the start index; ``start`` is
    appended when the map does not list it."""
    names = list(rmap.presets) if rmap is not None and rmap.presets else []
    for i, n in enumerate(names):
        if n == start:
            return names, i
    return names + [start], len(names)
