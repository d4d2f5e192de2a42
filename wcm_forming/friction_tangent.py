"""The tangential block of a penalty friction pair, shared by the tool contact and the
ply interfaces of the implicit integrator (return mapping onto the friction limit and its
consistent tangent)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def add_friction_tangent(kc, j, A, kt, nv, t, tm, lim):
    """Return-map the trial traction t of pair j and add its tangent to ``kc[j]``.

    Stick (|t| ≤ lim): A k_t (I − n nᵀ). Slip: t ← lim t/|t| and
    A k_t (lim/|t|) (I − n nᵀ − e eᵀ) with e = t/|t|; the derivative of the limit itself
    (μ p(x), or a film law's speed) is the caller's, through e.

    Returns
    -------
    slipping : bool
    e : ndarray (3,)
        Slip direction (zeros in stick).
    """
    e = np.zeros(3)
    if tm <= lim:
        for a in range(3):
            for b in range(3):
                kc[j, a, b] += A * kt * ((1.0 if a == b else 0.0) - nv[a] * nv[b])
        return False, e
    sc = lim / tm
    for c in range(3):
        e[c] = t[c] / tm
    for a in range(3):
        for b in range(3):
            kc[j, a, b] += A * kt * sc * ((1.0 if a == b else 0.0) - nv[a] * nv[b]
                                          - e[a] * e[b])
    for c in range(3):
        t[c] *= sc
    return True, e
