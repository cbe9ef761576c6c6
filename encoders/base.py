"""The encoder plug-in interface (the full contract: ``docs/encoders.md``).

An encoder turns one :class:`~sonify.grid.DepthGrid` into one :class:`~sonify.cues.Cues`. It is a
subclass of :class:`Encoder` with

- ``name`` and ``description`` (one line, shown by ``sonify encoders``);
- ``Params``: a frozen dataclass whose fields use :func:`sonify.params.param` (limits, docs); it is
  filled from the preset's ``[encoder]`` table by :func:`sonify.params.build` (unknown keys,
  wrong types and out-of-range values rejected), which then calls its ``validate()`` if it has
  one (checks across fields; raise :class:`~sonify.errors.ParameterError`);
- ``new_state()``: the per-stream memory carried between frames (hysteresis, last alerts);
- ``encode(grid, state) -> Cues``;
- optionally ``event_names`` (its own event names, see below), ``row_frequencies_hz`` and
  ``encode_many(grids, state) -> list[Cues]``: a chunk of frames at once for offline renders, which
  must equal ``encode`` called on each grid in turn, bit for bit, state included (docs/encoders.md).

A third party registers one in its own pyproject::

    [project.entry-points."sonify.encoders"]
    myenc = "mypackage.myenc:MyEncoder"

Encoders import only the leaves (sonify.grid, sonify.cues, sonify.scene, sonify.params,
sonify.errors, sonify.files) and this package's modules by their full paths. They never
synthesise samples. :func:`sonify.testing.check_encoder` checks a plug-in against the contract.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping

from sonify.cues import Cues
from sonify.grid import DepthGrid


@dataclass(frozen=True)
class NoParams:
    """For encoders without parameters."""


class Encoder(ABC):
    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    Params: ClassVar[type] = NoParams
    #: Event names this encoder raises that the audio engine has no earcon of their own for, each
    #: with what it means (one line). They sound the generic alert earcon and are logged in the
    #: sidecar like any event. Names that have an earcon (no_depth, no_free_path, head_height,
    #: hole) need no entry; the session's own names (preset, sensor_lost, sensor_resumed,
    #: heartbeat) are not for encoders.
    event_names: ClassVar[Mapping[str, str]] = {}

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
