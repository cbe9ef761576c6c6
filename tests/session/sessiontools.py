"""A session driven offline, one block at a time, as the audio callback would drive it."""

from __future__ import annotations

import mido
import numpy as np

from sonify.grid import DepthGrid
from sonify.remote.control import ControlState, RemoteControl
from sonify.remote.map import RemoteMap
from sonify.session.conductor import Conductor
from sonify.session.mixer import Mixer
from sonify.session.slots import build_slots


def one_cell_grid(t: float = 0.0) -> DepthGrid:
    """A 15 x 16 grid with one obstacle cell (row 7, col 8) at 1 m: one steady voice."""
    d = np.full((15, 16), np.inf, np.float32)
    d[7, 8] = 1.0
    return DepthGrid(d, np.ones((15, 16)), 60.0, 45.0, t=t)


class Driver:
    """Slots for ``presets``, a mixer, a remote control and a conductor; ``play`` renders blocks,
    stepping the conductor with a frame every ``frame_every`` blocks (None: no frames)."""

    def __init__(self, presets: list[str], block: int = 480, **mixer_kw) -> None:
        self.rmap = RemoteMap.from_table({"remote": {"presets": presets}}, "test map")
        self.slots = build_slots(presets, [], block, self.rmap)
        self.mixer = Mixer(self.slots, 0, **mixer_kw)
        self.control = RemoteControl(self.rmap, len(self.slots))
        self.state = ControlState.for_map(self.rmap, len(self.slots), 0, presets.index("quiet") if "quiet" in presets else None)
        self.conductor = Conductor(self.slots, self.mixer, self.state, self.control, log=lambda line: None)
        self.block, self.sr = block, self.mixer.sr
        self.pos = 0
        self.out = np.zeros((block, 2), np.float32)

    @property
    def now(self) -> float:
        return self.pos / self.sr

    def press_program(self, program: int) -> None:
        self.control.feed(mido.Message("program_change", program=program))

    def play(self, seconds: float, frames: bool = True) -> np.ndarray:
        chunks = []
        for _ in range(int(round(seconds * self.sr / self.block))):
            if frames:
                self.conductor.step((self.now, one_cell_grid(self.now)))
            else:
                self.conductor.step(None)
            self.mixer.render(self.block, self.out, self.now)
            chunks.append(self.out.copy())
            self.pos += self.block
        return np.concatenate(chunks)
