"""The names of outputs and of their temporaries: what an output may be called, and the
temporaries' naming scheme that lets a later run find and remove what a killed one left.

- :func:`check_name`: an output name must be valid UTF-8 (sidecars, manifests and belt JSON record
  names as UTF-8 text), hold no control character (a newline would split a ``wrote`` line and a
  CSV row) and fit the folder's NAME_MAX (255 bytes on most file systems).
- :func:`temp_prefix`: a temporary is ``.NAME.~PID.XXXXXXXX.tmp`` with NAME cut to
  :data:`TEMP_NAME_KEEP` characters, so an output name of up to 255 bytes still has a legal
  temporary; the PID is always whole.
- :func:`clean_stale`: removes the temporaries of processes that are gone (by that PID).

A leaf: imports only :mod:`sonify.errors` and the standard library.
"""

from __future__ import annotations

import contextlib
import os
import re
import unicodedata
from pathlib import Path

from sonify.errors import InputError


class OutputError(InputError, OSError):
    """An output cannot be made: it would replace an input or another output, its folder is
    missing or unwritable, or writing it failed (disk full, read-only). One line, exit 2."""


#: A temporary exactly as sonify names one: ``.NAME.~PID.`` then 8 of mkstemp's characters
#: (lowercase letters, digits, ``_``; a rollback copy uses 8 hex digits), then ``.tmp``.
_TEMP_RE = re.compile(r"^\..+\.~([1-9]\d{0,9})\.[a-z0-9_]{8}\.tmp$")


def check_name(path: Path, role: str) -> None:
    """Refuse (one line, before anything is written) an output name the sidecars cannot record or
    a file system cannot hold: not valid UTF-8 (a surrogate-escaped byte from an undecodable
    name), a control character (a newline, a tab, ESC, DEL, C1 controls, U+2028/U+2029), or a
    file name longer than the folder allows (NAME_MAX bytes, 255 on most file systems)."""
    text = str(path)
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as e:
        code = ord(e.object[e.start])
        byte = f"byte 0x{code - 0xDC00:02X}" if 0xDC80 <= code <= 0xDCFF else f"U+{code:04X}"
        raise OutputError(f"{text}: {role}'s name is not valid UTF-8 ({byte}); sidecars record names as "
                          "UTF-8 text: choose a UTF-8 name") from None
    bad = [c for c in text if unicodedata.category(c) in ("Cc", "Zl", "Zp")]
    if bad:
        raise OutputError(f"{text!r}: {role}'s name holds a control character (U+{ord(bad[0]):04X}); "
                          "names may not hold newlines, tabs or other control characters")
    size = len(path.name.encode("utf-8"))
    limit = _name_max(path.parent)
    if size > limit:
        raise OutputError(f"{path.name[:40]}...: {role}'s name is {size} bytes; a file name in {path.parent} "
                          f"is at most {limit} bytes")


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return 255


#: Longest NAME kept in a temporary's name ``.NAME.~PID.XXXXXXXX.tmp``: with a PID of up to 10
#: digits the whole stays within 200 + 26 bytes, under the 255 of any common file system.
TEMP_NAME_KEEP = 200


def temp_prefix(name: str) -> str:
    """``.NAME.~PID.`` for a temporary of output ``name``: NAME made ASCII (libraries need
    encodable names) and cut to :data:`TEMP_NAME_KEEP` characters, so any legal output name (up to
    255 bytes) has a legal temporary; the PID stays whole, for :func:`clean_stale`."""
    safe = name.encode("ascii", "replace").decode().replace("?", "_")[:TEMP_NAME_KEEP]
    return f".{safe}.~{os.getpid()}."


def clean_stale(folder: str | os.PathLike) -> list[Path]:
    """Remove this module's temporaries in ``folder`` whose process is gone (killed outright, so
    no handler ran); returns what was removed. A live process's temporaries (it may be a parallel
    job) are left alone, as is anything not named ``.NAME.~PID.XXXXXXXX.tmp``."""
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        m = _TEMP_RE.match(name)
        if m and not pid_alive(int(m.group(1))):
            p = Path(folder) / name
            with contextlib.suppress(OSError):
                p.unlink()
                removed.append(p)
    return removed


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (``os.kill(pid, 0)``; another user's process counts)."""
    if pid <= 0:
        return False
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):
        return False
    except PermissionError:  # exists, another user's
        pass
    return True
