"""The encoder plug-in interface.

An encoder turns one :class:`~sonify.grid.DepthGrid` into one :class:`~sonify.cues.Cues`. It is a
subclass of :class:`Encoder` with

- ``name`` and ``description`` (one line, shown by ``sonify encoders``);
- ``Params``: a frozen dataclass whose fields use :func:`sonify.params.param` (limits, docs); it is
  filled from the preset's ``[encoder]`` table, unknown keys rejected;
- ``new_state()``: the per-stream memory carried between frames (hysteresis, last alerts);
- ``encode(grid, state) -> Cues``.

A third party registers one in its own pyproject::

    [project.entry-points."sonify.encoders"]
    myenc = "mypackage.myenc:MyEncoder"

Encoders import only the leaves (sonify.grid, sonify.cues, sonify.scene, sonify.params,
sonify.errors). They never synthesise samples.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

from sonify.cues import Cues
from sonify.grid import DepthGrid


@dataclass(frozen=True)
class NoParams:
    """For encoders without parameters."""


class Encoder(ABC):
    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    Params: ClassVar[type] = NoParams

    def __init__(self, params: Any = None) -> None:
        self.params = params if params is not None else self.Params()

    def new_state(self) -> dict:
        """Fresh memory for one stream of frames (the default: an empty dict)."""
        return {}

    def row_frequencies_hz(self, rows: int) -> list[float] | None:
        """The pitch (Hz) each grid row sounds at, top row first, when rows map to pitches; ``None``
        (the default) when they do not. Pictures and stimulus sheets label rows with it, so the
        core never needs to know which encoder it is drawing."""
        return None

    @abstractmethod
    def encode(self, grid: DepthGrid, state: Any) -> Cues:
        """The cues for one frame; may update ``state`` in place."""
