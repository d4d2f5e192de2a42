"""One benchmark case in a fresh Python process (its own peak memory and numba state):
the scaling benchmarks call their own script with ``--child ARGS`` and read back the
last JSON line it prints."""

import json
import os
import subprocess
import sys


def run_child(script, args):
    """Run ``script --child ARGS`` in a fresh process; its result dict with the load
    average at the start added (``"load"``), or None when it failed (its stderr tail is
    printed)."""
    cmd = [sys.executable, os.path.abspath(script), "--child", *map(str, args)]
    load = os.getloadavg()[0]
    out = subprocess.run(cmd, capture_output=True, text=True)
    for line in out.stdout.splitlines()[::-1]:
        if line.startswith("{"):
            r = json.loads(line)
            r["load"] = load
            return r
    sys.stderr.write(out.stderr[-2000:])
    return None
