"""What a live run is asked to do (``sonify live``'s options), checked before anything opens: every
mistake a user can make here is a one-line error, before a source, a MIDI port or a device."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sonify.errors import InputError, ParameterError
from sonify.live.sources import DEFAULT_FPS
from sonify.session.mixer import DEFAULT_TIMEOUT_S

#: Samples per audio callback (5.3 ms at 48 kHz).
DEFAULT_BLOCK = 256


@dataclass
class LiveOptions:
    """``source``: a ``--source`` spec (:mod:`sonify.live.sources`); ``preset`` the starting one
    (the remote map's list otherwise); ``block`` samples per callback; ``duration_s`` seconds
    (None: until the source ends or Ctrl-C); ``record`` a ``.wav`` (with its ``.json`` sidecar),
    ``stats`` a ``.json``; ``fps`` frames per second of scene and single-grid sources;
    ``timeout_s`` seconds without a frame before the sensor-lost cue; ``latency`` PortAudio's
    output latency (seconds, or "low"/"high"). ``belt_out`` a ``--belt-out`` spec
    (:mod:`sonify.live.belt_out`), ``belt_record`` a ``.csv`` of the rows sent, ``record_grids`` a
    ``.npz`` of the grids perceived; ``allow_unpaced`` plays on a device that is not paced
    (the recording then cut to the wall-clock length) instead of refusing it; ``realtime_workers``
    False keeps the threads that feed the audio at ordinary priority even where the audio thread
    is real-time (:mod:`sonify.live.realtime`): the walker's sound may then underrun under load."""

    source: str = ""
    preset: str = "visual-system"
    overrides: list[str] = field(default_factory=list)
    midi: str | None = None
    remote_map: str | None = None
    remote_script: str | None = None
    device: Any = None
    block: int = DEFAULT_BLOCK
    duration_s: float | None = None
    record: str | None = None
    stats: str | None = None
    calib: str | None = None
    fps: float = DEFAULT_FPS
    timeout_s: float = DEFAULT_TIMEOUT_S
    latency: Any = "low"
    belt_out: str | None = None
    belt_record: str | None = None
    record_grids: str | None = None
    allow_unpaced: bool = False
    realtime_workers: bool = True

    @property
    def remote(self) -> bool:
        """Whether the run takes remote messages at all (a port, a script or a map was named)."""
        return self.midi is not None or self.remote_script is not None or self.remote_map is not None

    def check(self) -> None:
        """Raise the one-line ParameterError/InputError of the first option out of range: block
        16..8192 samples, duration (0, 24 h], fps (0, 240], output suffixes and folders, and a
        ``--stats`` file that would overwrite the recording's sidecar."""
        if not (isinstance(self.block, int) and 16 <= self.block <= 8192):
            raise ParameterError(f"--block {self.block} is not allowed: must be 16..8192 samples")
        d = self.duration_s
        if d is not None and not (math.isfinite(d) and 0 < d <= 24 * 3600):
            raise ParameterError(f"--duration {d} is not allowed: must be > 0 s and <= 24 h")
        if not (math.isfinite(self.fps) and 0 < self.fps <= 240):
            raise ParameterError(f"--fps {self.fps} is not allowed: must be > 0 and <= 240")
        if self.belt_out is not None:
            from sonify.live.belt_out import parse_belt_out

            parse_belt_out(self.belt_out)
        for path, suffix, what in ((self.record, ".wav", "--record"), (self.stats, ".json", "--stats"),
                                   (self.belt_record, ".csv", "--belt-record"),
                                   (self.record_grids, ".npz", "--record-grids")):
            if path is not None:
                p = Path(path)
                if p.suffix.lower() != suffix:
                    raise ParameterError(f"{path}: {what} must end in {suffix}")
                if not p.parent.is_dir():
                    raise InputError(f"{path}: output folder {p.parent} does not exist")
        if self.record is not None and self.stats is not None \
                and Path(self.stats).resolve() == Path(self.record).with_suffix(".json").resolve():
            raise ParameterError(f"--stats {self.stats} would overwrite the sidecar of --record {self.record}: "
                                 "choose another name")
