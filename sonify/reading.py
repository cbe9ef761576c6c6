"""Reading the regular files a command is given: refused at once when they cannot be read.

:func:`regular_file` refuses (one line) what is missing, a folder where a file is expected, or a
FIFO/device (which would block ``open`` forever), using ``os.stat`` before any ``open``.
:func:`read_text` and :func:`read_json` read a text or JSON input with those checks, with a size
limit, and turn malformed, non-UTF-8 or too-deeply-nested text into one
:class:`sonify.errors.InputError` naming the file. :func:`sha256_file` identifies an input.
(:mod:`sonify.files` re-exports them beside the output layer.)

A leaf: imports only :mod:`sonify.errors` and the standard library.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from pathlib import Path
from typing import Any

from sonify.errors import InputError


def regular_file(path: str | os.PathLike, what: str = "input") -> Path:
    """``path`` if it is a regular file (symlinks followed), else one-line InputError: missing,
    a folder, or a FIFO/device/socket (an ``open`` on those can block forever). Stat, no open."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise InputError(f"{p}: no such {what}") from None
    except OSError as e:
        raise InputError(f"{p}: cannot read {what} ({e.strerror or e})") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{p}: {what} is a folder, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{p}: {what} is not a regular file (a FIFO, device or socket); give a file")
    return p


def read_text(path: str | os.PathLike, what: str = "input", max_bytes: int = 64 << 20) -> str:
    """UTF-8 text of a regular input file (:func:`regular_file`) of at most ``max_bytes``;
    unreadable, too big or badly encoded is a one-line InputError."""
    p = regular_file(path, what)
    try:
        size = os.stat(p).st_size
        if size > max_bytes:
            raise InputError(f"{p}: {what} is {size} bytes; at most {max_bytes} are read")
        return p.read_bytes().decode("utf-8")
    except OSError as e:
        raise InputError(f"{p}: cannot read {what} ({e.strerror or e})") from None
    except UnicodeDecodeError as e:
        raise InputError(f"{p}: {what} is not UTF-8 text (byte {e.start})") from None


def read_json(path: str | os.PathLike, what: str = "JSON file", max_bytes: int = 64 << 20) -> Any:
    """Parse a JSON input; malformed, non-UTF-8, NaN-free-violating or too deeply nested text
    (Python's parser recurses: ~1000 levels) is a one-line InputError naming the file."""
    p = Path(path)
    text = read_text(p, what, max_bytes)
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"{p}: {what} is not valid JSON (line {e.lineno}: {e.msg})") from None
    except RecursionError:
        raise InputError(f"{p}: {what} is nested too deeply") from None


def sha256_file(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(regular_file(path), "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
