"""``--record`` for a live run: the audio callback tees each block it plays into a preallocated
ring (a copy, no allocation, no lock, no I/O); a thread (``sonify-record``) drains the ring to a
:class:`sonify.audio.wav.WavStream` under a temporary name as it fills, so an hour-long walk keeps
nothing in memory. The WAV and its sidecar are published together when the session ends, or
removed if it fails.

If the disk stalls longer than the ring holds (:data:`RING_S` seconds), the oldest samples are
lost: the file gets that many zeros in their place (its length stays the audio's), and
:attr:`Recorder.overflow` counts them. If a write fails (a full disk) the recording stops there,
the session plays on, and at the end one line names the file and the reason; nothing of it is kept.
"""

from __future__ import annotations

import math
import threading
from pathlib import Path
from typing import Any

import numpy as np

from sonify.audio.wav import WavStream

#: Seconds of audio the ring holds between the callback and the disk.
RING_S = 4.0


class Recorder:
    """The ring (``ring_s`` seconds of stereo float32 at ``sample_rate``, a whole number of
    ``block`` s) and the WAV it drains into. :meth:`tee` is the callback's side; :meth:`run` the
    recorder thread's; :meth:`open` and :meth:`finish`/:meth:`abort` the main thread's."""

    def __init__(self, path: str | Path, sample_rate: int, block: int, ring_s: float = RING_S) -> None:
        self.path, self.sample_rate = Path(path), int(sample_rate)
        self.ring = np.zeros((max(1, int(ring_s * sample_rate) // block) * block, 2), dtype=np.float32)
        self.block = block
        # the callback's fast path (whole blocks, block-aligned): a view per block of the ring and
        # the next one of each, made once, so that teeing a block builds no object (no slice, no int)
        self._views = [self.ring[i:i + block] for i in range(0, len(self.ring), block)]
        self._next = list(range(1, len(self._views))) + [0]
        self._at = 0        # the view the next aligned block goes into
        self._aligned = True
        self.written = 0.0  # samples the callback has put in the ring (never wraps; a float, exact)
        self.drained = 0   # samples gone to the WAV (or lost, as zeros)
        self.overflow = 0  # samples lost because the ring was full
        self.overflows = 0  # drains that found the ring overrun (each lost some samples)
        self.writer: WavStream | None = None
        self.error: BaseException | None = None  # the write that failed in the recorder thread

    def open(self) -> None:
        """Start the WAV (under its temporary name): called once the audio device is open, so a
        refused device leaves no file behind."""
        self.writer = WavStream(self.path, self.sample_rate)

    def tee(self, block: np.ndarray, frames: int) -> None:
        """Copy the first ``frames`` rows of ``block`` (frames, 2) into the ring; callback-safe, and
        allocation-free for whole blocks (what a paced device asks for)."""
        if frames == self.block and self._aligned:
            at = self._at
            try:
                np.copyto(self._views[at], block)
            except ValueError:  # (a longer buffer than frames: the general path below)
                pass
            else:
                self._at = self._next[at]
                self.written += frames
                return
        ring = self.ring
        self._aligned = False  # (a partial block: the general path from now on)
        size = len(ring)
        i = int(self.written) % size
        m = min(frames, size - i)
        ring[i:i + m] = block[:m]
        if m < frames:
            ring[:frames - m] = block[m:frames]
        self.written += frames

    def drain(self) -> None:
        """Write what the callback has teed since the last drain (zeros for what was lost)."""
        size = len(self.ring)
        w, r = int(self.written), self.drained
        if w - r > size:
            self.overflows += 1
            self.overflow += w - r - size
            self.writer.write(np.zeros((w - r - size, 2), np.float32))
            r = w - size
        while r < w:
            i = r % size
            m = min(w - r, size - i)
            self.writer.write(self.ring[i:i + m])
            r += m
        self.drained = r

    def run(self, stop: threading.Event, poll_s: float = 0.05) -> None:
        """The recorder thread: drain every ``poll_s`` seconds until ``stop``, then once more. A
        write that fails (a full disk) ends the recording, not the session: the error is kept
        for :meth:`finish` to say in one line, and playing goes on."""
        while True:
            stopping = stop.is_set()
            try:
                self.drain()
            except Exception as e:  # noqa: BLE001 - said by finish(), naming the file
                self.error = e
                return
            if stopping:
                return
            stop.wait(poll_s)

    @property
    def duration_s(self) -> float:
        """Seconds of audio in the WAV so far."""
        return self.writer.frames / self.sample_rate if self.writer is not None else 0.0

    def finish(self, sidecar: dict[str, Any]) -> None:
        """Publish the WAV with ``sidecar`` plus its channels and measured peak/RMS (dBFS; None
        for silence)."""
        from sonify.errors import SonifyError
        from sonify.files import write_error

        w = self.writer
        try:
            if self.error is not None:
                raise self.error
            sidecar.update(channels=2, peak_dbfs=_db_or_none(w.peak_dbfs()), rms_dbfs=_db_or_none(w.rms_dbfs()))
            w.finish(sidecar)
        except SonifyError:
            self.abort()
            raise
        except Exception as e:  # an OSError, libsndfile's "System error." (a full disk): one line
            err = write_error(self.path, e)  # (before abort: the space it frees tells a full disk apart)
            self.abort()
            raise err from None

    def abort(self) -> None:
        """Remove the half-written WAV: no partial recording is left behind."""
        if self.writer is not None:
            self.writer.abort()


def _db_or_none(x: float) -> float | None:
    return round(x, 3) if math.isfinite(x) else None


def live_sidecar(self: Any, stats: dict[str, Any]) -> dict[str, Any]:
    """The recording's sidecar for ``self``, a :class:`sonify.live.session.LiveSession`: an offline
    render's for the starting preset (the next one that is not quiet, if it is), the events as
    played, and ``live``: source, presets, remote, stats."""
    from sonify.inputs.timeline import Timeline  # the offline side: imported when writing
    from sonify.render.offline import Rendered
    from sonify.render.sidecar import make_sidecar

    resolved = next((s.resolved for s in self.slots[self.start:] + self.slots if s.resolved is not None), None)
    rendered = Rendered(audio=np.zeros((0, 2), np.float32),  # the samples are on disk already
                        sample_rate=self.sr, events=self.mixer.events(), frames=self.mixer.frames,
                        limited_blocks=sum(s.engine.limited_blocks for s in self.slots),
                        limiter=stats["limiter"])
    timeline = Timeline(grids=lambda: iter(()), t0=0.0, duration_s=self.recorder.duration_s,
                        identity=getattr(self.source, "identity", {"kind": "given"}))
    sidecar = make_sidecar(resolved, timeline, rendered, seed=None) if resolved is not None else {}
    sidecar["oscillator_limit"] = stats["oscillator_limit"]
    sidecar["live"] = {"source": self.opts.source,
                       "presets": [{"index": s.number, "name": s.name} for s in self.slots],
                       "remote_map": self.rmap.origin if self.rmap is not None else None,
                       "remote_script": self.opts.remote_script, "midi": self.opts.midi,
                       "stats": {k: v for k, v in stats.items() if k != "events"}}  # events: above
    return sidecar
