"""Safe file output: every file is written under a temporary name and renamed into place, so an
error or an interruption never leaves a half-written output behind."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator

from sonify.errors import InputError


@contextlib.contextmanager
def atomic_paths(*paths: str | os.PathLike) -> Iterator[list[Path]]:
    """Yield temporary paths beside ``paths``; rename all of them into place only if the block
    succeeds, delete them otherwise. Use it to publish a WAV and its sidecar together."""
    finals = [Path(p) for p in paths]
    for f in finals:
        if not f.parent.is_dir():
            raise InputError(f"{f}: output folder {f.parent} does not exist")
    temps = []
    try:
        for f in finals:  # unique names: parallel jobs may write beside each other
            fd, name = tempfile.mkstemp(prefix=f".{f.name}.", suffix=".tmp", dir=f.parent)
            os.close(fd)
            temps.append(Path(name))
        yield temps
        mode = new_file_mode()  # mkstemp makes 0600 files; give them the usual permissions
        for tmp, final in zip(temps, finals):
            os.chmod(tmp, mode)
            os.replace(tmp, final)
    finally:
        for tmp in temps:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()


def new_file_mode() -> int:
    """The permissions an ordinary new file gets under the current umask (0o666 & ~umask)."""
    old = os.umask(0o022)
    os.umask(old)
    return 0o666 & ~old


def write_json(path: str | os.PathLike, data: Any) -> None:
    """Write JSON atomically (indented, UTF-8, keys in insertion order)."""
    with atomic_paths(path) as (tmp,):
        tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")


def sha256_file(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def sidecar_path(wav_path: str | os.PathLike) -> Path:
    """``OUT.wav`` -> ``OUT.json``."""
    return Path(wav_path).with_suffix(".json")
