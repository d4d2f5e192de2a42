"""Fill factor on nodal control volumes (FE/CV) and flow-front output.

Each node a owns a control volume with pore volume P_a = ∫ N_a (1 - φ) dv and holds a
resin volume R_a; its fill factor is f_a = R_a / P_a. Over a sub-step of length h with
the pressure of the current filled set, the net resin inflow of node a is

    Q_a = -(A p - g)_a + q_a        (Darcy exchange with its neighbours + inlet flow)

and R_a += Q_a h exactly (so the resin balance holds to round-off, whatever the linear
solver's tolerance: a residual only shows as f slightly off 1). The sub-step ends when
the next control volume fills (or empties): :func:`fill_step_limit`.
"""

from __future__ import annotations

import numpy as np

from wcm_core import hexgeom
from wcm_core.output.probes import locate


def fill_step_limit(resin, pore, pore_rate, inflow, active, h_max):
    """Longest sub-step ≤ ``h_max`` after which no active control volume over- or underfills.

    Parameters
    ----------
    resin, pore : ndarray (n,)
        Resin volume R and pore volume P of each control volume at the sub-step start.
    pore_rate : ndarray (n,)
        dP/dt during the step (compaction), mm³/s.
    inflow : ndarray (n,)
        Net resin inflow Q (mm³/s).
    active : ndarray of bool (n,)
        Control volumes whose fill is free to change (not yet filled, no vent, no
        pressure inlet).

    Returns
    -------
    float
    """
    h = h_max
    gap = pore[active] - resin[active]            # room left
    grow = inflow[active] - pore_rate[active]     # d(P - R)/dt = -grow
    up = grow > 0
    if np.any(up):
        h = min(h, float(np.min(gap[up] / grow[up])))
    # draining: R must stay >= 0 (an empty CV that would be drained is an error upstream)
    down = (inflow[active] < 0) & (resin[active] > 1e-12 * pore[active])
    if np.any(down):
        h = min(h, float(np.min(resin[active][down] / -inflow[active][down])))
    return max(h, 0.0)


def face_weights(points, quads):
    """Nodal weights ∫ N_a ds over boundary quads (2×2 Gauss), as (node ids, weights)."""
    g = np.array([-1.0, 1.0]) / np.sqrt(3.0)
    xi = np.array([[a, b] for a in g for b in g])              # (4, 2)
    n = 0.25 * np.array([(1 - xi[:, 0]) * (1 - xi[:, 1]), (1 + xi[:, 0]) * (1 - xi[:, 1]),
                         (1 + xi[:, 0]) * (1 + xi[:, 1]), (1 - xi[:, 0]) * (1 + xi[:, 1])]).T
    d0 = 0.25 * np.array([-(1 - xi[:, 1]), (1 - xi[:, 1]), (1 + xi[:, 1]), -(1 + xi[:, 1])]).T
    d1 = 0.25 * np.array([-(1 - xi[:, 0]), -(1 + xi[:, 0]), (1 + xi[:, 0]), (1 - xi[:, 0])]).T
    xq = points[quads]                                         # (k, 4, 3)
    t0 = np.einsum("qa,kai->kqi", d0, xq)
    t1 = np.einsum("qa,kai->kqi", d1, xq)
    da = np.linalg.norm(np.cross(t0, t1), axis=-1)             # (k, 4) area Jacobian
    w = np.einsum("kq,qa->ka", da, n)
    return quads.ravel(), w.ravel()


class FrontProbe:
    """Flow-front position along a line of material points (reference geometry).

    The fill factor is interpolated trilinearly at ``n`` samples from ``start`` to
    ``end``; the front is where it first drops below one half (linear between samples),
    reported as the distance from ``start`` (mm). A line that is filled all along reports
    its length; one that is empty at its start reports 0.
    """

    def __init__(self, spec, mesh):
        self.name = spec["name"]
        a, b = (np.asarray(p, dtype=float) for p in (spec["start"], spec["end"]))
        s = np.linspace(0.0, 1.0, spec["n"])
        self.distance = s * np.linalg.norm(b - a)
        xyz = a + s[:, None] * (b - a)
        self.element, xi = locate(mesh, mesh.points, xyz)
        self.nodes = mesh.cells[np.maximum(self.element, 0)]
        self.shape = hexgeom.shape_functions(xi)
        self.inside = self.element >= 0

    def position(self, fill):
        f = np.einsum("pa,pa->p", self.shape, fill[self.nodes])
        f = np.where(self.inside, f, 0.0)
        below = np.flatnonzero(f < 0.5)
        if below.size == 0:
            return float(self.distance[-1])
        k = int(below[0])
        if k == 0:
            return 0.0
        f0, f1 = f[k - 1], f[k]
        d0, d1 = self.distance[k - 1], self.distance[k]
        return float(d0 + (f0 - 0.5) / (f0 - f1) * (d1 - d0))
