"""Where resin enters and leaves: vent and inlet regions and their boundary data.

Vents are at p = 0. A pressure inlet holds its nodes at the prescribed p_in(t); a
flow-rate inlet adds Q(t) spread over the region's boundary faces by area (an interior
node or element set: over its nodes by nodal volume). A node that is both vent and
pressure inlet is an inlet.
"""

from __future__ import annotations

import numpy as np

from wcm_core.schema import evaluate_history


def face_weights(points, quads):
    """Nodal weights ∫ N_a ds over boundary quads (2×2 Gauss).

    Parameters
    ----------
    points : ndarray (n, 3)
        Node coordinates.
    quads : ndarray (k, 4)
        Boundary faces, nodes counter-clockwise.

    Returns
    -------
    ids : ndarray (4k,)
        Node of every weight (repeated nodes: sum them, e.g. with ``np.add.at``).
    weights : ndarray (4k,)
        ∫ N_a ds of that node over that face (mm²).
    """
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


class Inlet:
    """One ``[[flow.inlets]]`` entry on the mesh.

    Attributes
    ----------
    spec : dict
        The validated table (``region``, ``pressure`` or ``flow_rate``).
    nodes : ndarray of int
        Nodes of the region.
    faces : ndarray (k, 4)
        Its boundary faces (none for an interior set).
    """

    def __init__(self, spec, mesh):
        self.spec = spec
        self.nodes = mesh.region_nodes(spec["region"])
        self.faces = mesh.region_faces(spec["region"])

    @property
    def is_pressure(self):
        """True for a pressure inlet, False for a flow-rate inlet."""
        return self.spec["pressure"] is not None


class Boundary:
    """Vents and inlets of the ``[flow]`` section on a mesh.

    Parameters
    ----------
    params : dict
        The validated ``[flow]`` table.
    mesh : wcm_core.Mesh

    Attributes
    ----------
    inlets : list of Inlet
        In scene order (``inlet{i}_pressure`` in history.csv counts them).
    pressure_nodes : ndarray of bool (n,)
        Nodes of the pressure inlets (filled from t = 0+, p = p_in).
    vent : ndarray of bool (n,)
        Vent nodes that are no pressure inlet (p = 0 once filled).
    """

    def __init__(self, params, mesh):
        self.n = mesh.n_nodes
        self.inlets = [Inlet(spec, mesh) for spec in params["inlets"]]
        self.pressure_nodes = np.zeros(self.n, dtype=bool)
        for inl in self.inlets:
            if inl.is_pressure:
                self.pressure_nodes[inl.nodes] = True
        self.vent = np.zeros(self.n, dtype=bool)
        for name in params["vents"]:
            self.vent[mesh.region_nodes(name)] = True
        self.vent &= ~self.pressure_nodes

    def pressure(self, t):
        """Nodal inlet pressure p_in(t) (MPa): the prescribed value on pressure-inlet
        nodes, 0 elsewhere."""
        v = np.zeros(self.n)
        for inl in self.inlets:
            if inl.is_pressure:
                v[inl.nodes] = evaluate_history(inl.spec["pressure"], t)
        return v

    def distribution(self, x, volume):
        """Per inlet: nodal weights summing to one that spread its flow rate.

        Parameters
        ----------
        x : ndarray (n, 3)
            Current coordinates (the face areas).
        volume : ndarray (n,)
            Nodal volumes ∫ N_a dv (interior sets).

        Returns
        -------
        list of ndarray (n,)
            One per inlet; zeros for pressure inlets.
        """
        out = []
        for inl in self.inlets:
            w = np.zeros(self.n)
            if not inl.is_pressure:
                if len(inl.faces):
                    ids, fw = face_weights(x, inl.faces)
                    np.add.at(w, ids, fw)
                else:
                    w[inl.nodes] = volume[inl.nodes]
                w /= w.sum()
            out.append(w)
        return out

    def flow(self, weights, t):
        """Nodal inflow (mm³/s) of the flow-rate inlets at time ``t``, spread by
        ``weights`` (:meth:`distribution`)."""
        q = np.zeros(self.n)
        for inl, w in zip(self.inlets, weights):
            if not inl.is_pressure:
                q += evaluate_history(inl.spec["flow_rate"], t) * w
        return q
