"""Accelerators on linear fixed-point problems with known solutions."""

import numpy as np
import pytest

from wcm_coupling.accelerators import relaxations


def problem(n=20, seed=1, rho=3.0):
    """x = A x + b with eigenvalues of A in [-rho, 0.3]: plain iteration diverges."""
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    lam = np.linspace(-rho, 0.3, n)
    A = Q @ np.diag(lam) @ Q.T
    b = rng.normal(size=n)
    x_star = np.linalg.solve(np.eye(n) - A, b)
    return (lambda x: A @ x + b), x_star


def iterate(name, params, H, n, steps=60, tol=1e-10):
    acc = relaxations.get(name)(params)
    acc.start_step()
    x = np.zeros(n)
    for k in range(steps):
        xt = H(x)
        if np.linalg.norm(xt - x) < tol * max(np.linalg.norm(xt), 1.0):
            return xt, k + 1
        x = acc.update(x, xt)
        if not np.all(np.isfinite(x)) or np.linalg.norm(x) > 1e12:
            return x, None
    return x, None


def test_constant_relaxation_diverges_on_the_stiff_map():
    H, _ = problem()
    _, its = iterate("constant", {"omega": 1.0}, H, 20)
    assert its is None


@pytest.mark.parametrize("name", ["aitken", "iqn-ils"])
def test_accelerators_converge_where_plain_iteration_diverges(name):
    H, x_star = problem()
    x, its = iterate(name, {}, H, 20, steps=200)
    assert its is not None, name
    assert np.allclose(x, x_star, rtol=1e-8, atol=1e-8)


def test_iqn_ils_is_exact_for_linear_maps_after_n_plus_one_iterations():
    n = 8
    H, x_star = problem(n=n, rho=5.0)
    x, its = iterate("iqn-ils", {"omega": 0.1}, H, n, steps=n + 3)
    assert its is not None and its <= n + 2
    assert np.allclose(x, x_star, rtol=1e-8)


def test_iqn_ils_reuse_speeds_up_the_next_step():
    n = 30
    rng = np.random.default_rng(3)
    H, _ = problem(n=n, rho=2.0)
    acc = relaxations.get("iqn-ils")({"reuse": 4})
    counts = []
    for _ in range(3):
        b_shift = rng.normal(size=n) * 0.1
        acc.start_step()
        x = np.zeros(n)
        its = 0
        while its < 100:
            xt = H(x) + b_shift
            if np.linalg.norm(xt - x) < 1e-9:
                break
            x = acc.update(x, xt)
            its += 1
        counts.append(its)
    assert counts[2] < counts[0]


def test_snapshot_restore_repeats_the_sequence():
    H, _ = problem(n=10)
    acc = relaxations.get("iqn-ils")({})
    acc.start_step()
    x = np.zeros(10)
    for _ in range(3):
        x = acc.update(x, H(x))
    s = acc.snapshot()
    a = acc.update(x, H(x))
    acc.restore(s)
    b = acc.update(x, H(x))
    assert np.array_equal(a, b)
