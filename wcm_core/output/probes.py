"""Probes: registry fields sampled at points or along lines, written to probes/NAME.csv.

Nodal fields are interpolated with the trilinear shape functions of the containing
hexahedron (so a field linear in x, y, z is reproduced exactly); element fields take the
value of the containing element (``qp`` fields: the mean over its points).
"""

from __future__ import annotations

import os

import numpy as np

from .. import hexgeom
from ..errors import SceneError

_XYZ = "xyz"


def component_names(name, shape):
    """Column names of a field's components: ``p``, ``u_x``, ``sigma_xy``, ``q_0`` …"""
    if shape == ():
        return [name]
    if shape == (3,):
        return [f"{name}_{c}" for c in _XYZ]
    if shape == (3, 3):
        return [f"{name}_{a}{b}" for a in _XYZ for b in _XYZ]
    return [f"{name}_{i}" for i in range(int(np.prod(shape)))]


def locate(mesh, points, xyz, candidates=16, tol=1e-8):
    """Element and natural coordinates of each point in ``xyz`` (mesh on ``points``).

    Returns ``(element, xi)``; element is -1 for points outside the mesh.
    """
    xyz = np.atleast_2d(np.asarray(xyz, dtype=float))
    k = min(candidates, mesh.n_elements)
    from scipy.spatial import cKDTree  # lazy: ~0.3 s to import, only probes need it

    tree = cKDTree(points[mesh.cells].mean(axis=1))
    _, cand = tree.query(xyz, k=k)
    cand = cand.reshape(len(xyz), k)
    xe = points[mesh.cells[cand.ravel()]]                       # (P*k, 8, 3)
    xi, ok = hexgeom.inverse_map_batch(xe, np.repeat(xyz, k, axis=0))
    dist = np.where(ok, np.max(np.abs(xi), axis=1), np.inf).reshape(len(xyz), k)
    best = np.argmin(dist, axis=1)
    rows = np.arange(len(xyz))
    inside = dist[rows, best] <= 1.0 + tol
    elem = np.where(inside, cand[rows, best], -1)
    xi = xi.reshape(len(xyz), k, 3)[rows, best]
    return elem, np.clip(xi, -1.0, 1.0)


class Probe:
    """One ``[[output.probes]]`` entry.

    Parameters
    ----------
    spec : dict
        Validated probe table (name, point | line + n, fields, times, frame).
    mesh : Mesh
    index : int
        Position in ``output.probes`` (for error messages).
    """

    def __init__(self, spec, mesh, index=0):
        self.spec = spec
        self.name = spec["name"]
        self.mesh = mesh
        self.key = f"output.probes[{index}]"
        if spec["point"] is not None:
            self.xyz = np.array([spec["point"]], dtype=float)
        else:
            a, b = (np.asarray(p, dtype=float) for p in spec["line"])
            s = np.linspace(0.0, 1.0, spec["n"])[:, None]
            self.xyz = a + s * (b - a)
        self.times = sorted(spec["times"])
        self._done = set()
        self.fields = list(spec["fields"])
        self.rows = []             # samples not yet written (all of them without a folder)
        self._written = 0
        self.path = None           # probes/NAME.csv once started
        self.columns = None
        self.units = {}            # column -> unit of its field (after the first sample)
        if spec["frame"] == "reference":
            self.elem, self.xi = self._locate(mesh.points)

    def _locate(self, points):
        elem, xi = locate(self.mesh, points, self.xyz)
        if np.any(elem < 0):
            i = int(np.flatnonzero(elem < 0)[0])
            raise SceneError([(self.key, f"probe '{self.name}': point "
                                         f"{self.xyz[i].round(6).tolist()} is outside the mesh")])
        return elem, xi

    def check_fields(self, registry):
        problems = []
        for i, f in enumerate(self.fields):
            if not registry.has(f):
                known = ", ".join(s.name for s in registry.specs())
                problems.append((f"{self.key}.fields[{i}]",
                                 f"field '{f}' is not provided by this scene; provided: {known}"))
            elif registry.spec(f).location == "global":
                problems.append((f"{self.key}.fields[{i}]", f"field '{f}' is global, not a field "
                                 "in space; it is in history.csv"))
        return problems

    def due(self, t, tol):
        """True when an output time falls at ``t`` (or every step when no times are given)."""
        if not self.times:
            return True
        hit = [s for s in self.times if abs(s - t) <= tol and s not in self._done]
        self._done.update(hit)
        return bool(hit)

    def next_time(self, t, tol):
        later = [s for s in self.times if s > t + tol]
        return later[0] if later else None

    def sample(self, t, registry, reference_points):
        """Append the samples at time ``t``; return them as an array (n, columns)."""
        coords = registry.get("coordinates")
        current = reference_points if coords is None else coords
        if self.spec["frame"] == "current":
            elem, xi = self._locate(current)
        else:
            elem, xi = self.elem, self.xi
        N = hexgeom.shape_functions(xi)                               # (P, 8)
        nodes = self.mesh.cells[elem]
        xyz = np.einsum("pa,pai->pi", N, current[nodes])
        cols, data = ["t", "x", "y", "z"], [np.full(len(elem), t), *xyz.T]
        self.units = {"t": "s", "x": "mm", "y": "mm", "z": "mm"}
        for f in self.fields:
            spec = registry.spec(f)
            self.units.update({c: spec.units for c in component_names(f, spec.shape)})
            v = registry.read(f)
            if spec.location == "node":
                s = np.einsum("pa,pa...->p...", N, v[nodes])
            else:
                s = v[elem]
                if spec.location == "qp":
                    s = s.mean(axis=1)
            cols += component_names(f, spec.shape)
            data += list(s.reshape(len(elem), -1).T)
        arr = np.column_stack(data)
        self.columns = cols
        self.rows.append(arr)
        return arr

    def write(self, out_dir):
        """Append the samples not yet written to probes/NAME.csv (flushed: readable after
        a failure; the file is started anew by the first write of a run). Written samples
        leave memory (a long run's probes do not grow it); :meth:`arrays` reads them back.
        Values with 17 digits: what is read back is what was sampled."""
        if not self.rows:
            return
        path = os.path.join(out_dir, f"{self.name}.csv")
        with open(path, "a" if self.path else "w") as fh:
            if not self.path:
                fh.write(",".join(self.columns) + "\n")
            np.savetxt(fh, np.vstack(self.rows), delimiter=",", fmt="%.17g")
        self.path = path
        self._written += len(self.rows)
        self.rows = []

    def resume(self, path):
        """Append to ``path`` (a restart; None: the file starts anew)."""
        self.path, self.rows = path, []
        if path is not None:
            with open(path) as fh:
                self.columns = fh.readline().strip().split(",")

    def arrays(self):
        """Dict column -> array over all samples so far (read back from the file)."""
        if self.path is not None:
            from .history import read_csv

            data = read_csv(self.path)
            if self.rows:
                extra = np.vstack(self.rows)
                data = {c: np.concatenate([data[c], extra[:, i]])
                        for i, c in enumerate(self.columns)}
            return data
        if not self.rows:
            return {}
        a = np.vstack(self.rows)
        return {c: a[:, i] for i, c in enumerate(self.columns)}


class ProbeSet:
    """All probes of a scene, writing to ``OUT/probes/``."""

    def __init__(self, specs, mesh, out_dir):
        self.probes = [Probe(s, mesh, i) for i, s in enumerate(specs)]
        names = [p.name for p in self.probes]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise SceneError([("output.probes", f"probe names must be unique; repeated: "
                                                f"{', '.join(sorted(dup))}")])
        self.out_dir = None if out_dir is None else os.path.join(out_dir, "probes")
        self.mesh = mesh

    def check_fields(self, registry):
        problems = [p for pr in self.probes for p in pr.check_fields(registry)]
        if problems:
            raise SceneError(problems)

    def next_time(self, t, tol):
        ts = [s for s in (p.next_time(t, tol) for p in self.probes) if s is not None]
        return min(ts) if ts else None

    def sample(self, t, registry, tol):
        for p in self.probes:
            if p.due(t, tol):
                p.sample(t, registry, self.mesh.points)
                if self.out_dir:
                    os.makedirs(self.out_dir, exist_ok=True)
                    p.write(self.out_dir)
