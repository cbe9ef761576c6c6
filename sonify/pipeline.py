"""The pipeline: a preset resolved into its encoder and parameter objects, and a timeline encoded.

source -> DepthGrid -> encoder -> Cues -> renderer: this module holds the middle, the part every
path shares (offline renders, scripted renders, live sessions, experiment stimuli).

Dependency direction: ``sonify.pipeline`` imports the contracts, the encoder registry, the audio
and belt parameter classes, and (to check a preset's ``[frontend]``) ``sonify.stereo``'s parameter
class; never ``sonify.inputs``, ``sonify.render`` or ``sonify.session``, which all import it. With
:mod:`sonify.inputs` and the CLI/bench, it is where the plug-in package ``sonify.encoders`` is
imported; everything else depends on the contracts alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import islice
from typing import Any, Callable, Iterator, Protocol, Sequence

from sonify import guard
from sonify.audio.engine import AudioParams
from sonify.cues import Cues
from sonify.encoders import registry
from sonify.encoders.base import Encoder
from sonify.grid import DepthGrid
from sonify.haptics.params import BeltParams
from sonify.modifiers import Modifier, apply_chain, build_chain
from sonify.params import build, to_table
from sonify.preset import GridParams, Preset
from sonify.scene import Camera


@dataclass
class Resolved:
    """A preset with every section checked and built into its parameter object; ``modifiers``:
    its ``[[modifier]]`` chain (:mod:`sonify.modifiers`), applied by :meth:`encode`."""

    preset: Preset
    encoder: Encoder
    grid: GridParams
    camera: Camera
    audio: AudioParams
    belt: BeltParams
    modifiers: tuple[Modifier, ...] = ()
    origin: registry.Origin | None = None  # the distribution that provides the encoder (messages name it)

    def new_encoder_state(self) -> Any:
        return guard.call(self.preset.encoder, self.origin, "new_state()", self.encoder.new_state)

    def modify(self, grid: DepthGrid) -> DepthGrid:
        """``grid`` through the preset's modifiers (itself when there are none)."""
        return apply_chain(self.modifiers, grid) if self.modifiers else grid

    def encode(self, grid: DepthGrid, state: Any, budget_s: float | None = None) -> Cues:
        """One frame's cues: the modifiers, then the encoder, contained (:func:`sonify.guard.encode`:
        whatever the encoder breaks is one line naming its distribution; ``budget_s``, s, bounds
        its time). Every path that sounds a preset (renders, live, stimuli) encodes through here,
        never through ``encoder.encode`` directly."""
        return guard.encode(self.encoder, self.preset.encoder, self.origin, self.modify(grid), state, budget_s)

    def encode_many(self, grids: Sequence[DepthGrid], state: Any, budget_s: float | None = None) -> list[Cues]:
        """:meth:`encode` of each grid in turn (the modifiers, per frame, then the encoder's
        ``encode_many`` when it offers one: :func:`sonify.guard.encode_many`), the same Cues. A
        copy whose ``encode`` was replaced (a wrapper, as stimuli placement does) without its own
        ``encode_many`` is encoded frame by frame through that ``encode``."""
        if "encode" in vars(self) and "encode_many" not in vars(self):
            return [self.encode(g, state, budget_s) for g in grids]
        return guard.encode_many(self.encoder, self.preset.encoder, self.origin, [self.modify(g) for g in grids],
                                 state, budget_s)

    def as_json(self) -> dict[str, Any]:
        out = {"name": self.preset.name, "origin": self.preset.origin, "encoder": self.preset.encoder,
               "overrides": list(self.preset.overrides),
               "parameters": {"grid": to_table(self.grid), "camera": to_table(self.camera),
                              "encoder": to_table(self.encoder.params), "audio": to_table(self.audio),
                              "belt": to_table(self.belt)},
               "modifiers": [m.as_json() for m in self.modifiers]}
        if self.preset.package is not None:  # a plug-in's preset: the distribution that ships it
            out["package"] = dict(self.preset.package)
        return out


def resolve(preset: Preset) -> Resolved:
    """Check every section of ``preset`` (unknown keys, types, ranges) and build its objects."""
    where = preset.origin
    cls = registry.get(preset.encoder)
    enc_params = build(cls.Params, preset.section("encoder"), f"{where} [encoder]")
    grid = build(GridParams, preset.section("grid"), f"{where} [grid]")
    camera = build(Camera, preset.section("camera"), f"{where} [camera]")
    audio = build(AudioParams, preset.section("audio"), f"{where} [audio]")
    belt = build(BeltParams, preset.section("belt"), f"{where} [belt]")
    from sonify.stereo import FrontEndParams  # checked now, so `presets check` catches a bad [frontend]

    build(FrontEndParams, preset.section("frontend"), f"{where} [frontend]")
    modifiers = build_chain(preset.modifiers, where)
    origin = registry.origin(preset.encoder)
    encoder = guard.call(preset.encoder, origin, "its constructor", lambda: cls(enc_params))
    return Resolved(preset=preset, encoder=encoder, grid=grid, camera=camera, audio=audio, belt=belt,
                    modifiers=modifiers, origin=origin)


class GridSource(Protocol):
    """What :func:`encode` reads of a timeline (:class:`sonify.inputs.timeline.Timeline`): its grids
    in time order, afresh on each call."""

    grids: Callable[[], Iterator[DepthGrid]]


#: frames an offline path hands an encoder's ``encode_many`` at once (docs/encoders.md)
ENCODE_CHUNK = 32


def encode(timeline: GridSource, resolved: Resolved) -> Iterator[tuple[DepthGrid, Cues]]:
    """Each grid of the timeline, through the preset's modifiers, with the cues the preset's
    encoder makes of it (one encoder state for the whole timeline, as a walk has), encoded
    :data:`ENCODE_CHUNK` frames at a time (:meth:`Resolved.encode_many`: the same cues)."""
    state = resolved.new_encoder_state()
    grids = timeline.grids()
    while True:
        chunk = [resolved.modify(g) for g in islice(grids, ENCODE_CHUNK)]
        if not chunk:
            return
        cues = guard.encode_many(resolved.encoder, resolved.preset.encoder, resolved.origin, chunk, state,
                                 guard.offline_budget_s())
        yield from zip(chunk, cues)
