"""Kinematic (pin-jointed net, "fishnet") draping of a woven or biaxial fabric.

The reference the draping tests compare a simulated shear-angle field with. The fabric
is a net of inextensible yarns of two families (fiber directions u and v, 0/90), free to
shear at the crossings (Mack and Taylor 1956, "The fitting of woven cloth to surfaces",
Journal of the Textile Institute 47: T477; the construction of the kinematic draping
codes such as Krogh et al. 2021, "A simple MATLAB draping code for fiber-reinforced
composites with application to optimization of manufacturing process parameters").
Discretely: nodes P(i, j) at fabric
coordinates (u, v) = (i s, j s), every net edge of length s.

1. The generators: the two yarns through the start point (u = 0 and v = 0) are
   geodesics of the surface, started along the fiber directions. A discrete geodesic
   puts P_{k+1} on the surface at distance s from P_k in the plane spanned by the
   previous chord and the surface normal at P_k (no geodesic curvature; on a sphere the
   great circle exactly).
2. The cells: P(i, j) is found from P(i∓1, j) and P(i, j∓1) (towards the generators) as
   the intersection of the two spheres of radius s about them with the surface, the
   solution away from P(i∓1, j∓1) (Newton from the parallelogram P(i∓1, j) + P(i, j∓1) −
   P(i∓1, j∓1)). Every edge has length s to round-off.

The shear angle is γ = 90° − the angle between the yarns, at a node from the central
differences along both yarns. On a surface of Gaussian curvature K the continuous net
is a Chebyshev net whose yarn angle ω satisfies ω_uv = −K sin ω (Chebyshev 1878, "Sur la
coupe des vêtements"), with ω = π/2 on the generators (a Goursat problem):
:func:`chebyshev_sphere_angle` solves it on a sphere, an independent check of the net
(γ ≈ K u v near the start).

Surfaces: :class:`Sphere` and :class:`HeightSurface` (z = h(x, y), for instance
:func:`hemisphere_on_plane`, a hemispherical punch with a fillet onto a flat flange).
Units: whatever the surface's (mm in the library), angles in degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class Sphere:
    """Sphere of ``radius`` about ``center``: g(P) = |P − c| − R (outward normal)."""

    def __init__(self, radius, center=(0.0, 0.0, 0.0)):
        self.radius = float(radius)
        self.center = np.asarray(center, dtype=float)

    def value(self, p):
        """Signed distance g(P)."""
        return float(np.linalg.norm(p - self.center) - self.radius)

    def gradient(self, p):
        """∇g(P) (unit outward normal)."""
        d = p - self.center
        return d / np.linalg.norm(d)

    def gaussian_curvature(self):
        """K = 1/R²."""
        return 1.0 / self.radius ** 2


class HeightSurface:
    """Surface z = h(x, y) with its gradient: g(P) = z − h(x, y).

    Parameters
    ----------
    height : callable
        ``height(x, y) -> (h, h_x, h_y)`` for scalars.
    """

    def __init__(self, height):
        self.height = height

    def value(self, p):
        """g(P) = z − h(x, y)."""
        return float(p[2] - self.height(p[0], p[1])[0])

    def gradient(self, p):
        """∇g(P) = (−h_x, −h_y, 1)."""
        _, hx, hy = self.height(p[0], p[1])
        return np.array([-hx, -hy, 1.0])


def hemisphere_on_plane(radius, fillet):
    """Height function of a hemispherical punch of ``radius`` standing on the plane z = 0,
    blended into it by a concave fillet of radius ``fillet`` (C¹): sphere about the
    origin for r ≤ r_t, torus about r_c = √((R + ρ)² − ρ²), z = ρ up to r_c, plane beyond.

    Returns
    -------
    callable
        ``height(x, y) -> (h, h_x, h_y)`` for :class:`HeightSurface`; the sphere's centre
        is the origin, on the plane, so the pole is at (0, 0, R).
    """
    R, rho = float(radius), float(fillet)
    rc = math.sqrt((R + rho) ** 2 - rho ** 2)
    rt = rc * R / (R + rho)

    def height(x, y):
        r = math.hypot(x, y)
        if r <= rt:
            h = math.sqrt(R * R - r * r)
            dh = -r / h
        elif r < rc:
            q = math.sqrt(rho * rho - (r - rc) ** 2)
            h = rho - q
            dh = (r - rc) / q
        else:
            return 0.0, 0.0, 0.0
        if r == 0.0:
            return h, 0.0, 0.0
        return h, dh * x / r, dh * y / r

    return height


def _newton(p0, residual, tol, maxit=50):
    """Solve residual(p) = (r (3,), J (3, 3)) = 0 from p0; None when it does not converge."""
    p = p0.copy()
    for _ in range(maxit):
        r, jac = residual(p)
        try:
            dp = np.linalg.solve(jac, -r)
        except np.linalg.LinAlgError:
            return None
        p = p + dp
        if np.linalg.norm(dp) < tol:
            return p if np.all(np.isfinite(p)) else None
    return None


def _project(surface, p, tol):
    """The surface point nearest to p along the normal (Newton on g)."""
    for _ in range(50):
        g, n = surface.value(p), surface.gradient(p)
        dp = -g * n / (n @ n)
        p = p + dp
        if np.linalg.norm(dp) < tol:
            break
    return p


def _geodesic_step(surface, p, t, s, tol):
    """Next point of a discrete geodesic: on the surface, |P − p| = s, in the plane of the
    tangent t and the normal at p."""
    n = surface.gradient(p)
    n = n / np.linalg.norm(n)
    t = t - (t @ n) * n
    t = t / np.linalg.norm(t)
    m = np.cross(t, n)

    def res(q):
        d = q - p
        r = np.array([d @ d - s * s, surface.value(q), d @ m])
        jac = np.stack([2 * d, surface.gradient(q), m])
        return r, jac

    return _newton(p + s * t, res, tol)


def _cell_node(surface, a, b, c, s, tol):
    """The fourth corner P of the rhombus (c, a, P, b): |P − a| = |P − b| = s, on the
    surface, the solution away from c."""
    def res(q):
        da, db = q - a, q - b
        r = np.array([da @ da - s * s, db @ db - s * s, surface.value(q)])
        jac = np.stack([2 * da, 2 * db, surface.gradient(q)])
        return r, jac

    p = _newton(a + b - c, res, tol)
    if p is None or np.linalg.norm(p - c) < 1e-6 * s:
        return None
    return p


def _derivative(p, axis):
    """2 s ∂P/∂(u or v) along ``axis`` at every node, second order where three nodes of
    the yarn are placed (central, else one-sided −3P0 + 4P1 − P2), else first order."""
    q = np.moveaxis(p, axis, 0)
    nan = np.full_like(q, np.nan)
    cen, fwd, bwd, f1, b1 = nan.copy(), nan.copy(), nan.copy(), nan.copy(), nan.copy()
    cen[1:-1] = q[2:] - q[:-2]
    fwd[:-2] = -3 * q[:-2] + 4 * q[1:-1] - q[2:]
    bwd[2:] = 3 * q[2:] - 4 * q[1:-1] + q[:-2]
    f1[:-1] = 2 * (q[1:] - q[:-1])
    b1[1:] = 2 * (q[1:] - q[:-1])
    d = cen
    for alt in (fwd, bwd, f1, b1):
        miss = ~np.all(np.isfinite(d), axis=-1)
        d[miss] = alt[miss]
    return np.moveaxis(d, 0, axis)


@dataclass
class DrapedNet:
    """A pin-jointed net draped on a surface.

    Attributes
    ----------
    spacing : float
        Edge length s (fabric coordinates u = i s, v = j s).
    n : int
        Nodes run over i, j = −n … n; index [i + n, j + n].
    points : ndarray (2n + 1, 2n + 1, 3)
        Node positions (NaN where the net could not be continued).
    """

    spacing: float
    n: int
    points: np.ndarray

    def valid(self):
        """Mask of the nodes that were placed."""
        return np.all(np.isfinite(self.points), axis=2)

    def fabric_coordinates(self):
        """u, v of every node (2n + 1, 2n + 1) each."""
        k = self.spacing * np.arange(-self.n, self.n + 1)
        return np.meshgrid(k, k, indexing="ij")

    def edge_lengths(self):
        """Lengths of all placed edges along u and along v (flat array)."""
        p = self.points
        du = np.linalg.norm(p[1:] - p[:-1], axis=2)
        dv = np.linalg.norm(p[:, 1:] - p[:, :-1], axis=2)
        lengths = np.concatenate([du.ravel(), dv.ravel()])
        return lengths[np.isfinite(lengths)]

    def shear_angles(self):
        """Shear angle γ = 90° − angle(∂P/∂u, ∂P/∂v) at every node (degrees; NaN where
        the net has no neighbours). Second-order differences along the yarns: central
        inside, three-point one-sided at the net's edge."""
        p = self.points
        du = _derivative(p, 0)
        dv = _derivative(p, 1)
        cosw = np.einsum("ijk,ijk->ij", du, dv) / (np.linalg.norm(du, axis=2)
                                                   * np.linalg.norm(dv, axis=2))
        return np.degrees(np.arcsin(np.clip(cosw, -1.0, 1.0)))

    def shear_angle_at(self, u, v):
        """Shear angle (degrees) at fabric points (u, v), bilinear in the nodes' values;
        NaN outside the placed net. ``u``, ``v`` array_like of one shape."""
        g = self.shear_angles()
        u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
        fi = u / self.spacing + self.n
        fj = v / self.spacing + self.n
        m = 2 * self.n
        i0 = np.clip(np.floor(fi).astype(int), 0, m - 1)
        j0 = np.clip(np.floor(fj).astype(int), 0, m - 1)
        a, b = fi - i0, fj - j0
        out = ((1 - a) * (1 - b) * g[i0, j0] + a * (1 - b) * g[i0 + 1, j0]
               + (1 - a) * b * g[i0, j0 + 1] + a * b * g[i0 + 1, j0 + 1])
        outside = (fi < 0) | (fi > m) | (fj < 0) | (fj > m)
        return np.where(outside, np.nan, out)


def drape(surface, start, spacing, n, direction=(1.0, 0.0, 0.0), tol=None,
          keep=None):
    """Drape a pin-jointed net of ``(2n + 1)²`` nodes from ``start`` (module doc).

    Parameters
    ----------
    surface : Sphere or HeightSurface
        The surface (any object with ``value(p)`` and ``gradient(p)``).
    start : array_like (3,)
        Start point (projected onto the surface).
    spacing : float
        Net edge length s.
    n : int
        Nodes per half generator.
    direction : array_like (3,)
        The u fiber direction at the start (projected into the tangent plane); v is
        n × u.
    tol : float, optional
        Newton tolerance on positions (default 1e-13 s·(1 + |start|/s)).
    keep : callable, optional
        ``keep(p) -> bool``: nodes where it is false (e.g. below a hemisphere's rim) are
        left out, with everything that depends on them.

    Returns
    -------
    DrapedNet
    """
    s = float(spacing)
    p0 = np.asarray(start, dtype=float)
    tol = tol if tol is not None else 1e-13 * (s + np.linalg.norm(p0))
    p0 = _project(surface, p0, tol)
    nrm = surface.gradient(p0)
    nrm = nrm / np.linalg.norm(nrm)
    eu = np.asarray(direction, float) - (np.asarray(direction, float) @ nrm) * nrm
    eu = eu / np.linalg.norm(eu)
    ev = np.cross(nrm, eu)
    m = 2 * n + 1
    P = np.full((m, m, 3), np.nan)
    P[n, n] = p0
    ok = keep if keep is not None else (lambda p: True)
    # generators: geodesics along ±u (j = n) and ±v (i = n)
    for axis, e in ((0, eu), (1, ev)):
        for sign in (1, -1):
            prev, t = p0, sign * e
            for k in range(1, n + 1):
                q = _geodesic_step(surface, prev, t, s, tol)
                if q is None or not ok(q):
                    break
                idx = (n + sign * k, n) if axis == 0 else (n, n + sign * k)
                P[idx] = q
                t, prev = q - prev, q
    # cells, quadrant by quadrant, from the generators outwards
    for si in (1, -1):
        for sj in (1, -1):
            for i in range(1, n + 1):
                for j in range(1, n + 1):
                    I, Jn = n + si * i, n + sj * j
                    a, b, c = P[I - si, Jn], P[I, Jn - sj], P[I - si, Jn - sj]
                    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))
                            and np.all(np.isfinite(c))):
                        continue
                    q = _cell_node(surface, a, b, c, s, tol)
                    if q is not None and ok(q):
                        P[I, Jn] = q
    return DrapedNet(s, n, P)


def chebyshev_sphere_angle(a, radius, cells=400):
    """Yarn angle ω(u, v) of the continuous Chebyshev net on a sphere, on the square
    0 ≤ u, v ≤ a: the Goursat problem ω_uv = −sin ω / R² with ω = π/2 on u = 0 and v = 0.

    Second-order characteristic scheme on a ``cells``² grid (the four-point average of
    sin ω, solved by fixed-point iteration per cell), Richardson-extrapolated with the
    grid of half the cells.

    Returns
    -------
    gamma : ndarray (cells/2 + 1, cells/2 + 1)
        Shear angle 90° − ω (degrees) at u = 2a k/cells, v = 2a l/cells.
    """
    def solve(m):
        h = a / m
        k = h * h / radius ** 2
        w = np.full((m + 1, m + 1), 0.5 * math.pi)
        for i in range(1, m + 1):
            for j in range(1, m + 1):
                base = w[i - 1, j] + w[i, j - 1] - w[i - 1, j - 1]
                x = base
                rest = math.sin(w[i - 1, j]) + math.sin(w[i, j - 1]) + math.sin(w[i - 1, j - 1])
                for _ in range(30):
                    xn = base - 0.25 * k * (rest + math.sin(x))
                    if abs(xn - x) < 1e-15:
                        x = xn
                        break
                    x = xn
                w[i, j] = x
        return w

    cells += cells % 2
    fine = solve(cells)
    coarse = solve(cells // 2)
    return np.degrees(0.5 * math.pi - (4 * fine[::2, ::2] - coarse) / 3.0)
