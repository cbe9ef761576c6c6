"""Live MIDI input ports (python-rtmidi through mido, imported when a port is listed or opened).

A port that disappears (a BLE remote out of range, a USB cable pulled) is reopened when it
returns, the current preset playing on meanwhile (:class:`PortReader`). What the C libraries
print on their own (libasound when there is no ALSA sequencer) is silenced: our error says it in
one line.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import time
from typing import Any, Callable

from sonify.errors import DeviceError
from sonify.remote.control import RemoteControl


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
