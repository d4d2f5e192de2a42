"""coupling.csv: one row per sub-iteration, parseable by scripts (wcm_core.output.read_csv)."""

from __future__ import annotations

import os
from collections import deque

COLUMNS = ("step", "t", "dt", "iteration", "residual_abs", "residual_rel", "displacement_rel",
           "relaxation", "converged")


class CouplingLog:
    """Append-and-flush CSV of the sub-iteration residuals (None: in memory only)."""

    def __init__(self, out_dir, tail=1000):
        self.rows = deque(maxlen=tail)     # the last rows (a long run's memory is bounded)
        self._fh = None
        # opened at the first row: a scene rejected during set-up writes nothing
        self._path = None if out_dir is None else os.path.join(out_dir, "coupling.csv")

    def append(self, **row):
        self.rows.append(row)
        if self._fh is None and self._path is not None:
            self._fh = open(self._path, "w")
            self._fh.write(",".join(COLUMNS) + "\n")
        if self._fh is not None:
            self._fh.write(",".join(_fmt(row.get(c)) for c in COLUMNS) + "\n")
            self._fh.flush()

    def resume(self):
        """Append to the file as it is (a restart, :mod:`wcm_core.output.resume`)."""
        if self._path is not None and os.path.exists(self._path):
            self._fh = open(self._path, "a")

    def close(self):
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(int(v))
    if isinstance(v, float):
        return repr(v)
    return str(v)
