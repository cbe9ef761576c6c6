"""Every remote action of a live run said on stderr, one plain-text line each (for a screen
reader as much as for the log): what was asked and what it did, e.g.
``remote: next preset -> varde-belt``, ``remote: volume up -> -3 dB``, ``remote: mute -> on``,
``remote: volume up -> no change (at +6 dB, the top)``.

:class:`LoggedState` is the session's :class:`~sonify.remote.control.ControlState` with a voice:
the pipeline thread applies actions through it at frame boundaries, so the lines come from that
thread, never from the audio callback.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Sequence

from sonify.remote.control import ControlState
from sonify.remote.map import QUIET, Action

_ASKED = {"next": "next preset", "previous": "previous preset", "mute": "mute", "unmute": "unmute",
          "volume_up": "volume up", "volume_down": "volume down", QUIET: "quiet"}


class LoggedState(ControlState):
    """A ControlState that writes one line per applied action through ``log``; ``names`` are
    the session's preset names by index."""

    names: Sequence[str] = ()
    log: Callable[[str], None] = print

    @classmethod
    def of(cls, state: ControlState, names: Sequence[str], log: Callable[[str], None]) -> "LoggedState":
        fields = {f.name: getattr(state, f.name) for f in dataclasses.fields(ControlState)}
        out = cls(**fields)
        out.names, out.log = tuple(names), log
        return out

    def apply(self, action: Action) -> str | None:
        what = super().apply(action)
        self.log(f"remote: {asked(action)} -> {self._result(what)}")
        return what

    def _name(self, i: int) -> str:
        return self.names[i] if 0 <= i < len(self.names) else f"preset {i}"

    def _result(self, what: str | None) -> str:
        if what == "preset":
            return self._name(self.index)
        if what == "announce":
            return f"{self._name(self.index)} (again, announced)"
        if what == "volume":
            return f"{self.volume_db:+.0f} dB"
        if what == "mute":
            return "on" if self.muted else "off"
        return f"no change ({self._name(self.index)}, {self.volume_db:+.0f} dB{', muted' if self.muted else ''})"


def asked(action: Action) -> str:
    """What the remote asked for, in words."""
    if action.kind == "preset":
        return f"preset {action.value + 1 if action.value is not None else '?'}"  # numbered from 1, as the banner
    if action.kind == "volume":
        return f"volume {action.value}/127"
    return _ASKED.get(action.kind, action.kind.replace("_", " "))
