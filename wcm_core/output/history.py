"""history.csv: one row per coupling step, flushed after every row.

The memory a long run's history takes is bounded: with a file, only the last ``tail``
rows stay in memory (``rows``) and :meth:`HistoryWriter.arrays` reads the file back;
without one the columns are kept as packed float arrays (8 bytes a value, not a dict
per row: 3 KB a step before).
"""

from __future__ import annotations

import csv
import math
import os
from array import array
from collections import deque

import numpy as np


def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, (float, np.floating)):
        return repr(float(v)) if math.isfinite(v) else str(float(v))
    return str(v)


class HistoryWriter:
    """Append rows of scalars to a CSV file.

    The header is the union of the columns seen so far, in order of appearance. When a
    row brings a new column the file is rewritten once (atomically) with the wider header.

    Parameters
    ----------
    path : str or None
        Target file; None keeps the rows in memory only (packed float columns).
    tail : int
        Rows kept as dicts in :attr:`rows` (the latest last).

    Attributes
    ----------
    rows : deque of dict
        The last ``tail`` rows as appended.
    n_rows : int
        Rows appended so far.
    """

    def __init__(self, path, tail=1000):
        self.path = path
        self.columns = []
        self._known = set()     # the columns as a set (a row has ~60 keys)
        self.rows = deque(maxlen=tail)
        self.n_rows = 0
        self._packed = {}       # column -> array('d') (in memory only)
        self._fh = None

    def append(self, row):
        new = [k for k in row if k not in self._known]
        self.rows.append(dict(row))
        if new:
            self.columns += new
            self._known.update(new)
        if self.path is None:
            for c in new:
                self._packed[c] = array("d", [math.nan]) * self.n_rows
            for c in self.columns:
                self._packed[c].append(_num(row.get(c)))
        elif new or self._fh is None:
            self._rewrite(row)
        else:
            self._fh.write(self._line(row))
            self._fh.flush()
        self.n_rows += 1

    def _line(self, row):
        return ",".join(_fmt(row.get(c)) for c in self.columns) + "\n"

    def _rewrite(self, row):
        """The file again with the wider header: the earlier rows from the file itself."""
        old = []
        if self._fh is not None:
            self._fh.close()
            with open(self.path, newline="") as fh:
                old = list(csv.reader(fh))[1:]
        tmp = self.path + ".tmp"
        pad = len(self.columns)
        with open(tmp, "w") as fh:
            fh.write(",".join(self.columns) + "\n")
            for r in old:
                fh.write(",".join(r + [""] * (pad - len(r))) + "\n")
            fh.write(self._line(row))
        os.replace(tmp, self.path)
        self._fh = open(self.path, "a")

    def arrays(self):
        """Columns as float arrays over every row (missing entries are NaN)."""
        if self.path is None:
            return {c: np.array(self._packed[c]) for c in self.columns}
        if self._fh is not None:
            self._fh.flush()
        if self.n_rows == 0 or not os.path.exists(self.path):
            return {c: np.array([]) for c in self.columns}
        return read_csv(self.path)

    def resume(self, n_rows):
        """Continue the file with its first ``n_rows`` rows (a restart: later rows and a
        half-written last line go); the header is the file's."""
        try:
            with open(self.path, newline="") as fh:
                lines = fh.read().split("\n")
        except OSError as exc:
            from ..errors import OutputError

            raise OutputError(f"cannot resume '{self.path}': {exc.strerror or exc}") from None
        if len(lines) < n_rows + 1 or (n_rows and len(lines) == n_rows + 1):
            from ..errors import OutputError

            raise OutputError(f"'{self.path}' has fewer rows than when the checkpoint was "
                              f"written ({n_rows}): not the checkpointed run's history")
        self.columns = lines[0].split(",") if lines[0] else []
        self._known = set(self.columns)
        tmp = self.path + ".tmp"
        with open(tmp, "w") as fh:
            fh.write("".join(line + "\n" for line in lines[:n_rows + 1]))
        os.replace(tmp, self.path)
        self.n_rows = n_rows
        self._fh = open(self.path, "a")

    def close(self):
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def _num(v):
    if v in ("True", "False"):          # a bool column read back from the file
        return float(v == "True")
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def read_csv(path):
    """Read a CSV written by wcm into a dict of float arrays (column -> values)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return {}
    head, body = rows[0], rows[1:]
    return {h: np.array([_num(r[i]) if i < len(r) else math.nan for r in body])
            for i, h in enumerate(head)}
