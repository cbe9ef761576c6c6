"""WAV output through soundfile, with its JSON sidecar, peaks checked, written atomically.

soundfile's PCM subtypes clip silently, so the peak is checked here before anything is written;
more than two channels go to WAVEX (channel mask); long metadata goes to the JSON sidecar
(soundfile's INFO strings over 2 KB come back empty).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import soundfile as sf

from sonify.errors import ParameterError
from sonify.files import atomic_paths, sidecar_path

SUBTYPES = ("FLOAT", "PCM_24", "PCM_16")


def peak_dbfs(audio: np.ndarray) -> float:
    peak = float(np.max(np.abs(audio))) if audio.size else 0.0
    return 20 * np.log10(peak) if peak > 0 else float("-inf")


def rms_dbfs(audio: np.ndarray) -> float:
    rms = float(np.sqrt(np.mean(np.square(audio, dtype=np.float64)))) if audio.size else 0.0
    return 20 * np.log10(rms) if rms > 0 else float("-inf")


def write_wav(path: str | os.PathLike, audio: np.ndarray, sample_rate: int, *, subtype: str = "FLOAT",
              sidecar: dict[str, Any] | None = None) -> None:
    """Write ``audio`` (frames, channels) float and, if given, ``sidecar`` as ``OUT.json``.

    Both appear together or not at all. PCM output refuses samples beyond full scale instead of
    clipping them.
    """
    audio = _checked(path, audio, subtype)
    targets = [path] + ([sidecar_path(path)] if sidecar is not None else [])
    with atomic_paths(*targets) as temps:
        write_samples(temps[0], audio, sample_rate, subtype)
        if sidecar is not None:
            temps[1].write_text(json.dumps(sidecar, indent=2, allow_nan=False, default=jsonable) + "\n",
                                encoding="utf-8")


def _checked(path, audio: np.ndarray, subtype: str) -> np.ndarray:
    """``audio`` as (frames, channels), refused when it cannot be written as it is: an unknown
    subtype, a non-finite sample, or (PCM) a peak beyond full scale, which would clip."""
    if subtype not in SUBTYPES:
        raise ParameterError(f"WAV subtype {subtype!r} is not allowed: must be one of {', '.join(SUBTYPES)}")
    audio = np.asarray(audio)
    if audio.ndim == 1:
        audio = audio[:, None]
    if not np.all(np.isfinite(audio)):
        raise ParameterError(f"{path}: refusing to write non-finite samples")
    peak = float(np.max(np.abs(audio))) if audio.size else 0.0
    if subtype.startswith("PCM") and peak > 1.0:
        raise ParameterError(f"{path}: peak {peak:.3f} exceeds full scale; {subtype} would clip (use FLOAT)")
    return audio


def write_samples(path: str | os.PathLike, audio: np.ndarray, sample_rate: int, subtype: str = "FLOAT") -> None:
    """``audio`` (frames, channels) written to ``path`` as given (e.g. an output set's
    temporary), checked as :func:`write_wav` checks it; WAVEX above 2 channels, no PEAK chunk.
    ``path`` may also be a seekable binary file (io.BytesIO): the same bytes, and no fsync, which
    libsndfile does on closing a named file (about 3 ms, most of writing a 0.5 s stimulus)."""
    audio = _checked(getattr(path, "name", "the WAV") if hasattr(path, "write") else path, audio, subtype)
    fmt = "WAVEX" if audio.shape[1] > 2 else "WAV"
    target = path if hasattr(path, "write") else str(path)
    with sf.SoundFile(target, "w", sample_rate, audio.shape[1], subtype=subtype, format=fmt) as f:
        _no_peak_chunk(f)
        f.write(audio)


class WavBlocks:
    """A WAV written block by block to ``path`` as given (e.g. the temporary an output set hands
    out), keeping nothing but running statistics: the peak and the sum of squares (float64) for
    the sidecar's peak and RMS. ``refuse_clip``: a block beyond full scale in a PCM subtype, or a
    non-finite sample in any, raises ParameterError (the caller discards the file), as
    :func:`write_wav` refuses before writing."""

    def __init__(self, path: str | os.PathLike, sample_rate: int, channels: int = 2, subtype: str = "FLOAT",
                 *, refuse_clip: bool = True) -> None:
        if subtype not in SUBTYPES:
            raise ParameterError(f"WAV subtype {subtype!r} is not allowed: must be one of {', '.join(SUBTYPES)}")
        self.path = Path(path)
        self.subtype = subtype
        self.sample_rate, self.channels = int(sample_rate), int(channels)
        self.refuse_clip = refuse_clip
        self._f = sf.SoundFile(str(path), "w", self.sample_rate, self.channels, subtype=subtype,
                               format="WAVEX" if channels > 2 else "WAV")
        _no_peak_chunk(self._f)
        self.frames = 0
        self._peak = 0.0
        self._sumsq = 0.0
        # blocks are gathered into about BUFFER_S seconds before they are checked and written: a
        # few large writes instead of one per frame (the per-call cost is most of a small block's)
        self._buf = np.zeros((max(1, int(self.sample_rate * self.BUFFER_S)), self.channels), dtype=np.float32)
        self._n = 0
        self._b64 = np.zeros(self._buf.size)  # a buffer's samples in float64, for the sum of squares

    BUFFER_S = 0.5

    def write(self, block: np.ndarray) -> None:
        block = np.asarray(block, dtype=np.float32).reshape(-1, self.channels)
        self.frames += len(block)
        size = len(self._buf)
        while len(block):
            if self._n == 0 and len(block) >= size and block.flags.c_contiguous:  # a whole buffer: checked
                self._write_data(block[:size])  # and written from where it is (the same pieces, no copy)
                block = block[size:]
                continue
            k = min(len(block), size - self._n)
            self._buf[self._n:self._n + k] = block[:k]
            self._n += k
            block = block[k:]
            if self._n == len(self._buf):
                self._flush()

    def _flush(self) -> None:
        if not self._n:
            return
        self._write_data(self._buf[:self._n])
        self._n = 0

    def _write_data(self, data: np.ndarray) -> None:
        """Check ``data`` (at most a buffer of frames), write it, add it to the running peak and
        sum of squares (float64, through a reused buffer)."""
        peak = max(float(data.max()), -float(data.min()))  # |x| max without an |x| array; NaN stays NaN
        if self.refuse_clip:
            if not math.isfinite(peak):
                raise ParameterError(f"{self.path}: refusing to write non-finite samples")
            if self.subtype.startswith("PCM") and peak > 1.0:
                raise ParameterError(f"{self.path}: peak {peak:.3f} exceeds full scale; {self.subtype} "
                                     "would clip (use FLOAT)")
        self._f.write(data)
        self._peak = max(self._peak, peak)
        b = self._b64[: data.size]
        np.copyto(b, data.reshape(-1))
        self._sumsq += float(np.dot(b, b))

    def peak_dbfs(self) -> float:
        if not self._f.closed:
            self._flush()
        return 20 * np.log10(self._peak) if self._peak > 0 else float("-inf")

    def rms_dbfs(self) -> float:
        if not self._f.closed:
            self._flush()
        n = self.frames * self.channels
        return 10 * np.log10(self._sumsq / n) if n and self._sumsq > 0 else float("-inf")

    def close(self) -> None:
        """Write what is gathered, then close the file (a refused block leaves it closed, partial)."""
        if not self._f.closed:
            try:
                self._flush()
            finally:
                self._f.close()


class WavStream(WavBlocks):
    """A WAV written block by block (a long live recording keeps nothing in memory) under a
    temporary name; :meth:`finish` publishes it and its sidecar, :meth:`abort` removes it.
    Peak and RMS are tracked as blocks arrive, for the sidecar (samples are written as they are:
    a recording never stops for a loud block)."""

    def __init__(self, path: str | os.PathLike, sample_rate: int, channels: int = 2, subtype: str = "FLOAT") -> None:
        import tempfile

        from sonify.errors import InputError

        if subtype not in SUBTYPES:
            raise ParameterError(f"WAV subtype {subtype!r} is not allowed: must be one of {', '.join(SUBTYPES)}")
        final = Path(path)
        if not final.parent.is_dir():
            raise InputError(f"{final}: output folder {final.parent} does not exist")
        from sonify.files import temp_prefix  # .NAME.~PID. (NAME cut short): sonify.files.clean_stale

        fd, name = tempfile.mkstemp(prefix=temp_prefix(final.name), suffix=".tmp", dir=final.parent)
        os.close(fd)
        self._tmp = Path(name)
        super().__init__(name, sample_rate, channels, subtype, refuse_clip=False)
        self.path = final

    def finish(self, sidecar: dict[str, Any] | None = None) -> None:
        """Close, then rename the WAV (and write its sidecar) into place."""
        from sonify.files import new_file_mode

        self.close()
        os.chmod(self._tmp, new_file_mode())
        try:
            if sidecar is None:
                os.replace(self._tmp, self.path)
                return
            with atomic_paths(sidecar_path(self.path)) as (jtmp,):
                jtmp.write_text(json.dumps(sidecar, indent=2, allow_nan=False, default=jsonable) + "\n",
                                encoding="utf-8")
                os.replace(self._tmp, self.path)  # the sidecar follows as the block closes
        finally:
            self._tmp.unlink(missing_ok=True)

    def abort(self) -> None:
        """Remove the temporary; a close that fails too (a full disk) does not keep it."""
        try:
            if not self._f.closed:
                self._f.close()
        except Exception:  # noqa: BLE001 - the file is being thrown away
            pass
        finally:
            self._tmp.unlink(missing_ok=True)


#: libsndfile's SFC_SET_ADD_PEAK_CHUNK (sndfile.h); python-soundfile does not name it.
_SFC_SET_ADD_PEAK_CHUNK = 0x1050


def _no_peak_chunk(f: sf.SoundFile) -> None:
    """libsndfile adds a PEAK chunk with a wall-clock timestamp to float WAVs, so two renders of
    the same input would differ in their header bytes. Turn it off (the sidecar has the peak)."""
    sf._snd.sf_command(f._file, _SFC_SET_ADD_PEAK_CHUNK, sf._ffi.NULL, 0)


def jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise TypeError(f"not JSON-able: {type(value).__name__}")
