"""Absolute tolerances that scale with the problem.

A Newton or sub-iteration test |r| ≤ rtol·F + atol with a fixed atol (in N, MPa, mm³/s)
is right for one load only: at a load 1e-5 times smaller the absolute part dominates and
the iteration stops at a relative error of 1e-5 or worse (Mandel's problem at a plate
force of 2e-9 N stagnated its strong sub-iterations at 3e-5 of p). The default absolute
part is therefore derived from the run's own scale of the quantity tested,

    atol = ATOL_FACTOR · rtol · S_max,

S_max the larger of the current iterate's scale (force, pressure, resin rate) and the
largest scale of the run's converged states so far (trials that failed are not kept:
a diverging iterate must not loosen the test for the rest of the run).
It scales with the load (all scales do), never exceeds a thousandth of the relative part
at the largest state, and keeps a floor once the state decays (a drained step whose
residual is round-off of the earlier load). It never goes below the residual's own
round-off level (:func:`roundoff_floor`, from the stiffness and the size of the
unknowns): below that no iteration converges. An explicit user value replaces both.

>>> tol = ScaledTolerance(None, 1e-8)
>>> tol.note(2.0)
>>> [f"{tol(s):.1e}" for s in (1.0, 4.0)]
['2.0e-11', '4.0e-11']
>>> ScaledTolerance(1e-10, 1e-8)(2.0)
1e-10
"""

from __future__ import annotations

import math

import numpy as np

#: the derived absolute part, relative to rtol times the largest scale of the run
ATOL_FACTOR = 1e-3
#: safety factor of the round-off floor over ε |K| |x| √n
ROUNDOFF_FACTOR = 10.0
EPS = float(np.finfo(float).eps)


class ScaledTolerance:
    """The absolute part of a convergence test: explicit, or derived from the run's scale.

    Parameters
    ----------
    atol : float or None
        The user's absolute tolerance (None: derived, ``ATOL_FACTOR · rtol · S_max``).
    rtol : float
        The relative tolerance of the same test.
    factor : float, optional
        ``ATOL_FACTOR`` unless given.

    Attributes
    ----------
    scale : float
        The largest scale passed to :meth:`note` so far.
    """

    def __init__(self, atol, rtol, factor=ATOL_FACTOR):
        self.atol, self.rtol, self.factor = atol, rtol, factor
        self.scale = 0.0

    def __call__(self, scale, floor=0.0):
        """The absolute part for an iterate of scale ``scale``: with S_max the larger of
        ``scale`` and the largest :meth:`note`-d one (the iterate is not remembered), and
        never below ``floor`` (the round-off level of the residual, :func:`roundoff_floor`)."""
        if self.atol is not None:
            return self.atol
        s = max(self.scale, scale) if math.isfinite(scale) else self.scale
        return max(self.factor * self.rtol * s, floor)

    def note(self, scale):
        """Remember the scale of an accepted (converged) state."""
        if math.isfinite(scale) and scale > self.scale:
            self.scale = float(scale)


def roundoff_floor(matrix, x_scale, n):
    """Round-off level of a residual r(x) = K x + … evaluated in double precision:
    ``ROUNDOFF_FACTOR · ε · max_i Σ_j |K_ij| · x_scale · √n``.

    At a tiny load a residual cannot go below it (the positions carry a round-off of
    ε |x|, the stiffness turns it into force: Mandel at 1e-5 of its load stagnated at
    5e-17 N), so the derived absolute part never asks for less.

    Parameters
    ----------
    matrix : scipy.sparse matrix or ndarray
        The residual's derivative (tangent stiffness, Darcy operator).
    x_scale : float
        The magnitude of the unknowns (largest |coordinate|, largest |p|).
    n : int
        Number of residual components.
    """
    m = abs(matrix)
    rows = np.asarray(m.sum(axis=1)).ravel()
    peak = float(rows.max()) if rows.size else 0.0
    return ROUNDOFF_FACTOR * EPS * peak * float(x_scale) * math.sqrt(max(n, 1))


__all__ = ["ATOL_FACTOR", "ROUNDOFF_FACTOR", "ScaledTolerance", "norm2", "roundoff_floor"]


def norm2(v):
    """Euclidean norm of all entries of the float array ``v``: the value of
    ``numpy.linalg.norm(v)`` (same ravel, dot and square root, so bitwise equal) without
    its argument handling, for the residual tests a Newton step makes a dozen times."""
    v = v.ravel(order="K")
    return math.sqrt(v.dot(v))
