"""Progress of a long command on stderr, for screen readers as much as for eyes.

On a terminal one line is rewritten in place (``\\r``) at most every :data:`TTY_EVERY_S` (0.5 s
of wall time, so a long render shows a change well within every 2 s); when stderr is not a
terminal (a log, a pipe, a screen reader's transcript) a plain line is written at most every
:data:`PLAIN_EVERY_S` (5 s), so a short run prints none. ``--quiet`` prints nothing. Each line
holds one fact: what, how far (in the task's own unit: seconds of audio, frames, views), the
percentage and, after a second, the wall time left. No colour, no bar characters to read out.

The clock is injectable (``clock``: seconds, monotonic) so the rate limits are tested without
waiting; stdout stays for the command's results.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any, Callable, Iterable, Iterator

#: Wall seconds between redraws of the in-place line on a terminal.
TTY_EVERY_S = 0.5
#: Wall seconds between plain lines when stderr is not a terminal.
PLAIN_EVERY_S = 5.0


def add_quiet_option(p: argparse.ArgumentParser) -> None:
    """--quiet: no progress on stderr (results and errors are still printed)."""
    p.add_argument("-q", "--quiet", action="store_true",
                   help="print no progress on stderr (results and errors still print; default: progress shown)")


def clock_text(seconds: float) -> str:
    """Wall time as ``M:SS`` (or ``H:MM:SS`` from an hour)."""
    s = max(0, int(round(seconds)))
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class Progress:
    """How far a task of ``total`` (in ``unit``: "s" of audio, "frames", ...) has come, on ``stream``.

    ``update(done)`` with the amount done so far (same unit); ``finish()`` once at the end (on a
    terminal it leaves the last line complete, with a newline); ``clear()`` before an error line,
    so the error stands on a line of its own. ``tty`` defaults to ``stream.isatty()``."""

    def __init__(self, what: str, total: float, unit: str, *, quiet: bool = False, stream: Any = None,
                 tty: bool | None = None, clock: Callable[[], float] | None = None) -> None:
        self.what, self.total, self.unit = what, float(total), unit
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        if tty is None:
            tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.tty = tty
        self.clock = clock or time.monotonic
        self.start = self.clock()
        self.every = TTY_EVERY_S if tty else PLAIN_EVERY_S
        self.last: float | None = None if tty else self.start  # a terminal shows the start at once
        self.done = 0.0
        self.width = 0  # characters of the line now on the terminal
        self.lines = 0  # lines (or in-place redraws) written

    def text(self) -> str:
        """The line: ``render: 12.0 of 600.0 s (2 %), 1:10 left``."""
        frac = min(1.0, self.done / self.total) if self.total > 0 else 1.0
        amount = (f"{self.done:.1f} of {self.total:.1f} {self.unit}" if self.unit == "s"
                  else f"{self.done:.0f} of {self.total:.0f} {self.unit}")
        line = f"{self.what}: {amount} ({int(frac * 100)} %)"
        elapsed = self.clock() - self.start
        if 0 < frac < 1 and elapsed >= 1.0:
            line += f", {clock_text(elapsed * (1 - frac) / frac)} left"
        return line

    def update(self, done: float) -> None:
        self.done = done
        if self.quiet:
            return
        now = self.clock()
        if self.last is not None and now - self.last < self.every:
            return
        self.last = now
        self._write(self.text())

    def advance(self, amount: float) -> None:
        self.update(self.done + amount)

    def _write(self, line: str) -> None:
        if self.tty:
            self.stream.write("\r" + line + " " * max(0, self.width - len(line)))
            self.width = len(line)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
        self.lines += 1

    def finish(self) -> None:
        """On a terminal: the line redrawn complete and ended; elsewhere nothing more."""
        if self.quiet or not self.tty or self.lines == 0:
            return
        self.done = max(self.done, self.total)
        self._write(self.text())
        self.stream.write("\n")
        self.stream.flush()
        self.width = 0

    def clear(self) -> None:
        """Blank the in-place line (before an error or a result line on the same terminal)."""
        if self.tty and self.width:
            self.stream.write("\r" + " " * self.width + "\r")
            self.stream.flush()
            self.width = 0

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, kind, value, tb) -> None:
        if kind is None:
            self.finish()
        else:
            self.clear()

    def iterate(self, items: Iterable, step: float = 1.0) -> Iterator:
        """Each item of ``items``, counting ``step`` done after it."""
        for item in items:
            yield item
            self.advance(step)


class ProgressWriter:
    """A :class:`sonify.audio.wav.WavBlocks` (anything with ``write(block)`` and ``sample_rate``)
    that reports the seconds of audio written to a :class:`Progress`; everything else passes through."""

    def __init__(self, writer: Any, progress: Progress) -> None:
        self._writer = writer
        self._progress = progress
        self._sr = float(writer.sample_rate)

    def write(self, block) -> None:
        self._writer.write(block)
        self._progress.advance(len(block) / self._sr)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._writer, name)
