"""ParaView output: one VTU per output step on the deformed mesh and a .pvd collection."""

from __future__ import annotations

import os

import numpy as np

from ..meshfile import write_pvd, write_vtu


class VtkWriter:
    """Write ``vtk/step_NNNNN.vtu`` and ``result.pvd`` (open the .pvd in ParaView).

    Nodal fields become point data, element fields cell data (``qp`` fields: the mean
    over the element's points). The mesh is drawn on the registry field ``coordinates``
    when a submodel publishes it, otherwise on the reference geometry.
    """

    def __init__(self, out_dir, mesh, interval=0.0):
        self.dir = os.path.join(out_dir, "vtk")
        self.pvd = os.path.join(out_dir, "result.pvd")
        self.mesh = mesh
        self.interval = interval
        self.entries = []
        self._last = None
        os.makedirs(self.dir, exist_ok=True)

    def resume(self, entries, last):
        """Continue after ``entries`` (a restart): later VTU files of the folder go."""
        import glob

        self.entries, self._last = [tuple(e) for e in entries], last
        keep = {os.path.join(os.path.dirname(self.pvd), f) for _, f in self.entries}
        for f in glob.glob(os.path.join(glob.escape(self.dir), "step_*.vtu")):
            if f not in keep:
                os.remove(f)
        write_pvd(self.pvd, self.entries)

    def due(self, t, final=False, tol=1e-12):
        return (self._last is None or final or self.interval == 0.0
                or t >= self._last + self.interval - tol)

    def write(self, t, registry):
        pd, cd = {}, {"ply": self.mesh.ply, "fiber_angle_frame": self.mesh.frames[:, 0, :]}
        for spec in registry.specs():
            v = registry.get(spec.name)
            if v is None or spec.name == "coordinates":
                continue
            if spec.location == "node":
                pd[spec.name] = v.reshape(len(v), -1)
            elif spec.location == "element":
                cd[spec.name] = v.reshape(len(v), -1)
            elif spec.location == "qp":
                cd[spec.name] = v.mean(axis=1).reshape(len(v), -1)
        points = registry.get("coordinates")
        name = f"step_{len(self.entries):05d}.vtu"
        write_vtu(os.path.join(self.dir, name), self.mesh, points=points,
                  point_data={k: np.asarray(v) for k, v in pd.items()},
                  cell_data={k: np.asarray(v) for k, v in cd.items()})
        self.entries.append((t, f"vtk/{name}"))
        self._last = t
        write_pvd(self.pvd, self.entries)
