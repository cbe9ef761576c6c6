"""A log of floats that the audio callback fills without allocating.

``log[k % N] = x; k += 1`` builds a new Python int for ``k`` (and for ``k % N``) every time once
it passes 256 (CPython caches only the small ones): 32 B a callback under tracemalloc. Here the
position is a (row, column) pair of ints that already exist (a successor table: the next of each
is looked up, never computed) and the count is a float (exact to 2^53, from CPython's float free
list, not the allocator). A leaf besides numpy.
"""

from __future__ import annotations

import numpy as np


class ValueLog:
    """Up to ``rows * cols`` floats; :meth:`add` is callback-safe. ``wrap``: once full, the oldest
    are overwritten (the last ``rows * cols`` kept); otherwise later values are not kept."""

    def __init__(self, rows: int, cols: int, wrap: bool = True) -> None:
        self.values = np.zeros((rows, cols))
        self._rows = list(self.values)                        # a view per row, made once
        self._next_col = list(range(1, cols)) + [0]           # successor tables: ints made once
        self._next_row = list(range(1, rows)) + [0]
        self.size, self.wrap = rows * cols, wrap
        self._r = 0
        self._c = 0
        self._row = self._rows[0]
        self._full = False
        self.n = 0.0                                          # values added (kept or not)

    def add(self, value: float) -> None:
        self.n += 1.0
        if self._full:
            return
        c = self._c
        self._row[c] = value
        c = self._next_col[c]
        if c == 0:  # the row is full: the next one (after the last, the first again, or stop)
            r = self._next_row[self._r]
            if r == 0 and not self.wrap:
                self._full = True
            self._r, self._row = r, self._rows[r]
        self._c = c

    def __len__(self) -> int:
        return min(int(self.n), self.size)

    def kept(self) -> np.ndarray:
        """The values kept, oldest first while not wrapped (once wrapped, in storage order)."""
        return self.values.reshape(-1)[:len(self)]
