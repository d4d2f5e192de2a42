"""summary.json: written atomically from the first step on, and as the run goes.

While a run is going its summary says ``"status": "running"`` with the last completed
step (``coupling_steps``, ``t``) and the wall-clock time it was written (``updated``);
the end of the run rewrites it with ``completed``, ``failed``, ``interrupted`` or
``stopped``. A run killed outright (SIGKILL, power loss) leaves ``running``: a reader
tells it from a finished run by the status. :class:`SummaryWriter` limits the rewrites to
a small share of the run time.
"""

import json
import math
import os
import time

import numpy as np


def _clean(obj):
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else str(f)  # JSON has no NaN/inf
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_json(path, data):
    """Write ``data`` as JSON through a temporary file, so a reader never sees half a file."""
    tmp = f"{path}.tmp"
    with open(tmp, "w") as fh:
        json.dump(_clean(data), fh, indent=2)
        fh.write("\n")
    os.replace(tmp, path)


class SummaryWriter:
    """Rewrite ``summary.json`` during a run, at most every ``interval`` seconds of wall
    time and never more often than ``share`` of the run time allows (a write costs about
    a millisecond; a run of fast steps would otherwise spend its time on summaries).

    Parameters
    ----------
    path : str or None
        None: write nothing.
    make : callable
        Returns the summary dict.
    interval : float
        Seconds between two rewrites while running.
    share : float
        Largest fraction of the wall time spent writing.
    """

    def __init__(self, path, make, interval=1.0, share=0.02):
        self.path, self.make = path, make
        self.interval, self.share = interval, share
        self._last = None
        self._cost = 0.0

    def write(self, force=False):
        """Rewrite now when due (``force``: always); return whether it was written."""
        if self.path is None:
            return False
        now = time.perf_counter()
        if not force and self._last is not None and \
                now - self._last < max(self.interval, self._cost / self.share):
            return False
        data = self.make()
        data["updated"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        write_json(self.path, data)
        self._last = time.perf_counter()
        self._cost = self._last - now
        return True
