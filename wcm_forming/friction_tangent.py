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


@njit(cache=True)
def slip_limit(law, j, w, p, speed):
    """Blended slip limit of row j of a friction table ``law`` (rows, 2, 4)
    (:func:`wcm_forming.friction.kernel_table`): lim = Σ_s w_s min(max(μ_s p, c_s |v_T|),
    τ_s) with w_dry = 1 − w, w_wet = w, p the contact pressure (≥ 0 counted), ``speed``
    the slip rate |v_T|."""
    lim = 0.0
    for s in range(2):
        ws = (1.0 - w) if s == 0 else w
        if ws == 0.0:
            continue
        mu, tau, cv = law[j, s, 0], law[j, s, 1], law[j, s, 3]
        lim += ws * min(max(mu * max(p, 0.0), cv * speed), tau)
    return lim


@njit(cache=True)
def stick_stiffness(law, j, w, k):
    """k_t = ((1 − w) ratio_dry + w ratio_wet) k of row j of a friction table."""
    return ((1.0 - w) * law[j, 0, 2] + w * law[j, 1, 2]) * k


@njit(cache=True)
def limit_gradient(law, j, w, p, speed, k, nv, ds, slip, h):
    """∂lim/∂x of :func:`slip_limit` for a slipping pair whose pressure is p = λ − k g
    (∂p/∂x = −k n) and slip rate |P Δs|/h: Σ_s w_s (−μ_s k n on the Coulomb branch,
    c_s/h PΔs/|PΔs| on the film branch, 0 at τ_max). ``ds`` is the tangential Δs and
    ``slip`` its length. The tangent adds −A e ⊗ ∂lim/∂x to kc = −∂f/∂x."""
    dlim = np.zeros(3)
    if p <= 0.0:
        return dlim
    for s in range(2):
        ws = (1.0 - w) if s == 0 else w
        if ws == 0.0:
            continue
        mu, tau, cv = law[j, s, 0], law[j, s, 1], law[j, s, 3]
        coul, film = mu * p, cv * speed
        if max(coul, film) >= tau:
            continue
        if coul >= film:
            for c in range(3):
                dlim[c] -= ws * mu * k * nv[c]
        elif slip > 0.0 and h > 0:
            for c in range(3):
                dlim[c] += ws * cv / h * ds[c] / slip
    return dlim
