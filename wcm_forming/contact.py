"""Rigid tools, friction laws and the packing of histories for the explicit kernel.

Tools are analytic planes ``(x − p)·n = 0`` with the normal n pointing from the tool
into the stack; a node of the tool's contact region penetrates when (x − p)·n < 0.
A tool moves with a prescribed velocity or displacement history, or is force
controlled: a rigid body of mass M moving along n, M s̈ = F(t) − R_n, that settles
where the stack balances its force (a press in its force-controlled stage).

Normal contact is a penalty per unit area k = ``contact.penalty`` · K/L of the
element under the node: K its current tangent in the material direction closest to
the tool normal, L its length in that direction. The penalty therefore scales with
the softest material that touches and with compaction stiffening, the penetration
stays about 1/penalty of the element's strain under the same pressure, and the
contact springs (with their stiffening, see :func:`wcm_forming.explicit.contact_forces`)
enter the step limit of the surface nodes. Friction laws are pluggable
(:data:`wcm_core.plugins.friction_laws`); the kernel evaluates Coulomb with τ_max
(see :func:`wcm_forming.explicit.contact_forces`).
"""

from __future__ import annotations

import numpy as np

from .friction import Coulomb, Frictionless, make_friction  # noqa: F401  (moved there)


class HistoryTable:
    """Packs scene histories (constants or ``[[t, v], ...]``) into flat kernel arrays.

    Each history gets an id; values are stored as 3-vectors (scalars in component 0).
    """

    def __init__(self):
        self.t, self.v, self.ptr = [], [], [0]

    def add(self, history):
        if isinstance(history, list) and history and isinstance(history[0], list) \
                and len(history[0]) == 2 and isinstance(history[0][0], float):
            rows = history
        else:
            rows = [[0.0, history]]
        for ti, vi in rows:
            v = np.zeros(3)
            vi = np.atleast_1d(np.asarray(vi, dtype=float))
            v[:len(vi)] = vi
            self.t.append(float(ti))
            self.v.append(v)
        self.ptr.append(len(self.t))
        return len(self.ptr) - 2

    def arrays(self):
        if not self.t:
            return (np.zeros(1, dtype=np.int64), np.zeros(0), np.zeros((0, 3)))
        return (np.asarray(self.ptr, dtype=np.int64), np.asarray(self.t),
                np.asarray(self.v).reshape(-1, 3))


def nodal_areas(points, quads, n_nodes):
    """Tributary area per node of the quads (a quarter of each quad's area per corner)."""
    p = points[quads]
    a = 0.5 * np.linalg.norm(np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1]), axis=1)
    out = np.zeros(n_nodes)
    np.add.at(out, quads.ravel(), np.repeat(a / 4.0, 4))
    return out


def face_normal(points, quads):
    """Area-weighted mean outward unit normal of the quads."""
    p = points[quads]
    nrm = 0.5 * np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1]).sum(axis=0)
    return nrm / np.linalg.norm(nrm)
