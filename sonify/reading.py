"""Reading the regular files a command is given: refused at once when they cannot be read.

Every reader of a user's file goes through :func:`open_regular`: it opens with ``O_NONBLOCK`` (so
opening a FIFO or a device returns at once instead of waiting for a writer), ``fstat``s the open
descriptor and refuses anything but a regular file, in one :class:`sonify.errors.InputError`
line naming the file. :func:`regular_file` is the same check by ``os.stat`` alone, for files a
library opens by name. :func:`read_bytes`, :func:`read_text`, :func:`read_json` and
:func:`read_toml` read an input with those checks and a size limit, and turn malformed, non-UTF-8
or too-deeply-nested text (more than :data:`MAX_DEPTH` levels of tables/arrays) into one line.
:func:`check_image_header` refuses a PNG whose header claims more than :data:`MAX_IMAGE_PIXELS`
before any decoder allocates it. :func:`sha256_file` identifies an input.
(:mod:`sonify.files` re-exports them beside the output layer.)

A leaf: imports only :mod:`sonify.errors` and the standard library.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import stat
import struct
from pathlib import Path
from typing import IO, Any

from sonify.errors import InputError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

#: Deepest nesting of tables/arrays (objects/lists) accepted in a TOML or JSON input: the project's
#: own files nest 4 levels at most; Python's parsers recurse and fail near 1000.
MAX_DEPTH = 32
#: Largest picture (width x height, from its header) any image input may claim: 100 megapixels.
MAX_IMAGE_PIXELS = 100_000_000


#: Most files a folder input may hold (frames of a pairs or depth folder): 1 M, a day at 10 fps.
MAX_FOLDER_FILES = 1_000_000


def folder_files(folder: Path) -> dict[tuple[int, int], Path]:
    """(device, inode) -> path of every regular file under ``folder`` (symlinks followed to
    files, as the readers do), for the clash check of a folder input; more than
    :data:`MAX_FOLDER_FILES` is a one-line error (a folder of frames is not a disk)."""
    found: dict[tuple[int, int], Path] = {}
    for top, _dirs, names in os.walk(folder):
        for n in names:
            q = Path(top) / n
            with contextlib.suppress(OSError):
                st = os.stat(q)
                found.setdefault((st.st_dev, st.st_ino), q)
        if len(found) > MAX_FOLDER_FILES:
            raise InputError(f"{folder}: an input folder of more than {MAX_FOLDER_FILES} files")
    return found


def _os_reason(e: OSError) -> str:
    if e.errno == errno.ELOOP:
        return "a symlink loop"
    return e.strerror or str(e)


def regular_file(path: str | os.PathLike, what: str = "input") -> Path:
    """``path`` if it is a regular file (symlinks followed), else one-line InputError: missing,
    a folder, a symlink loop, or a FIFO/device/socket (an ``open`` on those can block forever).
    Stat, no open."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise InputError(f"{p}: no such {what}") from None
    except OSError as e:
        raise InputError(f"{p}: cannot read {what} ({_os_reason(e)})") from None
    _check_mode(p, st.st_mode, what)
    return p


def _check_mode(p: Path, mode: int, what: str) -> None:
    if stat.S_ISDIR(mode):
        raise InputError(f"{p}: {what} is a folder, not a file")
    if not stat.S_ISREG(mode):
        raise InputError(f"{p}: {what} is not a regular file (a FIFO, device or socket); give a file")


def open_regular(path: str | os.PathLike, what: str = "input") -> IO[bytes]:
    """``path`` opened for binary reading if it is a regular file, else one-line InputError.

    Opened with ``O_NONBLOCK`` so a FIFO (no writer) or a device cannot hold the ``open``; the
    check is made on the open descriptor (``fstat``), so the file cannot be swapped in between;
    ``O_NONBLOCK`` is then cleared for ordinary reads."""
    p = Path(path)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(p, flags)
    except FileNotFoundError:
        raise InputError(f"{p}: no such {what}") from None
    except IsADirectoryError:
        raise InputError(f"{p}: {what} is a folder, not a file") from None
    except OSError as e:
        raise InputError(f"{p}: cannot read {what} ({_os_reason(e)})") from None
    try:
        _check_mode(p, os.fstat(fd).st_mode, what)
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_bytes(path: str | os.PathLike, what: str = "input", max_bytes: int = 64 << 20) -> bytes:
    """The bytes of a regular input file (:func:`open_regular`) of at most ``max_bytes``."""
    p = Path(path)
    with open_regular(p, what) as f:
        try:
            size = os.fstat(f.fileno()).st_size
            if size > max_bytes:
                raise InputError(f"{p}: {what} is {size} bytes; at most {max_bytes} are read")
            data = f.read(max_bytes + 1)
        except OSError as e:
            raise InputError(f"{p}: cannot read {what} ({_os_reason(e)})") from None
    if len(data) > max_bytes:
        raise InputError(f"{p}: {what} is more than {max_bytes} bytes; at most {max_bytes} are read")
    return data


def read_text(path: str | os.PathLike, what: str = "input", max_bytes: int = 64 << 20,
              encoding: str = "utf-8") -> str:
    """UTF-8 text of a regular input file (:func:`read_bytes`); badly encoded is one line."""
    data = read_bytes(path, what, max_bytes)
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as e:
        raise InputError(f"{Path(path)}: {what} is not UTF-8 text (byte {e.start})") from None


def nesting_depth(value: Any) -> int:
    """How many dicts/lists deep ``value`` goes (a scalar is 0, ``{"a": [1]}`` is 2); iterative,
    so it cannot itself overflow the stack."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, dict):
            children = v.values()
        elif isinstance(v, list):
            children = v
        else:
            continue
        deepest = max(deepest, d)
        if d > MAX_DEPTH:
            break
        stack.extend((c, d + 1) for c in children)
    return deepest


def check_depth(value: Any, where: str) -> Any:
    """``value`` if it nests at most :data:`MAX_DEPTH` levels, else a one-line InputError."""
    if nesting_depth(value) > MAX_DEPTH:
        raise _too_deep(where)
    return value


def read_json(path: str | os.PathLike, what: str = "JSON file", max_bytes: int = 64 << 20) -> Any:
    """Parse a JSON input; malformed, non-UTF-8 or too deeply nested text (more than
    :data:`MAX_DEPTH` levels; Python's parser recurses) is a one-line InputError naming the file."""
    p = Path(path)
    text = read_text(p, what, max_bytes)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"{p}: {what} is not valid JSON (line {e.lineno}: {e.msg})") from None
    except RecursionError:  # (the C parser's own limit: far deeper than MAX_DEPTH)
        raise _too_deep(f"{p}: {what}") from None
    return check_depth(data, f"{p}: {what}")


def _too_deep(where: str) -> InputError:
    return InputError(f"{where} is nested too deeply (more than {MAX_DEPTH} levels of tables or arrays)")


def parse_toml(text: str, where: str) -> dict[str, Any]:
    """Parse TOML text; a syntax error or nesting deeper than :data:`MAX_DEPTH` is one line naming ``where``."""
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{where}: not valid TOML ({e})") from None
    except RecursionError:
        raise _too_deep(where) from None
    return check_depth(table, where)


def read_toml(path: str | os.PathLike, what: str = "TOML file", max_bytes: int = 64 << 20) -> dict[str, Any]:
    """Read and parse a TOML input (:func:`read_text`, :func:`parse_toml`)."""
    return parse_toml(read_text(path, what, max_bytes), str(Path(path)))


def check_image_header(path: str | os.PathLike, what: str = "image") -> None:
    """Refuse (one line) a PNG whose header claims more than :data:`MAX_IMAGE_PIXELS` pixels,
    before a decoder allocates it; other formats are left to the decoder."""
    p = Path(path)
    with open_regular(p, what) as f:
        head = f.read(33)
    if head[:8] == b"\x89PNG\r\n\x1a\n" and len(head) >= 24 and head[12:16] == b"IHDR":
        w, h = struct.unpack(">II", head[16:24])
        if w * h > MAX_IMAGE_PIXELS:
            raise InputError(f"{p}: {what} header says {w} x {h} pixels: more than the "
                             f"{MAX_IMAGE_PIXELS // 1_000_000} M pixel limit")


def read_image_bytes(path: str | os.PathLike, what: str = "image", max_bytes: int = 1 << 30) -> bytes:
    """The bytes of an image input (for ``cv2.imdecode``), its header checked first
    (:func:`check_image_header`)."""
    check_image_header(path, what)
    return read_bytes(path, what, max_bytes)


def sha256_file(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open_regular(path) as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
