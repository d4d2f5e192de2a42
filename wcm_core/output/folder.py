"""The output folder of a run: what wcm owns in it, refusing or clearing an older run.

A run's folder holds ``summary.json``, ``history.csv``, ``coupling.csv``, ``result.pvd``,
``vtk/step_*.vtu``, ``tool_*.pvd`` with ``tools/*.vtu`` (the tools' surfaces),
``probes/*.csv`` and ``*.png``, ``*.png`` plots and ``checkpoint.pkl``
(and their ``*.tmp`` while being replaced). A new run into a folder that holds any of
them would leave a mix of two runs (an older ``summary.json`` beside a shorter history,
stale VTU files), so :func:`prepare_output_dir` refuses, or with ``overwrite`` removes
exactly those files first; anything else in the folder (a scene file, a ``study/``
folder) is left alone.
"""

from __future__ import annotations

import glob
import os

from ..errors import OutputError

#: files of a run at the top of its folder
OWNED_FILES = ("summary.json", "history.csv", "coupling.csv", "result.pvd", "checkpoint.pkl")
#: patterns of the other files a run writes (relative to its folder)
OWNED_PATTERNS = ("*.png", "vtk/step_*.vtu", "probes/*.csv", "probes/*.png", "*.tmp",
                  "vtk/*.tmp", "probes/*.tmp", "tool_*.pvd", "tools/*.vtu")
OVERWRITE_HINT = ("choose another output folder, or replace that run with --overwrite "
                  "(wcm run) / overwrite=True (Simulation)")


def owned_entries(out_dir):
    """The files of a wcm run in ``out_dir`` (sorted paths; empty if none or no folder)."""
    if not os.path.isdir(out_dir):
        return []
    found = {os.path.join(out_dir, f) for f in OWNED_FILES
             if os.path.isfile(os.path.join(out_dir, f))}
    for pat in OWNED_PATTERNS:
        found.update(p for p in glob.glob(os.path.join(glob.escape(out_dir), pat))
                     if os.path.isfile(p))
    return sorted(found)


def prepare_output_dir(out_dir, overwrite=False):
    """Make ``out_dir`` ready for a new run; return it.

    Parameters
    ----------
    out_dir : str
    overwrite : bool
        Remove the files of an older run (:func:`owned_entries`) instead of refusing.

    Raises
    ------
    OutputError
        The folder holds another run (and not ``overwrite``), cannot be created, is a
        file, or is not writable; the message names the folder and ``--overwrite``.
    """
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise OutputError(f"output folder '{out_dir}' is a file, not a folder")
    owned = owned_entries(out_dir)
    if owned and not overwrite:
        names = [os.path.relpath(p, out_dir) for p in owned]
        shown = ", ".join(names[:4]) + (f" and {len(names) - 4} more" if len(names) > 4 else "")
        raise OutputError(f"output folder '{out_dir}' holds another run ({shown}); "
                          f"{OVERWRITE_HINT}")
    try:
        for p in owned:
            os.remove(p)
        for sub in ("vtk", "probes", "tools"):
            d = os.path.join(out_dir, sub)
            if os.path.isdir(d) and not os.listdir(d):
                os.rmdir(d)
        os.makedirs(out_dir, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"output folder '{out_dir}' cannot be created or cleared: "
                          f"{exc.strerror or exc}") from None
    if not os.access(out_dir, os.W_OK | os.X_OK):
        raise OutputError(f"output folder '{out_dir}' is not writable")
    return out_dir
