"""Time histories of the scene (loads, prescribed motions, tool motions) for the kernels.

A scene history is a constant or a table ``[[t, v], ...]`` (scalar or 3-vector), linear
between the breakpoints and held constant outside. :class:`HistoryTable` packs all of
a scene's histories into one :class:`wcm_forming.state.Histories` (flat arrays, one id
per history); the numba functions here evaluate a history id at a time: its value,
its rate, its integral from t = 0, and a prescribed motion (displacement and velocity)
given as a displacement or a velocity history; :func:`prescribed_values` and
:func:`boundary_forces` evaluate the boundary conditions at a time.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .state import Histories


@njit(cache=True)
def history_value(h, ptr, ht, hv, t):
    """Piecewise-linear value (3,) of history h at t, held constant outside."""
    i0, i1 = ptr[h], ptr[h + 1]
    if t <= ht[i0] or i1 - i0 == 1:
        return hv[i0, 0], hv[i0, 1], hv[i0, 2]
    if t >= ht[i1 - 1]:
        return hv[i1 - 1, 0], hv[i1 - 1, 1], hv[i1 - 1, 2]
    j = i0
    while ht[j + 1] < t:
        j += 1
    s = (t - ht[j]) / (ht[j + 1] - ht[j])
    return (hv[j, 0] + s * (hv[j + 1, 0] - hv[j, 0]), hv[j, 1] + s * (hv[j + 1, 1] - hv[j, 1]),
            hv[j, 2] + s * (hv[j + 1, 2] - hv[j, 2]))


@njit(cache=True)
def history_integral(h, ptr, ht, hv, t):
    """∫_0^t of history h (exact for piecewise-linear values held constant outside)."""
    i0, i1 = ptr[h], ptr[h + 1]
    r0 = r1 = r2 = 0.0
    # integrate from 0 to t over the breakpoints
    ta = 0.0
    while ta < t:
        # next breakpoint after ta
        tb = t
        for j in range(i0, i1):
            if ht[j] > ta + 1e-300 and ht[j] < tb:
                tb = ht[j]
        va = history_value(h, ptr, ht, hv, ta)
        vb = history_value(h, ptr, ht, hv, tb)
        d = tb - ta
        r0 += 0.5 * d * (va[0] + vb[0])
        r1 += 0.5 * d * (va[1] + vb[1])
        r2 += 0.5 * d * (va[2] + vb[2])
        ta = tb
    return r0, r1, r2


@njit(cache=True)
def history_rate(h, ptr, ht, hv, t):
    """Slope (3,) of the piecewise-linear history at t (0 outside the table)."""
    i0, i1 = ptr[h], ptr[h + 1]
    if i1 - i0 == 1 or t < ht[i0] or t >= ht[i1 - 1]:
        return 0.0, 0.0, 0.0
    j = i0
    while ht[j + 1] <= t:
        j += 1
    d = ht[j + 1] - ht[j]
    return ((hv[j + 1, 0] - hv[j, 0]) / d, (hv[j + 1, 1] - hv[j, 1]) / d,
            (hv[j + 1, 2] - hv[j, 2]) / d)


@njit(cache=True)
def motion(h, kind, ptr, ht, hv, t):
    """Displacement and velocity of a prescribed motion (kind 0: displacement history,
    kind 1: velocity history integrated from t = 0)."""
    if kind == 0:
        d = history_value(h, ptr, ht, hv, t)
        v = history_rate(h, ptr, ht, hv, t)
    else:
        d = history_integral(h, ptr, ht, hv, t)
        v = history_value(h, ptr, ht, hv, t)
    return d, v


class HistoryTable:
    """Packs scene histories (constants or ``[[t, v], ...]``) into flat kernel arrays.

    Each history gets an id (:meth:`add`); values are stored as 3-vectors (scalars in
    component 0).
    """

    def __init__(self):
        self.t, self.v, self.ptr = [], [], [0]

    def add(self, history):
        """Add a validated scene history; returns its id."""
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
        """The packed :class:`~wcm_forming.state.Histories`."""
        if not self.t:
            return Histories(np.zeros(1, dtype=np.int64), np.zeros(0), np.zeros((0, 3)))
        return Histories(np.asarray(self.ptr, dtype=np.int64), np.asarray(self.t),
                         np.asarray(self.v).reshape(-1, 3))


def prescribed_values(bc, hist, X, t, dofs):
    """Positions at t of the prescribed components of :class:`~wcm_forming.state.Boundary`
    ``bc`` (reference positions X plus their motion), as values of the flat dofs
    ``dofs`` (3·node + component, sorted, unique)."""
    val = X[bc.presc_node, bc.presc_comp]     # a copy (fancy indexing)
    for j in np.flatnonzero(np.asarray(bc.presc_history) >= 0):    # the moving ones
        i = bc.presc_comp[j]
        val[j] += motion(bc.presc_history[j], bc.presc_kind[j], *hist, t)[0][i]
    out = np.empty(3 * len(X))
    out[3 * bc.presc_node + bc.presc_comp] = val
    return out[dofs]


def boundary_forces(bc, hist, n_nodes, t):
    """Nodal boundary forces (n, 3) at t of :class:`~wcm_forming.state.Boundary` ``bc``."""
    f = np.zeros((n_nodes, 3))
    for j in range(len(bc.load_node)):
        f[bc.load_node[j]] += bc.load_share[j] * np.asarray(
            history_value(bc.load_history[j], *hist, t))
    return f
