"""Mass scaling of the explicit integrator: density factors that reach a target step.

The explicit step is about 2·safety/√(ω²_max); ω² of an element goes with 1/ρ, ω² of a
contact spring with 1/m of its node. ``uniform`` scales every element by one factor,
``selective`` only the elements whose ω² exceeds the target's budget, then the
elements around surface nodes whose springs still do. Mass is only ever added (the
factors are ≥ 1) and is reported by the submodel.
"""

from __future__ import annotations

import numpy as np


def lump_masses(cells, density, volume, n_nodes):
    """Lumped nodal masses: an eighth of each element's mass ρ V0 per corner."""
    return np.bincount(cells.ravel(), np.repeat(density * volume / 8.0, 8), minlength=n_nodes)


def density_factors(kind, target_dt, safety, omega2, omega2_pairs, pair_node, cells, density,
                    volume, m_node):
    """Factors (m,) ≥ 1 on the element densities that bring the stable step to
    ``target_dt``, or None when no element needs more mass.

    Parameters
    ----------
    kind : {"uniform", "selective"}
    target_dt, safety : float
        Target explicit step and the safety factor it is taken with.
    omega2, omega2_pairs : ndarray
        Current ω² of the elements and of the contact springs.
    pair_node : ndarray
        Node of each contact spring.
    cells, density, volume, m_node : ndarray
        Connectivity, current densities, reference volumes, current nodal masses.
    """
    # ω² budget of the target step; with contact, half for elements, half for springs
    budget = (2.0 * safety / target_dt) ** 2
    share = 0.5 * budget if len(pair_node) else budget
    if kind == "uniform":
        fac = np.full(len(cells), max(1.0, omega2.max() / share))
    else:
        fac = np.maximum(1.0, omega2 / share)
    for _ in range(5):
        if not len(pair_node):
            break
        m_new = lump_masses(cells, density * fac, volume, len(m_node))
        om2c = omega2_pairs * m_node[pair_node] / m_new[pair_node]
        ratio = om2c.max() / share
        if ratio <= 1.0 + 1e-12:
            break
        if kind == "uniform":
            fac *= ratio
        else:   # the elements around the offending surface nodes
            bad = np.unique(pair_node[om2c > share])
            around = np.isin(cells, bad).any(axis=1)
            fac[around] *= np.maximum(1.0, om2c.max() / share)
    if np.all(fac <= 1.0 + 1e-12):
        return None
    return fac
