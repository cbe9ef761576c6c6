"""From MIDI messages to actions, and from actions to the state they set.

:class:`RemoteControl` turns anything a remote sends into :class:`~sonify.remote.map.Action` s
by its :class:`~sonify.remote.map.RemoteMap`. Anything else is ignored and counted: malformed data
(bad bytes, out-of-range values, objects that are not MIDI messages) as ``ignored``, valid
messages without a mapping (sysex, clock, other channels, unmapped controls/notes, a program
beyond the preset list) as ``unmapped``. Nothing a remote sends can raise out of
:meth:`RemoteControl.feed`.

Every source of messages (a live port, :mod:`sonify.remote.ports`; a MIDI file played at its own
times, :mod:`sonify.remote.script`) feeds a :class:`RemoteControl`; the live pipeline and the
offline renderer drain its actions at frame boundaries into a :class:`ControlState` (preset index,
volume in dB, mute).
"""

from __future__ import annotations

import collections
from dataclasses import dataclass
from typing import Any, Iterable

from sonify.remote.map import QUIET, Action, RemoteMap

class RemoteControl:
    """Turns anything a remote sends into :class:`Action` s, never raising.

    Thread-safe for one feeding thread and one draining thread (a deque). ``counts`` has
    ``received`` (everything fed), ``actions``, ``ignored`` (malformed), ``unmapped``.
    """

    def __init__(self, rmap: RemoteMap, n_presets: int | None = None) -> None:
        self.map = rmap
        self.n_presets = len(rmap.presets) if n_presets is None else n_presets
        self.counts = {"received": 0, "actions": 0, "ignored": 0, "unmapped": 0}
        self._bank = [[0, 0] for _ in range(16)]
        self._actions: collections.deque[Action] = collections.deque(maxlen=1024)

    def feed(self, msg: Any) -> Action | None:
        """One message: a ``mido.Message``, or its bytes (a ``bytes``/list of ints); anything else
        counts as malformed. Returns the action it triggered, if any (also queued)."""
        self.counts["received"] += 1
        try:
            action = self._interpret(msg)
        except (ValueError, TypeError, AttributeError, KeyError, IndexError, OverflowError):
            self.counts["ignored"] += 1
            return None
        if action is None:
            return None
        self.counts["actions"] += 1
        self._actions.append(action)
        return action

    def feed_bytes(self, data: bytes | Iterable[int]) -> int:
        """A raw byte stream (what a port delivers) through mido's parser; stray or invalid bytes
        are counted as ignored. Returns the number of messages parsed."""
        import mido

        try:
            raw = bytes(data)
        except (ValueError, TypeError):
            self.counts["received"] += 1
            self.counts["ignored"] += 1
            return 0
        parser = mido.Parser()
        parser.feed(raw)
        msgs = list(parser)
        used = sum(len(m.bin()) for m in msgs)
        if used < len(raw):  # some bytes formed no message: one malformed item
            self.counts["received"] += 1
            self.counts["ignored"] += 1
        for m in msgs:
            self.feed(m)
        return len(msgs)

    def drain(self) -> list[Action]:
        out = []
        while self._actions:
            out.append(self._actions.popleft())
        return out

    def _interpret(self, msg: Any) -> Action | None:
        import mido

        if isinstance(msg, (bytes, bytearray, list, tuple)):
            msg = mido.Message.from_bytes(list(msg))
        if not isinstance(msg, mido.Message):
            raise TypeError("not a MIDI message")
        kind = msg.type
        channel = getattr(msg, "channel", None)
        if channel is None or (self.map.channel is not None and channel != self.map.channel):
            return self._unmapped()
        if kind == "program_change" and self.map.program:
            index = msg.program
            if self.map.bank_select:
                msb, lsb = self._bank[channel]
                index += (msb * 128 + lsb) * 128
            if not 0 <= index < self.n_presets:
                return self._unmapped()
            return Action("preset", index)
        if kind == "control_change":
            if self.map.bank_select and msg.control in (0, 32):
                self._bank[channel][0 if msg.control == 0 else 1] = msg.value
                return None  # state for the next Program Change, not an action
            name = self.map.cc.get(msg.control)
            if name == "volume":
                return Action("volume", msg.value)
            if name is not None:
                return Action(name) if msg.value >= 64 else None
            return self._unmapped()
        if kind == "note_on" and msg.velocity > 0:
            name = self.map.notes.get(msg.note)
            return Action(name) if name is not None else self._unmapped()
        if kind in ("note_off", "note_on") and msg.note in self.map.notes:
            return None  # the release of a mapped key
        return self._unmapped()

    def _unmapped(self) -> None:
        self.counts["unmapped"] += 1
        return None


@dataclass
class ControlState:
    """What the remote has set: the preset (index into the session's list), volume, mute."""

    n_presets: int
    index: int = 0
    volume_db: float = 0.0
    muted: bool = False
    volume_min_db: float = -30.0
    volume_max_db: float = 6.0
    volume_step_db: float = 3.0
    quiet_index: int | None = None

    @staticmethod
    def for_map(rmap: RemoteMap, n_presets: int, index: int = 0, quiet_index: int | None = None) -> "ControlState":
        return ControlState(n_presets=n_presets, index=index, volume_min_db=rmap.volume_min_db,
                            volume_max_db=rmap.volume_max_db, volume_step_db=rmap.volume_step_db,
                            quiet_index=quiet_index)

    @property
    def volume_gain(self) -> float:
        return 10.0 ** (self.volume_db / 20.0)

    def apply(self, action: Action) -> str | None:
        """Apply one action; returns ``"preset"`` when the preset changed, ``"announce"`` when the
        current one was asked for again (say it again), ``"volume"``/``"mute"`` or None."""
        kind, v = action.kind, action.value
        if kind == "preset":
            if v is None or not 0 <= v < self.n_presets:
                return None
            if v == self.index:
                return "announce"
            self.index = v
            return "preset"
        if kind in ("next", "previous"):
            if self.n_presets < 2:
                return "announce"
            self.index = (self.index + (1 if kind == "next" else -1)) % self.n_presets
            return "preset"
        if kind == QUIET:
            if self.quiet_index is None or self.quiet_index == self.index:
                return None
            self.index = self.quiet_index
            return "preset"
        if kind == "volume" and v is not None and 0 <= v <= 127:
            new = self.volume_min_db + (self.volume_max_db - self.volume_min_db) * v / 127.0
        elif kind in ("volume_up", "volume_down"):
            step = self.volume_step_db if kind == "volume_up" else -self.volume_step_db
            new = min(self.volume_max_db, max(self.volume_min_db, self.volume_db + step))
        elif kind in ("mute", "unmute"):
            new_muted = (not self.muted) if kind == "mute" else False
            changed = new_muted != self.muted
            self.muted = new_muted
            return "mute" if changed else None
        else:
            return None
        if new == self.volume_db:
            return None
        self.volume_db = new
        return "volume"
