"""The linear solve of the implicit forming Newton correction: which solver, and when.

Choices (``forming.implicit.solver``):

- ``"superlu"`` (alias ``"direct"``): scipy's SuperLU with COLAMD column ordering
  (:func:`wcm_core.linalg.shifted_direct_solve`); MMD on AᵀA+A was measured with more fill
  on the stack tangents (docs/performance.md, "Large scenes: implicit forming");
- ``"pardiso"``: MKL PARDISO through the optional extra ``pypardiso``
  (``pip install wcm[pardiso]``), nested-dissection ordering, MKL's threads
  (``MKL_NUM_THREADS``; one was 3x faster on the loaded 2-core machine);
- ``"amg"``: CG (GMRES when Coulomb slip makes the tangent non-symmetric) preconditioned
  by a pyamg smoothed-aggregation hierarchy with the rigid modes of each connected body
  as near-null space, reused across Newton iterations and load steps
  (:class:`wcm_core.linalg.ReusedAMG`: rebuilt when a solve needs more than
  ``amg.rebuild_factor`` times the iterations after the last rebuild);
- ``"auto"``: direct up to ``direct_max_dofs`` unknowns (PARDISO when installed, else
  SuperLU), AMG above; the default crossover is the measured one of the direct solver
  in use (:data:`CROSSOVER`).

>>> import numpy as np, scipy.sparse as sp
>>> K = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(40, 40), format="csr")
>>> s = FormingSolver({"solver": "superlu", "direct_max_dofs": None, "krylov_rtol": 1e-10,
...                    "amg": AMG_DEFAULTS})
>>> bool(np.allclose(K @ s.solve(K, np.ones(40)), 1.0))
True
"""

from __future__ import annotations

import numpy as np
from scipy.sparse.csgraph import connected_components

from wcm_core.errors import SceneError
from wcm_core.linalg import ReusedAMG, rigid_modes, shifted_direct_solve

#: "auto": largest system solved directly, by direct solver (measured crossover against the
#: reused AMG on the dry-compaction stack, benchmarks/implicit_scaling.out.txt)
CROSSOVER = {"superlu": 4000, "pardiso": 6000}

#: the [forming.implicit.amg] defaults (tests and the doctest build a solver without a scene)
AMG_DEFAULTS = {"strength": "symmetric", "theta": 0.0, "smoother": "gauss_seidel",
                "max_coarse": 50, "rebuild_factor": 1.5, "maxiter": 400,
                "precision": "single", "drop": 1e-3, "prolongator": "unsmoothed"}


def pardiso_available():
    """True when the optional ``pypardiso`` (MKL PARDISO) imports."""
    try:
        import pypardiso  # noqa: F401
    except Exception:       # not installed, or MKL not found: the other solvers remain
        return False
    return True


def pardiso_solve(K, b):
    """Solve K x = b with MKL PARDISO (real non-symmetric type 11: friction may make the
    tangent non-symmetric; METIS nested-dissection ordering, PARDISO's default)."""
    import pypardiso

    solver = pypardiso.PyPardisoSolver(mtype=11)
    K = K.tocsr()
    K.sort_indices()
    solver.factorize(K)
    x = solver.solve(K, b)
    solver.free_memory(everything=True)
    return x


def body_labels(cells, n_nodes):
    """Connected body of every node (plies that share no node are separate bodies).

    Parameters
    ----------
    cells : ndarray (m, 8)
    n_nodes : int

    Returns
    -------
    ndarray (n_nodes,) of int
    """
    import scipy.sparse as sp

    rows = np.repeat(cells[:, 0], cells.shape[1])
    graph = sp.csr_matrix((np.ones(rows.size), (rows, cells.ravel())),
                          shape=(n_nodes, n_nodes))
    return connected_components(graph, directed=False)[1]


def body_rigid_modes(x, labels):
    """Six rigid-body modes per connected body at positions x: (3n, 6 · n_bodies)."""
    nb = int(labels.max()) + 1 if len(labels) else 0
    if nb <= 1:
        return rigid_modes(x)
    B = np.zeros((3 * len(x), 6 * nb))
    for k in range(nb):
        nodes = np.flatnonzero(labels == k)
        dofs = (3 * nodes[:, None] + np.arange(3)).ravel()
        B[dofs, 6 * k:6 * k + 6] = rigid_modes(x[nodes])
    return B


class FormingSolver:
    """The Newton correction's linear solver (module doc).

    Parameters
    ----------
    params : dict
        The ``[forming.implicit]`` table: ``solver``, ``direct_max_dofs`` (None: the
        measured crossover), ``krylov_rtol`` and the ``amg`` sub-table.

    Attributes
    ----------
    stats : dict
        ``solves``, ``direct``, ``krylov_iterations``, ``amg_builds``,
        ``max_krylov_iterations``.

    Raises
    ------
    SceneError
        ``solver = "pardiso"`` without pypardiso.
    """

    def __init__(self, params, label="forming (implicit): the Newton correction",
                 hint="try forming.implicit.solver = \"direct\""):
        kind = params["solver"]
        self.kind = "superlu" if kind == "direct" else kind
        if self.kind == "pardiso" and not pardiso_available():
            raise SceneError(("forming.implicit.solver", "\"pardiso\" needs the optional "
                              "package pypardiso (pip install wcm[pardiso]; MKL must load); "
                              "\"superlu\" and \"amg\" need nothing extra"))
        self.direct_kind = "pardiso" if self.kind == "pardiso" or (
            self.kind == "auto" and pardiso_available()) else "superlu"
        dm = params["direct_max_dofs"]
        self.direct_max = CROSSOVER[self.direct_kind] if dm is None else dm
        self.rtol = params["krylov_rtol"]
        a = params["amg"]
        self.amg = ReusedAMG(rtol=self.rtol, maxiter=a["maxiter"],
                             rebuild_factor=a["rebuild_factor"], strength=a["strength"],
                             theta=a["theta"], smoother=a["smoother"],
                             max_coarse=a["max_coarse"], drop=a["drop"],
                             smooth=a["prolongator"] == "smoothed",
                             single=a["precision"] == "single", label=label, hint=hint)
        self.stats = {"solves": 0, "direct": 0, "krylov_iterations": 0, "amg_builds": 0,
                      "max_krylov_iterations": 0}

    def uses_amg(self, n):
        """True when a system of n unknowns goes to the AMG."""
        return self.kind == "amg" or (self.kind == "auto" and n > self.direct_max)

    def solve(self, K, b, near_null=None, rtol=None):
        """Solve K x = b (K CSR, square).

        Parameters
        ----------
        near_null : callable, optional
            Returns the AMG near-null space; called only when a hierarchy is built.
        rtol : float, optional
            Krylov tolerance of this solve (inexact Newton); default ``krylov_rtol``.
        """
        self.stats["solves"] += 1
        n = K.shape[0]
        if not self.uses_amg(n):
            self.stats["direct"] += 1
            if self.direct_kind == "pardiso":
                return pardiso_solve(K, b)
            return shifted_direct_solve(K, b)
        x, its = self.amg.solve(K, b, near_null, rtol=rtol)
        self.stats["krylov_iterations"] += its
        self.stats["max_krylov_iterations"] = max(self.stats["max_krylov_iterations"], its)
        self.stats["amg_builds"] = self.amg.stats["builds"]
        return x


__all__ = ["AMG_DEFAULTS", "CROSSOVER", "FormingSolver", "body_labels", "body_rigid_modes",
           "pardiso_available", "pardiso_solve"]
