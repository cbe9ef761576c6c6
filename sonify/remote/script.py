"""Scripted presses: a MIDI file's messages fed to a remote control at their own times.

``--remote-script FILE.mid`` plays the same presses live (from a thread, on the session's clock)
and offline (fed at each frame's time), so a switch can be rehearsed, rendered and measured.
"""

from __future__ import annotations

import io
import math
import threading
from pathlib import Path
from typing import Any, Callable

from sonify.errors import InputError
from sonify.reading import read_bytes

#: Largest MIDI script read (bytes): a press script is a few kilobytes.
MAX_MIDI_BYTES = 16 << 20
from sonify.remote.control import RemoteControl


class MidiScript:
    """A MIDI file's channel messages with their times in seconds (tempo map applied)."""

    def __init__(self, path: str | Path) -> None:
        import mido

        self.path = Path(path)
        data = read_bytes(self.path, "MIDI file", MAX_MIDI_BYTES)  # a regular file: a FIFO would block
        try:
            mf = mido.MidiFile(file=io.BytesIO(data))
            if not mf.ticks_per_beat or mf.ticks_per_beat < 0:
                raise ValueError(f"ticks per beat {mf.ticks_per_beat} (a division by zero); must be 1 or more")
            events, t = [], 0.0
            for msg in mf:  # merged tracks, msg.time = seconds since the previous message
                t += msg.time
                if not msg.is_meta:
                    events.append((t, msg))
            if not math.isfinite(t):
                raise ValueError(f"message times add up to {t} s")
        except (OSError, EOFError, ValueError, KeyError, IndexError, TypeError, ZeroDivisionError,
                OverflowError) as e:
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
