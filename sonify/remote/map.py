"""The remote map: which MIDI message does what, read from a TOML file and checked.

The walker switches presets with a small MIDI remote (BLE/USB) without looking. A mapping file
(TOML, examples in ``samples/remote/``) says which message does what::

    [remote]
    channel = "any"              # or 1..16, as printed on the device
    presets = ["visual-system", "default", "quiet"]   # preset 1, 2, 3 (a name, a .toml, or "quiet")
    announce = "beeps"           # beeps (the preset's number) | wav (prompts below) | speech (espeak-ng)

    [program]                    # Program Change selects a preset by index (0 = the first) ...
    enabled = true
    bank_select = true           # ... index = (CC0 · 128 + CC32) · 128 + program

    [cc]                         # control number -> action
    7 = "volume"                 # the value 0..127 sets the volume across [volume] min_db..max_db
    20 = "volume_up"             # a trigger (value >= 64): one step of [volume] step_db

    [notes]                      # note number -> action, on Note On with velocity > 0
    60 = "next"
    62 = "previous"
    64 = "mute"                  # toggles mute (voices off, heartbeat on)

    [volume]
    min_db = -30.0
    max_db = 6.0
    step_db = 3.0

    [prompts]                    # announce = "wav": one short WAV per preset name
    "visual-system" = "prompts/visual-system.wav"

Every error a mapping file can hold is one line naming the file, the table and the key. The
actions a map can name (:data:`TRIGGERS`, ``volume``) are defined here, with :class:`Action`, so
that the map, the control and the sessions share one vocabulary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from sonify.errors import ParameterError
from sonify.params import read_toml

#: The built-in quiet preset's name, and the action that selects it (voices off, a heartbeat tick).
QUIET = "quiet"
#: Actions a control change or a note can trigger (``volume`` is continuous, CC only).
TRIGGERS = ("next", "previous", "mute", "unmute", "volume_up", "volume_down", QUIET)
CC_ACTIONS = ("volume",) + TRIGGERS
NOTE_ACTIONS = TRIGGERS
ANNOUNCE = ("beeps", "wav", "speech")


@dataclass(frozen=True)
class Action:
    """One thing the remote asks for: ``kind`` is ``preset`` (``value`` = index), ``volume``
    (``value`` = 0..127), or one of :data:`TRIGGERS`."""

    kind: str
    value: int | None = None


@dataclass(frozen=True)
class RemoteMap:
    """A mapping file, checked. ``channel`` is 0-based (None = any)."""

    presets: tuple[str, ...] = ()
    channel: int | None = None
    program: bool = True
    bank_select: bool = True
    cc: dict[int, str] = field(default_factory=dict)
    notes: dict[int, str] = field(default_factory=dict)
    volume_min_db: float = -30.0
    volume_max_db: float = 6.0
    volume_step_db: float = 3.0
    announce: str = "beeps"
    prompts: dict[str, str] = field(default_factory=dict)
    origin: str = "built-in"

    @staticmethod
    def load(path: str | Path) -> "RemoteMap":
        return RemoteMap.from_table(read_toml(path), str(path), base=Path(path).parent)

    @staticmethod
    def default() -> "RemoteMap":
        text = (resources.files("sonify") / "data" / "remote-default.toml").read_text(encoding="utf-8")
        from sonify.params import tomllib

        return RemoteMap.from_table(tomllib.loads(text), "built-in remote map")

    @staticmethod
    def from_table(table: dict[str, Any], where: str, base: Path | None = None) -> "RemoteMap":
        def bad(section: str, key: str, value: Any, allowed: str) -> ParameterError:
            return ParameterError(f"{where} [{section}]: {key} = {value!r} is not allowed: must be {allowed}")

        allowed = {"remote", "program", "cc", "notes", "volume", "prompts"}
        unknown = sorted(set(table) - allowed)
        if unknown:
            raise ParameterError(f"{where}: unknown table [{unknown[0]}]; allowed tables: {', '.join(sorted(allowed))}")
        for name in allowed:
            if name in table and not isinstance(table[name], dict):
                raise ParameterError(f"{where}: '{name}' must be a table ([{name}])")

        def section(name: str, keys: tuple[str, ...] | None) -> dict[str, Any]:
            sec = dict(table.get(name, {}))
            if keys is not None:
                extra = sorted(set(sec) - set(keys))
                if extra:
                    raise ParameterError(f"{where} [{name}]: unknown key {extra[0]!r}; allowed keys: {', '.join(keys)}")
            return sec

        head = section("remote", ("name", "channel", "presets", "announce"))
        channel = head.get("channel", "any")
        if channel == "any":
            chan = None
        elif isinstance(channel, int) and not isinstance(channel, bool) and 1 <= channel <= 16:
            chan = channel - 1
        else:
            raise bad("remote", "channel", channel, '"any" or 1..16')
        presets = head.get("presets", [])
        if not (isinstance(presets, list) and all(isinstance(p, str) and p for p in presets)):
            raise bad("remote", "presets", presets, "a list of preset names or files")
        announce = head.get("announce", "beeps")
        if announce not in ANNOUNCE:
            raise bad("remote", "announce", announce, "one of " + ", ".join(ANNOUNCE))
        prog = section("program", ("enabled", "bank_select"))
        for key in prog:
            if not isinstance(prog[key], bool):
                raise bad("program", key, prog[key], "true or false")

        def numbered(name: str, actions: tuple[str, ...]) -> dict[int, str]:
            out = {}
            for key, value in section(name, None).items():
                if not (key.isdigit() and 0 <= int(key) <= 127):
                    raise ParameterError(f"{where} [{name}]: key {key!r} is not allowed: must be a number 0..127")
                if value not in actions:
                    raise bad(name, key, value, "one of " + ", ".join(actions))
                out[int(key)] = value
            return out

        cc, notes = numbered("cc", CC_ACTIONS), numbered("notes", NOTE_ACTIONS)
        bank_select = prog.get("enabled", True) and prog.get("bank_select", True)
        if bank_select and ({0, 32} & set(cc)):
            raise ParameterError(f"{where} [cc]: controls 0 and 32 are Bank Select while [program] bank_select = true")
        vol = section("volume", ("min_db", "max_db", "step_db"))
        for key in vol:
            v = vol[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not -80 <= v <= 24:
                raise bad("volume", key, v, "a number of dB within -80..24")
        vmin, vmax, step = float(vol.get("min_db", -30.0)), float(vol.get("max_db", 6.0)), float(vol.get("step_db", 3.0))
        if vmax <= vmin:
            raise bad("volume", "max_db", vmax, f"> min_db = {vmin}")
        if not 0 < step <= vmax - vmin:
            raise bad("volume", "step_db", step, f"> 0 and <= max_db - min_db = {vmax - vmin}")
        prompts = {}
        for name, p in section("prompts", None).items():
            if not isinstance(p, str):
                raise bad("prompts", name, p, "a WAV file path")
            path = Path(p) if base is None or Path(p).is_absolute() else base / p
            prompts[name] = str(path)
        if announce == "wav" and not prompts:
            raise ParameterError(f"{where} [remote]: announce = \"wav\" needs a [prompts] table (preset name = WAV file)")
        return RemoteMap(presets=tuple(presets), channel=chan, program=prog.get("enabled", True),
                         bank_select=bank_select, cc=cc, notes=notes, volume_min_db=vmin,
                         volume_max_db=vmax, volume_step_db=step, announce=announce, prompts=prompts, origin=where)
