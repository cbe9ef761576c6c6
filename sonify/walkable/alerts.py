"""Alerts a walker can trust: held before they fire, repeated while they last, re-armed slowly.

One chirp is not a warning: a head-height sign that is announced once at 3 m and then never again
is forgotten by the time it matters, and an alert that chatters on and off (three ``head_unknown``
in 0.7 s) teaches the walker to ignore it. :class:`Alert` turns a per-frame condition into Events:

- it fires once the condition has held for ``hold_s`` seconds (frames' clock, ``t``), or at once
  when it holds on the very first frame of the stream (there is no earlier frame to confirm it
  against, and a walker who just switched preset must hear what lies ahead);
- it fires again every ``repeat_s`` seconds while the condition holds (0 = only once);
- a drop-out shorter than ``rearm_s`` belongs to the same episode (no new alert when the
  condition returns, the repeat schedule goes on); only after ``rearm_s`` of continuous clear is
  it re-armed, so the next episode fires (after its hold) as a new one.

Units: seconds. The Event carries the ``data`` of the frame that fired it.
"""

from __future__ import annotations

import math

from sonify.cues import Event
from sonify.errors import ParameterError

#: default hold before an alert fires (s): two frames at 15 fps; a single stray frame never fires
HOLD_S = 0.1
#: default clear time before an alert re-arms (s)
REARM_S = 0.5


class Alert:
    """A condition that raises Event ``name`` (see the module docstring)."""

    def __init__(self, name: str, repeat_s: float, hold_s: float = HOLD_S, rearm_s: float = REARM_S) -> None:
        for key, v in (("repeat_s", repeat_s), ("hold_s", hold_s), ("rearm_s", rearm_s)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ParameterError(f"alert {name}: {key} = {v!r} is not allowed: must be a number >= 0 (seconds)")
        self.name, self.repeat_s, self.hold_s, self.rearm_s = name, float(repeat_s), float(hold_s), float(rearm_s)
        self.active = False               # the condition as of the last frame
        self.since: float | None = None   # when the current episode's condition began to hold
        self.last_t: float | None = None  # when this episode last fired
        self.clear_since: float | None = None
        self.fresh = True                 # no frame seen yet

    @property
    def episode(self) -> bool:
        """Whether an episode is under way (the condition holds, or dropped out for < rearm_s)."""
        return self.since is not None

    def update(self, active: bool, t: float, data: dict, events: list) -> bool:
        """Feed one frame's condition; appends the Event to ``events`` when it fires. Returns
        whether it fired."""
        self.active = bool(active)
        first, self.fresh = self.fresh, False
        eps = 1e-9
        if not active:
            if self.since is not None:
                if self.clear_since is None:
                    self.clear_since = t
                if t - self.clear_since >= self.rearm_s - eps:
                    self.since = self.last_t = self.clear_since = None
            return False
        self.clear_since = None
        if self.since is None:
            self.since = t
        if self.last_t is None:
            fire = first or t - self.since >= self.hold_s - eps
        else:
            fire = self.repeat_s > 0 and t - self.last_t >= self.repeat_s - eps
        if fire:
            events.append(Event(self.name, t, data))
            self.last_t = t
        return fire

    def reset(self) -> None:
        """Forget the episode (e.g. after a preset switch)."""
        self.active = False
        self.since = self.last_t = self.clear_since = None
        self.fresh = True
