"""Remote control by MIDI: a mapping file turns messages into actions on the live session.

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

Anything else is ignored and counted: malformed data (bad bytes, out-of-range values, objects
that are not MIDI messages) as ``ignored``, valid messages without a mapping (sysex, clock, other
channels, unmapped controls/notes, a program beyond the preset list) as ``unmapped``. Nothing a
remote sends can raise out of :meth:`RemoteControl.feed`.

Sources of messages: a live port by name (python-rtmidi through mido, imported when a port is
opened; a port that disappears is reopened when it returns, the current preset playing on), a
MIDI file played at its own times (``--remote-script``: live and offline), and an in-memory port
(:class:`MemoryPort`) for tests. Every source feeds a :class:`RemoteControl`; the live pipeline
and the offline renderer drain its actions at frame boundaries into a :class:`ControlState`.
"""

from __future__ import annotations

import collections
import contextlib
import math
import os
import sys
import threading
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Iterable

from sonify.errors import DeviceError, InputError, ParameterError
from sonify.params import read_toml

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


# --- sources -----------------------------------------------------------------------------------------

class MemoryPort:
    """Factory of an in-memory MIDI port (``mido.ports.BaseIOPort``): ``send`` a message and it
    can be received; ``send_raw`` puts raw bytes through mido's parser; ``unplug``/``plug`` make
    it vanish and return (reading a vanished port raises OSError, as a real one does)."""

    def __new__(cls, name: str = "memory"):
        import mido.ports

        class _Port(mido.ports.BaseIOPort):
            def _open(self, **kwargs):
                self.present = True

            def _send(self, msg):
                self._messages.append(msg)

            def send_raw(self, data):
                with self._lock:
                    self._parser.feed(bytes(data))

            def _receive(self, block=True):
                if not self.present:
                    raise OSError(f"MIDI port {self.name!r} is gone")
                return None

            def unplug(self):
                self.present = False

            def plug(self):
                self.present = True

        return _Port(name)


@contextlib.contextmanager
def _quiet_c_stderr():
    """Silence what C libraries write to file descriptor 2 (libasound prints its own line when
    /dev/snd/seq is missing; our error says it in one line)."""
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def list_midi_inputs() -> list[str]:
    """Names of the live MIDI input ports (python-rtmidi); DeviceError when there is no backend."""
    import mido

    try:
        with _quiet_c_stderr():
            return list(mido.get_input_names())
    except ImportError:
        raise DeviceError("MIDI ports need python-rtmidi: pip install python-rtmidi") from None
    except Exception as e:  # rtmidi's own errors: no ALSA sequencer (/dev/snd/seq), no JACK
        raise DeviceError(f"cannot list MIDI ports ({type(e).__name__}: {e}); "
                          "python-rtmidi needs the ALSA sequencer (/dev/snd/seq) or JACK") from None


def open_midi_input(name: str):
    """Open the live input port whose name is ``name`` or contains it (case-insensitive)."""
    import mido

    names = list_midi_inputs()
    match = [n for n in names if n == name] or [n for n in names if name.lower() in n.lower()]
    if not match:
        raise DeviceError(f"MIDI port {name!r} not found; available: {', '.join(names) or 'none'}")
    with _quiet_c_stderr():
        return mido.open_input(match[0])


class PortReader:
    """A thread that feeds a :class:`RemoteControl` from a port, reopening it when it returns.

    ``opener()`` returns an open mido input port or raises; while it fails (or the port fails
    while reading), the reader retries every ``retry_s`` and nothing else changes: the current
    preset keeps playing. ``present()`` (optional) says whether the port still exists (a real
    rtmidi port that is unplugged goes quiet rather than failing)."""

    def __init__(self, opener: Callable[[], Any], control: RemoteControl, *, present: Callable[[], bool] | None = None,
                 poll_s: float = 0.005, retry_s: float = 1.0, log: Callable[[str], None] | None = None) -> None:
        self.opener, self.control, self.present = opener, control, present
        self.poll_s, self.retry_s = poll_s, retry_s
        self.log = log or (lambda line: sys.stderr.write(line + "\n"))
        self.counts = {"opened": 0, "lost": 0}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sonify-midi", daemon=True)

    def start(self) -> "PortReader":
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def _run(self) -> None:
        port = None
        next_check = 0.0
        while not self._stop.is_set():
            if port is None:
                try:
                    port = self.opener()
                except Exception as e:  # not there (yet): keep playing, try again
                    if self.counts["opened"] == 0 and self.counts["lost"] == 0:
                        self.log(f"sonify: MIDI remote not available ({e}); retrying every {self.retry_s:g} s")
                        self.counts["lost"] += 1
                    self._stop.wait(self.retry_s)
                    continue
                self.counts["opened"] += 1
                if self.counts["opened"] > 1 or self.counts["lost"]:
                    self.log("sonify: MIDI remote connected")
            try:
                for msg in port.iter_pending():
                    self.control.feed(msg)
                now = time.monotonic()
                if self.present is not None and now >= next_check:
                    next_check = now + self.retry_s
                    if not self.present():
                        raise OSError("port disappeared")
            except Exception as e:
                self.counts["lost"] += 1
                self.log(f"sonify: MIDI remote lost ({e}); the current preset keeps playing")
                try:
                    port.close()
                except Exception:
                    pass
                port = None
                self._stop.wait(self.retry_s)
                continue
            self._stop.wait(self.poll_s)
        if port is not None:
            try:
                port.close()
            except Exception:
                pass


class MidiScript:
    """A MIDI file's channel messages with their times in seconds (tempo map applied)."""

    def __init__(self, path: str | Path) -> None:
        import mido

        self.path = Path(path)
        if not self.path.is_file():
            raise InputError(f"{path}: no such MIDI file")
        try:
            mf = mido.MidiFile(str(self.path))
            events, t = [], 0.0
            for msg in mf:  # merged tracks, msg.time = seconds since the previous message
                t += msg.time
                if not msg.is_meta:
                    events.append((t, msg))
        except (OSError, EOFError, ValueError, KeyError, IndexError, TypeError) as e:
            raise InputError(f"{path}: not a readable MIDI file ({type(e).__name__}: {e})") from None
        self.events: list[tuple[float, Any]] = events
        self._next = 0

    def feed_until(self, t_s: float, control: RemoteControl) -> int:
        """Feed every message at or before ``t_s`` not fed yet; returns how many."""
        n = 0
        while self._next < len(self.events) and self.events[self._next][0] <= t_s + 1e-9:
            control.feed(self.events[self._next][1])
            self._next += 1
            n += 1
        return n

    def play(self, control: RemoteControl, clock: Callable[[], float], stop: threading.Event) -> threading.Thread:
        """Feed the messages at their times on ``clock()`` (seconds since the session started),
        from a thread; returns it (started)."""

        def run() -> None:
            while self._next < len(self.events) and not stop.is_set():
                wait = self.events[self._next][0] - clock()
                if wait > 0:
                    stop.wait(min(wait, 0.05))
                    continue
                self.feed_until(clock(), control)

        th = threading.Thread(target=run, name="sonify-midi-script", daemon=True)
        th.start()
        return th


def write_midi_script(path: str | Path, events: list[tuple[float, Any]], tempo_bpm: float = 120.0) -> None:
    """Write (t_s, mido.Message) events as a one-track MIDI file (for tests and examples)."""
    import mido

    mf = mido.MidiFile(ticks_per_beat=480)
    track = mido.MidiTrack()
    mf.tracks.append(track)
    tempo = mido.bpm2tempo(tempo_bpm)
    track.append(mido.MetaMessage("set_tempo", tempo=tempo, time=0))
    last = 0
    for t, msg in sorted(events, key=lambda e: e[0]):
        tick = int(round(mido.second2tick(t, 480, tempo)))
        track.append(msg.copy(time=tick - last))
        last = tick
    mf.save(str(path))
