"""The fill-factor algorithms of the FE/CV method and the flow-front output.

Each node a owns a control volume with pore volume P_a = ∫ N_a (1 - φ) dv and holds a
resin volume R_a; its fill factor is f_a = R_a / P_a. Over a sub-step of length h with
the pressure of the current filled set, the net resin inflow of node a is

    Q_a = -(A p - g)_a + q_a        (Darcy exchange with its neighbours + inlet flow)

and R_a += Q_a h exactly (so the resin balance holds to round-off, whatever the linear
solver's tolerance: a residual only shows as f slightly off 1). Where positive
off-diagonal couplings of A would drain an open control volume, the edge fluxes are
limited conservatively first (:func:`limit_front_outflow`). The sub-step ends when the
next control volume fills (or empties): :func:`fill_step_limit`. The resin volumes
themselves and the balance are kept by :class:`wcm_flow.resin.ResinVolumes`;
:class:`FrontProbe` reports where the fill factor drops below one half along a line.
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
    h_max : float
        Time left in the coupling step (s).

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


def positive_couplings(pattern, data):
    """Off-diagonal entries A_ij > 0 of the Darcy matrix (``pattern``, CSR ``data``), row
    by row: ``(ptr, j, A_ij)`` with the entries of row i at ``ptr[i]:ptr[i+1]``.

    The trilinear matrix has them for anisotropic K on elements not stretched with it
    (e.g. K1/K2 > 2 on square elements: the neighbours across the fibers) and for thin
    elements under a through-thickness gradient: the only edges along which the FE flux
    runs from low to high pressure (see :func:`limit_front_outflow`).
    """
    off = (data > 0.0) & (pattern.rows != pattern.indices)
    ptr = np.searchsorted(np.asarray(pattern.rows)[off], np.arange(pattern.n + 1))
    return ptr, np.asarray(pattern.indices[off], dtype=np.int64), np.asarray(data[off])


def _row_entries(ptr, rows):
    """Positions of the CSR entries of ``rows`` and the row of each (same order)."""
    lo = ptr[rows]
    cnt = ptr[rows + 1] - lo
    start = np.repeat(lo - np.cumsum(cnt) + cnt, cnt)
    return start + np.arange(int(cnt.sum())), np.repeat(rows, cnt)


def limit_front_outflow(inflow, p, couplings, open_, A):
    """Net nodal inflows with no open control volume drained by positive couplings.

    Rows of A sum to zero, so the Darcy part of the net inflow is a sum of edge fluxes,
    -(A p)_i = Σ_j F_ij with F_ij = -A_ij (p_j - p_i) = -F_ji (resin from j into i). An
    open (not yet filled) control volume i is at p_i = 0; along a positive coupling
    A_ij > 0 to a pressurised node j the edge flux F_ij = -A_ij p_j takes resin out of
    it towards the higher pressure, an artefact of the non-M-matrix. Where that makes
    the net inflow of i negative, those F_ij are scaled down (all by the same factor θ_i
    ≤ 1) just enough that it becomes zero, and the partner fluxes F_ji at the filled
    nodes j with them. So that j stays exactly full, the inflow it lost is taken back
    from its outflows into other open control volumes k (F_kj > 0, in proportion, never
    more than k's net inflow): a front-local redistribution; whatever cannot be taken
    back stays as a deficit of j. Every change is made at both ends of an edge, so the
    total inflow is unchanged to round-off (resin is conserved). When no open control
    volume has a negative net inflow nothing changes, so where the FE flux is admissible
    the result is the unlimited one. Edges with A_ij < 0 are left alone: an outflow there means
    p_j < 0 (cavitation), a genuine error reported upstream.

    Parameters
    ----------
    inflow : ndarray (n,)
        Net nodal inflow g - A p + q_in (mm³/s).
    p : ndarray (n,)
        Pressure (0 on open nodes).
    couplings : tuple
        :func:`positive_couplings` of A.
    open_ : ndarray of bool (n,)
        Control volumes that are not filled.
    A : scipy.sparse.csr_matrix
        The Darcy matrix.

    Returns
    -------
    inflow : ndarray (n,)
        Limited net inflow (``inflow`` itself when nothing changes).
    dropped : float
        Sum of the dropped outflows (mm³/s).
    """
    rows = np.flatnonzero(open_ & (inflow < 0.0))
    if rows.size == 0:
        return inflow, 0.0
    ptr, col, val = couplings
    e, i = _row_entries(ptr, rows)
    j = col[e]
    f = -val[e] * (p[j] - p[i])                  # resin from j into the open CV i
    out = f < 0.0
    if not out.any():
        return inflow, 0.0
    i, j, f = i[out], j[out], f[out]
    n = inflow.shape[0]
    lost = -np.bincount(i, f, n)                 # positive-coupling outflow of each i
    theta = np.divide(-inflow, lost, out=np.zeros(n), where=lost > 0.0)
    f = f * np.minimum(theta, 1.0)[i]
    d = -np.bincount(j, f, n)                    # inflow each j loses
    inflow = inflow - np.bincount(i, f, n) + np.bincount(j, f, n)
    # give it back to j from its outflows into other open control volumes
    rows = np.flatnonzero(d > 0.0)
    e, jj = _row_entries(A.indptr, rows)
    k = A.indices[e].astype(np.int64)
    fk = -A.data[e] * (p[jj] - p[k])             # resin from j into k
    ok = open_[k] & (k != jj) & (fk > 0.0)
    jj, k, fk = jj[ok], k[ok], fk[ok]
    o = np.bincount(jj, fk, n)
    red = fk * np.divide(np.minimum(d, o), o, out=np.zeros(n), where=o > 0.0)[jj]
    want = np.bincount(k, red, n)
    cap = np.divide(np.maximum(inflow, 0.0), want, out=np.ones(n), where=want > 0.0)
    red = red * np.minimum(cap, 1.0)[k]
    inflow = inflow - np.bincount(k, red, n) + np.bincount(jj, red, n)
    return inflow, float(-f.sum())


class FrontProbe:
    """Flow-front position along a line of material points (reference geometry).

    The fill factor is interpolated trilinearly at ``n`` samples from ``start`` to
    ``end``; the front is where it first drops below one half (linear between samples),
    reported as the distance from ``start`` (mm). A line that is filled all along reports
    its length; one that is empty at its start reports 0.

    Parameters
    ----------
    spec : dict
        A validated ``[[flow.front_probes]]`` entry (``name``, ``start``, ``end``, ``n``).
    mesh : wcm_core.Mesh
        Samples are located in its reference geometry; samples outside count as empty.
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
        """Distance (mm) from ``start`` to where the nodal fill factor ``fill`` (n,) first
        drops below one half along the line."""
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
