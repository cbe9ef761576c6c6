"""WAV output through soundfile, with its JSON sidecar, peaks checked, written atomically.

soundfile's PCM subtypes clip silently, so the peak is checked here before anything is written;
more than two channels go to WAVEX (channel mask); long metadata goes to the JSON sidecar
(soundfile's INFO strings over 2 KB come back empty).
"""

from __future__ import annotations

import json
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
    fmt = "WAVEX" if audio.shape[1] > 2 else "WAV"
    targets = [path] + ([sidecar_path(path)] if sidecar is not None else [])
    with atomic_paths(*targets) as temps:
        with sf.SoundFile(str(temps[0]), "w", sample_rate, audio.shape[1], subtype=subtype, format=fmt) as f:
            _no_peak_chunk(f)
            f.write(audio)
        if sidecar is not None:
            temps[1].write_text(json.dumps(sidecar, indent=2, allow_nan=False, default=_jsonable) + "\n",
                                encoding="utf-8")


class WavStream:
    """A WAV written block by block (a long live recording keeps nothing in memory) under a
    temporary name; :meth:`finish` publishes it and its sidecar, :meth:`abort` removes it.
    Peak and RMS are tracked as blocks arrive, for the sidecar."""

    def __init__(self, path: str | os.PathLike, sample_rate: int, channels: int = 2, subtype: str = "FLOAT") -> None:
        import tempfile

        from sonify.errors import InputError

        if subtype not in SUBTYPES:
            raise ParameterError(f"WAV subtype {subtype!r} is not allowed: must be one of {', '.join(SUBTYPES)}")
        self.path = Path(path)
        if not self.path.parent.is_dir():
            raise InputError(f"{self.path}: output folder {self.path.parent} does not exist")
        fd, name = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=self.path.parent)
        os.close(fd)
        self._tmp = Path(name)
        self.sample_rate, self.channels = int(sample_rate), int(channels)
        self._f = sf.SoundFile(name, "w", self.sample_rate, self.channels, subtype=subtype,
                               format="WAVEX" if channels > 2 else "WAV")
        _no_peak_chunk(self._f)
        self.frames = 0
        self._peak = 0.0
        self._sumsq = 0.0

    def write(self, block: np.ndarray) -> None:
        block = np.asarray(block, dtype=np.float32).reshape(-1, self.channels)
        if len(block):
            self._f.write(block)
            self.frames += len(block)
            self._peak = max(self._peak, float(np.max(np.abs(block))))
            self._sumsq += float(np.sum(np.square(block, dtype=np.float64)))

    def peak_dbfs(self) -> float:
        return 20 * np.log10(self._peak) if self._peak > 0 else float("-inf")

    def rms_dbfs(self) -> float:
        n = self.frames * self.channels
        return 10 * np.log10(self._sumsq / n) if n and self._sumsq > 0 else float("-inf")

    def finish(self, sidecar: dict[str, Any] | None = None) -> None:
        """Close, then rename the WAV (and write its sidecar) into place."""
        from sonify.files import new_file_mode

        self._f.close()
        os.chmod(self._tmp, new_file_mode())
        try:
            if sidecar is None:
                os.replace(self._tmp, self.path)
                return
            with atomic_paths(sidecar_path(self.path)) as (jtmp,):
                jtmp.write_text(json.dumps(sidecar, indent=2, allow_nan=False, default=_jsonable) + "\n",
                                encoding="utf-8")
                os.replace(self._tmp, self.path)  # the sidecar follows as the block closes
        finally:
            self._tmp.unlink(missing_ok=True)

    def abort(self) -> None:
        if not self._f.closed:
            self._f.close()
        self._tmp.unlink(missing_ok=True)


#: libsndfile's SFC_SET_ADD_PEAK_CHUNK (sndfile.h); python-soundfile does not name it.
_SFC_SET_ADD_PEAK_CHUNK = 0x1050


def _no_peak_chunk(f: sf.SoundFile) -> None:
    """libsndfile adds a PEAK chunk with a wall-clock timestamp to float WAVs, so two renders of
    the same input would differ in their header bytes. Turn it off (the sidecar has the peak)."""
    sf._snd.sf_command(f._file, _SFC_SET_ADD_PEAK_CHUNK, sf._ffi.NULL, 0)


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise TypeError(f"not JSON-able: {type(value).__name__}")
