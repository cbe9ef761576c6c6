"""CSV cells a spreadsheet cannot run: the one rule for every CSV sonify writes.

A spreadsheet treats a cell starting with ``=``, ``+``, ``-`` or ``@`` (and, in some, a tab or a
carriage return) as a formula and may run it ("CSV injection"). sonify writes trial tables,
``manifest.csv`` and belt schedules; any *text* cell starting with one of those characters is
written with a leading apostrophe (``'=cmd()``), which every spreadsheet shows as text. Numbers
(``-0.5``, ``+3``, ``-1e-3``) stay as they are: they are data, not formulas. Reading a table back
(:func:`from_cell`) drops that one apostrophe again, so a table sonify wrote reads as it was made.

A leaf: the standard library only.
"""

from __future__ import annotations

import re

#: First characters a spreadsheet may take for a formula.
FORMULA_START = ("=", "+", "-", "@", "\t", "\r")
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


def to_cell(value: object) -> object:
    """``value`` as written to a CSV cell: a text starting like a formula gets a leading ``'``;
    numbers and anything else are unchanged."""
    if isinstance(value, str) and value.startswith(FORMULA_START) and not _NUMBER.fullmatch(value):
        return "'" + value
    return value


def from_cell(text: str) -> str:
    """A cell as read back: the apostrophe :func:`to_cell` added is removed."""
    if text.startswith("'") and text[1:].startswith(FORMULA_START):
        return text[1:]
    return text


def safe_row(row: dict) -> dict:
    """Every cell of a CSV row through :func:`to_cell`."""
    return {k: to_cell(v) for k, v in row.items()}
