"""Reproducible runs around numerical libraries that draw unseeded random numbers."""

from __future__ import annotations

import contextlib

import numpy as np


@contextlib.contextmanager
def fixed_seed(seed=0):
    """Run a block with numpy's global random state seeded, then restore the caller's.

    pyamg estimates spectral radii (the weight of the Jacobi prolongation smoother) from a
    random start vector of numpy's global generator. Two identical runs then built
    slightly different hierarchies and their CG answers differed at round-off (1.6e-14
    MPa on the strip's first flow solve), which the IQN-ILS sub-iterations of weakly
    damped explicit runs amplified to 2 % of the pressure by t = 0.2 s.
    """
    # the legacy global generator on purpose: it is the one pyamg draws from
    state = np.random.get_state()  # noqa: NPY002
    np.random.seed(seed)  # noqa: NPY002
    try:
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002
