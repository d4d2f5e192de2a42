"""AMG-CG on strong through-thickness permeability in thin elements (the benchmark's hard case).

K3/K1 = 1e3 on elements of aspect ratio 10 (in-plane 1 mm, 0.1 mm thick): the effective
anisotropy of the matrix is ~1e5. The symmetric strength of connection does not converge
there; ``strength = "auto"`` (default) detects it on the first solve and switches to
evolution strength. The system is so ill-conditioned that even the sparse direct solution
has a relative residual of ~1e-7 (round-off of x in double precision, see
``wcm_flow.krylov.roundoff_floor``): CG stops at rtol or at that floor, whichever is larger.
"""

import numpy as np
import pytest

from wcm_core import stack_mesh
from wcm_flow import krylov
from wcm_flow.assembly import DarcyPattern
from wcm_flow.schema import SCHEMA
from wcm_flow.solver import apply_dirichlet, make_solver

MU = 1e-7


def system(k=(1e-6, 1e-6, 1e-3), n=(60, 12), nz=4, aspect=10.0):
    m = stack_mesh((float(n[0]), float(n[1])), n, [nz / aspect], angles=0.0,
                   elements_through=nz)
    kmu = np.einsum("mji,mj,mjk->mik", m.frames, np.tile(k, (m.n_elements, 1)), m.frames) / MU
    pat = DarcyPattern(m.cells, m.n_nodes)
    a = pat.assemble(m.points, kmu, np.full(m.n_elements, 0.5))
    fixed = np.zeros(m.n_nodes, dtype=bool)
    fixed[m.region_nodes("right")] = True
    # compaction source, non-uniform along the stack
    src = -1e-3 * a.volume * (1.0 + 0.5 * np.sin(np.pi * m.points[:, 0] / n[0]))
    data, rhs = apply_dirichlet(pat, a.data, src, fixed, np.zeros(m.n_nodes))
    return m, pat.matrix(data), rhs


def solver(**kw):
    return make_solver(SCHEMA.fields["solver"].check({"kind": "amg", "rtol": 1e-8, **kw},
                                                     "solver", None))


def test_strong_k3_on_thin_elements():
    m, A, b = system()
    assert 2000 < m.n_nodes < 6000
    x_dir = make_solver(SCHEMA.fields["solver"].check({"kind": "direct"}, "solver",
                                                      None)).solve(A, b)
    floor = krylov.roundoff_floor(A, x_dir) / np.linalg.norm(b)
    # rtol 1e-8 is below what any double-precision x can reach here (direct: ~0.4 floor)
    assert floor > 1e-8
    for strength in ("evolution", "auto"):
        amg = solver(strength=strength)
        x = amg.solve(A, b)
        assert amg.stats["strength"] == "evolution"    # auto: switched from symmetric
        assert 0 < amg.stats["iterations"] <= 30
        # auto: the symmetric probe (30 iterations) was thrown away, its iterate kept
        assert amg.stats["discarded_iterations"] == (30 if strength == "auto" else 0)
        first = amg.stats["iterations"]
        assert amg.stats["residual"] <= max(1e-8, 1.5 * floor)
        # measured 3.2e-9 (evolution), 3.0e-9 (auto) of max |p|
        np.testing.assert_allclose(x, x_dir, rtol=0, atol=1.5e-8 * abs(x_dir).max())
        # reuse on the next (slightly different) matrix, warm start: no symmetric probe again
        x2 = amg.solve(A * 1.01, b, x0=x)
        assert amg.stats["strength"] == "evolution" and amg.stats["iterations"] <= 30
        assert amg.stats["rebuilds"] == (2 if strength == "auto" else 1)
        # the reference count of the rebuild rule is set by this solve, not by the one that
        # only finished the probe's iterate (a few iterations: every later solve would rebuild)
        ref = amg.stats["iterations"] if strength == "auto" else first
        assert amg.base_iterations == max(ref, 1)
        # measured 5.2e-9 / 5.5e-9
        np.testing.assert_allclose(x2, x_dir / 1.01, rtol=0, atol=1.5e-8 * abs(x_dir).max())


@pytest.mark.parametrize("k, strength", [((1e-3, 1e-4, 1e-6), "symmetric"),
                                         ((1e-5, 1e-5, 1e-5), "evolution")])
def test_auto_strength_on_aspect_ten(k, strength):
    """K1/K3 = 1e3 on aspect-10 elements: symmetric strength suffices (13 iterations);
    isotropic K there is already anisotropic 1e2 and symmetric needs 34: auto switches."""
    _, A, b = system(k)
    amg = solver()
    x = amg.solve(A, b)
    assert amg.stats["strength"] == strength
    assert 0 < amg.stats["iterations"] <= 30 and amg.stats["residual"] <= 1e-8
    x_dir = make_solver(SCHEMA.fields["solver"].check({"kind": "direct"}, "solver",
                                                      None)).solve(A, b)
    # measured 6.4e-11 (symmetric), 1.4e-12 (evolution) of max |p|
    np.testing.assert_allclose(x, x_dir, rtol=0, atol=2e-10 * abs(x_dir).max())
