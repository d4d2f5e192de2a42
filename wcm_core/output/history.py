"""history.csv: one row per coupling step, flushed after every row."""

from __future__ import annotations

import csv
import math
import os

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
        Target file; None keeps the rows in memory only.
    """

    def __init__(self, path):
        self.path = path
        self.columns = []
        self.rows = []
        self._fh = None

    def append(self, row):
        new = [k for k in row if k not in self.columns]
        self.rows.append(dict(row))
        if self.path is None:
            self.columns += new
            return
        if new or self._fh is None:
            self.columns += new
            self._rewrite()
        else:
            self._fh.write(",".join(_fmt(row.get(c)) for c in self.columns) + "\n")
            self._fh.flush()

    def _rewrite(self):
        if self._fh is not None:
            self._fh.close()
        tmp = self.path + ".tmp"
        with open(tmp, "w") as fh:
            fh.write(",".join(self.columns) + "\n")
            for r in self.rows:
                fh.write(",".join(_fmt(r.get(c)) for c in self.columns) + "\n")
        os.replace(tmp, self.path)
        self._fh = open(self.path, "a")

    def arrays(self):
        """Columns as float arrays (missing entries are NaN)."""
        return {c: np.array([_num(r.get(c)) for r in self.rows]) for c in self.columns}

    def close(self):
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def _num(v):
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
