"""Appending a restarted run's outputs to those of the run it continues.

A checkpoint written into a run's folder records how far each output had got
(:func:`output_marks`: the rows of history.csv, the bytes of coupling.csv and of each
probe file, the VTU entries of result.pvd). ``wcm run --restart DIR`` cuts every output
back to those marks (what a run killed after its checkpoint wrote later goes) and
appends from there (:func:`resume_outputs`), so an interrupted and restarted run leaves
the same history.csv, probes, result.pvd and vtk/step_*.vtu as an uninterrupted one
(docs/reliability.md, "Restart").
"""

from __future__ import annotations

import os

from ..errors import OutputError


def _size(path):
    return os.path.getsize(path) if os.path.exists(path) else 0


def output_marks(sim):
    """How far the outputs of ``sim`` (a Simulation with an output folder) have got."""
    files = {"coupling.csv": _size(os.path.join(sim.out_dir, "coupling.csv"))}
    for p in sim.probes.probes:
        rel = os.path.join("probes", f"{p.name}.csv")
        files[rel] = _size(os.path.join(sim.out_dir, rel))
    vtk = None if sim._vtk is None else {"entries": list(sim._vtk.entries),
                                         "last": sim._vtk._last}
    return {"history_rows": sim.history.n_rows, "files": files, "vtk": vtk}


def _truncate(path, n_bytes):
    """Cut ``path`` back to ``n_bytes`` (0: remove it)."""
    if n_bytes == 0:
        if os.path.exists(path):
            os.remove(path)
        return
    if _size(path) < n_bytes:
        raise OutputError(f"'{path}' is shorter than when the checkpoint was written "
                          f"({_size(path)} < {n_bytes} bytes): the folder's outputs are not "
                          f"those of the checkpointed run")
    with open(path, "r+b") as fh:
        fh.truncate(n_bytes)


def resume_outputs(sim, marks):
    """Cut the outputs in ``sim.out_dir`` back to ``marks`` and make the writers append."""
    out = sim.out_dir
    sim.history.resume(marks["history_rows"])
    for p in sim.probes.probes:
        rel = os.path.join("probes", f"{p.name}.csv")
        n = marks["files"].get(rel, 0)
        _truncate(os.path.join(out, rel), n)
        p.resume(os.path.join(out, rel) if n else None)
    n = marks["files"].get("coupling.csv", 0)
    _truncate(os.path.join(out, "coupling.csv"), n)
    log = getattr(sim.scheme, "log", None)
    if n and log is not None and hasattr(log, "resume"):
        log.resume()
    if sim._vtk is not None and marks["vtk"] is not None:
        sim._vtk.resume(marks["vtk"]["entries"], marks["vtk"]["last"])
