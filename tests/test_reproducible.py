# ruff: noqa: NPY002  (the legacy global generator is what pyamg draws from)
"""Identical runs give identical results: pyamg's unseeded random spectral-radius estimate
used to make two AMG hierarchies (and CG answers) differ at round-off."""

import numpy as np
import scipy.sparse as sp

from wcm_core.reproducible import fixed_seed
from wcm_core.schema import validate
from wcm_flow import solver as flow_solver


def laplacian(n):
    """3D 7-point Laplacian with a Dirichlet-like shift (SPD), n³ unknowns."""
    d = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(n, n))
    eye = sp.identity(n)
    return (sp.kron(sp.kron(d, eye), eye) + sp.kron(sp.kron(eye, d), eye)
            + sp.kron(sp.kron(eye, eye), d)).tocsr() + 1e-3 * sp.identity(n**3)


def test_amg_flow_solves_are_bit_identical():
    A = laplacian(14)                         # 2744 unknowns: a multilevel hierarchy
    b = np.random.default_rng(3).standard_normal(A.shape[0])
    params = validate(flow_solver.SCHEMA, {"kind": "amg"})
    x = [flow_solver.make_solver(params).solve(A, b) for _ in range(2)]
    assert np.array_equal(x[0], x[1])
    assert np.linalg.norm(A @ x[0] - b) < 1e-6 * np.linalg.norm(b)


def test_fixed_seed_leaves_the_callers_random_stream_alone():
    np.random.seed(7)
    expected = np.random.rand(3)
    np.random.seed(7)
    with fixed_seed():
        inside = np.random.rand(3)
    after = np.random.rand(3)
    np.random.seed(0)
    assert np.array_equal(inside, np.random.rand(3))     # seeded inside
    assert np.array_equal(after, expected)               # the caller's stream continues
