"""The pipeline side of a session (one thread): per frame, drain the remote's actions into the
:class:`~sonify.remote.control.ControlState`, encode the frame with the current preset, run
:meth:`AudioEngine.prepare` and hand the result over as one :class:`~sonify.session.mixer.Handoff`
(single slot, latest wins: an unconsumed handoff is replaced, its voices and earcons carried into
the new one). A failing frame is counted and logged (at most every 5 s); the audio goes on. An
encoder that breaks its contract (:mod:`sonify.guard`: it raised, returned no valid Cues, changed
its grid) is counted apart (``counts["encoder_errors"]``) and said once, in one line naming it: the
walker keeps hearing the last good cues. Offline (``strict``) the same failure ends the render, and
each frame is held to the offline per-frame budget (:func:`sonify.guard.offline_budget_s`).

Dependency direction: -> ``sonify.session.mixer``, ``sonify.session.slots``,
``sonify.remote.control``, ``sonify.audio.engine``, ``sonify.preset``, the contracts.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any, Callable

from sonify.audio.prepare import Prepared
from sonify import guard
from sonify.cues import Cues
from sonify.errors import PluginError
from sonify.preset import GridParams
from sonify.remote.control import ControlState, RemoteControl
from sonify.session.mixer import Handoff, Mixer
from sonify.session.slots import Slot


class Conductor:
    """The pipeline side: remote actions at frame boundaries, encoding, prepare, handoff."""

    def __init__(self, slots: list[Slot], mixer: Mixer, state: ControlState, control: RemoteControl | None = None,
                 log: Callable[[str], None] | None = None, strict: bool = False) -> None:
        self.slots, self.mixer, self.state, self.control = slots, mixer, state, control
        self.strict = strict  # offline renders: a failing frame is an error, not a gap in the audio
        self.log = log or (lambda line: sys.stderr.write(line + "\n"))
        self.seq = 0
        self.announce = 0
        self.counts = {"frames": 0, "replaced": 0, "errors": 0, "switches": 0, "encoder_errors": 0}
        self.budget_s = guard.offline_budget_s() if strict else None  # s per encode; live has none
        self._last: Handoff | None = None
        self._last_error_log = -math.inf
        self.haptic = None  # the HapticFrame of the last frame encoded (None: no belt, or belt off)
        self.cues: Cues | None = None  # the Cues of the last frame encoded (before muting)

    def grid_params(self):
        """The [grid] of the current preset (the quiet preset: the first real one's)."""
        s = self.slots[self.state.index]
        if s.resolved is None:
            s = next((x for x in self.slots if x.resolved is not None), None)
            if s is None:
                return GridParams()
        return s.resolved.grid

    def actions(self) -> bool:
        """Apply the remote's pending actions; True if anything changed."""
        if self.control is None:
            return False
        changed = False
        for a in self.control.drain():
            what = self.state.apply(a)
            if what == "preset":
                self.counts["switches"] += 1
                slot = self.slots[self.state.index]
                if slot.state is not None:
                    slot.state = slot.resolved.new_encoder_state()
            elif what == "announce":
                self.announce += 1
            changed = changed or what is not None
        return changed

    def prepare_ahead(self, cues: list[Cues]) -> None:
        """Pool the voices of a chunk of Cues the current preset made ahead (an offline walk's
        ``encode_many``) in one go, for :meth:`step` to hand over frame by frame: the same
        Prepared, bit for bit (:meth:`sonify.audio.prepare.Preparer.pool_ahead`)."""
        slot = self.slots[self.state.index]
        preparer = getattr(slot.engine, "_preparer", None)
        if preparer is not None and not (slot.quiet or self.state.muted):
            preparer.pool_ahead(cues)

    def step(self, frame: tuple[float, Any] | None, force: bool = False, encoded: Cues | None = None) -> Handoff | None:
        """One pipeline step: ``frame`` = (capture_time_s, DepthGrid) or None (control only);
        hands over and returns a Handoff when there is something new. ``encoded``: the frame's
        Cues already made by the current preset with its slot's state (an offline walk encodes
        a chunk of frames at once, :meth:`sonify.pipeline.Resolved.encode_many`)."""
        changed = self.actions()
        if frame is None and not (changed or force):
            return None
        slot = self.slots[self.state.index]
        quiet = slot.quiet or self.state.muted
        prepared, events, capture_t = None, (), math.nan
        if frame is not None:
            capture_t, grid = frame
            self.counts["frames"] += 1
            self.haptic = None  # the belt's frame: off while quiet, muted or failing
            self.cues = None
            try:
                if slot.quiet:
                    prepared = slot.empty
                else:
                    cues = self.cues = (encoded if encoded is not None
                                        else slot.resolved.encode(grid, slot.state, self.budget_s))
                    events = cues.events
                    self.haptic = None if self.state.muted else cues.haptic
                    if self.state.muted:  # voices off; alerts still sound
                        cues = Cues(cues.t, (), None, cues.events)
                    prepared = slot.engine.prepare(cues)
            except Exception as e:  # a bug or bad frame must not silence the walker: count, log, go on
                if self.strict:
                    raise
                if isinstance(e, (PluginError, guard.EncoderBug)):
                    self.counts["encoder_errors"] += 1
                    if self.counts["encoder_errors"] == 1:
                        self.log(f"sonify: warning: {e}; the last good cues go on (the failures are counted)")
                    return None
                self.counts["errors"] += 1
                now = time.monotonic()
                if now - self._last_error_log > 5.0:
                    self._last_error_log = now
                    self.log(f"sonify: pipeline error ({type(e).__name__}: {e}); audio continues "
                             f"({self.counts['errors']} so far)")
                return None
        last = self._last
        has_frame = frame is not None
        if last is not None and last.seq > self.mixer.consumed and last.slot == self.state.index:
            # the renderer has not taken the previous one: keep what it would have lost
            if not has_frame:  # a control change: the frame before it still stands
                prepared, capture_t, has_frame = last.prepared, last.capture_t, last.frame
            elif last.prepared is not None and last.prepared.waves:  # a newer frame: keep the earcons
                prepared = Prepared(prepared.keys, prepared.gains, prepared.columns,
                                    last.prepared.waves + prepared.waves, prepared.all_sound)
            events = tuple(last.events) + tuple(events)
        self.seq += 1
        h = Handoff(self.seq, self.state.index, prepared, capture_t, has_frame, self.state.volume_gain,
                    quiet, self.announce, events)
        if self.mixer.submit(h):
            self.counts["replaced"] += 1
        self._last = h
        return h
