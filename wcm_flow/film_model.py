"""The ``[flow.film]`` table and the film's share of the flow's nodal balance.

The film of superficial resin lives on a face region of the stack (``region``, its top
under a tool) and shares the stack's nodes there: one pressure per node, film and pores
in one control volume (the monolithic-in-pressure coupling, docs/flow.md "Superficial
resin film"). :class:`FilmModel` adds, on the current geometry and at the time of the
step end,

- the film conductance C (:class:`wcm_flow.film.FilmOperator`) to the Darcy matrix A,
- the film volume V_a = ∫ N_a h da to the pore volume P_a of each film node,

so the flow's fill factor, fill sub-steps, source s = (P + V)(t+Δt) − (P + V)(t) over
Δt (which carries ∂h/∂t) and resin balance treat the film and the stack as one system:
the leak-off q_n is the Darcy flux between the film node and the stack below it,
internal to the system, and resin is conserved across the interface to round-off.
The resin pools laid on the surface at t = 0 (``pool``) are the film's initial resin.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from wcm_core.errors import SceneError
from wcm_core.schema import Bool, Float, History, Region, Section, SectionList, Str, Vector

from .assembly import Assembled
from .film import FilmOperator
from .film_gap import film_thickness, film_thickness_slope, make_gap


def _pool_check(v, path):
    if (v["radius"] is None) == (v["half_size"] is None):
        return [(path, "give exactly one of 'radius' (a disc) or 'half_size' (a rectangle)")]
    return []


def _film_check(v, path):
    if (v["tool"] is None) == (v["gap"] is None):
        return [(path, "give exactly one of 'tool' (a [[tools]] name) or 'gap' (a "
                       "prescribed gap history)")]
    return []


POOL = Section({
    "centre": Vector(3, doc="Centre of the pool's footprint (reference geometry).",
                     units="mm"),
    "radius": Float(None, "Radius of a disc footprint (distance in the x–y plane).", "mm",
                    gt=0),
    "half_size": Vector(2, None, "Half widths (x, y) of a rectangular footprint (a strip).",
                        "mm"),
    "volume": Float(doc="Resin volume of the pool, spread over its footprint's film nodes "
                    "by area.", units="mm^3", gt=0),
}, "A resin pool laid on the film surface at t = 0.", check=_pool_check)

SCHEMA = Section({
    "region": Region("top", "Face region of the stack the film covers (under the tool)."),
    "tool": Str(None, "Name of the [[tools]] plane whose gap to the surface is the film "
                "thickness (prescribed velocity or displacement)."),
    "gap": History(1, None, "Instead of a tool: the gap of a flat tool parallel to the "
                   "region above its highest node (constant or [[t, g], ...]).", "mm"),
    "min_thickness": Float(5e-3, "Film thickness where the stack touches the tool (the "
                           "resin passes through the surface roughness).", "mm", gt=0),
    "pools": SectionList(POOL, "Resin pools laid on the surface at t = 0."),
    "shear_load": Bool(True, "The film's wall shear loads the stack surface tangentially "
                       "(field film_shear_force, added to the skeleton's load by the strong "
                       "and monolithic schemes); false: film_shear is an output only."),
}, "Superficial resin film between tool and stack (Reynolds lubrication), coupled to the "
   "Darcy flow in pressure. Present: the film runs.", check=_film_check, optional=True)


def scene_problems(params, mesh):
    """Mesh checks of ``[flow.film]``: a region with faces, pools that hit film nodes."""
    if params is None or not mesh.has_region(params["region"]):
        return []
    if len(mesh.region_faces(params["region"])) == 0:
        return [("flow.film.region", f"region '{params['region']}' has no boundary faces "
                                     "for a film")]
    nodes = np.unique(mesh.region_faces(params["region"]))
    problems = []
    for i, pool in enumerate(params["pools"]):
        if not pool_mask(pool, mesh.points[nodes]).any():
            problems.append((f"flow.film.pools[{i}]", "the footprint holds no film node "
                             f"of region '{params['region']}'"))
    return problems


def pool_mask(pool, x):
    """Which of the points x (k, 3) lie in the pool's footprint."""
    d = np.asarray(x)[:, :2] - np.asarray(pool["centre"])[:2]
    if pool["radius"] is not None:
        return np.hypot(d[:, 0], d[:, 1]) <= pool["radius"] * (1 + 1e-12)
    a, b = pool["half_size"]
    return (np.abs(d[:, 0]) <= a * (1 + 1e-12)) & (np.abs(d[:, 1]) <= b * (1 + 1e-12))


class FilmModel:
    """The film on ``params['region']``: its thickness, conductance and volumes.

    Parameters
    ----------
    params : dict
        The validated ``[flow.film]`` table.
    scene : dict
        The validated scene (its ``tools``).
    mesh : wcm_core.Mesh
    pattern : wcm_flow.assembly.DarcyPattern
        The flow's CSR pattern.
    mu : float
        Viscosity (MPa s).

    Attributes
    ----------
    nodes : ndarray of int
        The film's nodes (shared with the stack).
    h, volume, area : ndarray (n,)
        Thickness, film volume ∫ N_a h da and nodal area of the last :meth:`augment`
        (0 off the film).
    """

    def __init__(self, params, scene, mesh, pattern, mu):
        self.params, self.mesh, self.mu = params, mesh, mu
        self.op = FilmOperator(mesh.region_faces(params["region"]), mesh.n_nodes, pattern)
        self.nodes = self.op.nodes
        self.gap = make_gap(params, scene, mesh, self.nodes)
        n = mesh.n_nodes
        self.h, self.volume, self.area = np.zeros(n), np.zeros(n), np.zeros(n)
        self._last = None

    def thickness(self, x, t):
        """Film thickness h (n,) on the geometry x at time t, 0 off the film (mm)."""
        h = np.zeros(self.mesh.n_nodes)
        h[self.nodes] = film_thickness(self.gap.gap(x, t), self.params["min_thickness"])
        return h

    def augment(self, asm, x, t):
        """The flow's assembly with the film added: A + C and P + V (a new object).

        The result is kept for the same ``asm`` and t (a Newton iterate and the step that
        follows ask twice).
        """
        last = self._last
        if last is not None and last[0] is asm and last[1] == t and np.array_equal(last[2], x):
            return last[3]
        h = self.thickness(x, t)
        vol, area = self.op.nodal_integrals(x, h)
        data = self.op.add_to(asm.data, x, h, self.mu)
        out = Assembled(data, asm.gravity, asm.volume, asm.pore_volume + vol)
        self.h, self.volume, self.area = h, vol, area
        self._last = (asm, t, np.array(x, copy=True), out)
        return out

    def geometry_jacobian(self, x, t, p, step):
        """∂(C p + V/Δt)/∂x (n × 3n CSR) through the thickness h(gap(x)) and the metric:
        the film's part of the flow's :meth:`~wcm_flow.submodel.FlowSubmodel.geometry_jacobian`
        (the source's film volume included, since the skeleton's pore-volume block does
        not know it)."""
        h = self.thickness(x, t)
        dh = np.zeros((self.mesh.n_nodes, 3))
        g = self.gap.gap(x, t)
        slope = film_thickness_slope(g, self.params["min_thickness"])
        dh[self.nodes] = slope[:, None] * self.gap.gradient(x, t)
        J = self.op.thickness_jacobian(x, h, self.mu, p, step).tocoo()
        n = self.mesh.n_nodes
        rows = np.repeat(J.row, 3)
        cols = (3 * J.col[:, None] + np.arange(3)).ravel()
        vals = (J.data[:, None] * dh[J.col]).ravel()
        Hh = sp.csr_matrix((vals, (rows, cols)), shape=(n, 3 * n))
        # and through the metric (the surface's nodes moving at fixed h): without it the
        # disc pool's Newton converged linearly at 1.5 %/iteration and stalled
        return Hh + self.op.metric_jacobian(x, h, self.mu, p, step)

    def pool_resin(self, x, capacity):
        """Resin volume (n,) of the pools at t = 0, by area over their footprints.

        Raises
        ------
        SceneError
            A pool holds more resin than the control volumes of its footprint (film gap
            and pores) at t = 0: the tool would start inside the pool.
        """
        resin = np.zeros(self.mesh.n_nodes)
        for i, pool in enumerate(self.params["pools"]):
            nodes = self.nodes[pool_mask(pool, self.mesh.points[self.nodes])]
            share = self.area[nodes] / self.area[nodes].sum()
            resin[nodes] += pool["volume"] * share
            room = float(capacity[nodes].sum())
            if resin[nodes].sum() > room * (1 + 1e-12):
                raise SceneError([(f"flow.film.pools[{i}].volume", f"the pool's "
                                   f"{pool['volume']:g} mm³ do not fit under the tool at "
                                   f"t = 0 (film gap and pores of its footprint hold "
                                   f"{room:g} mm³): start the tool higher or lay less")])
        over = resin > capacity * (1 + 1e-12)
        if over.any():
            a = int(np.flatnonzero(over)[0])
            raise SceneError([("flow.film.pools", f"the pools overfill the control volume "
                               f"of node {a} at t = 0 (pools overlapping?)")])
        return resin

    # -- outputs -----------------------------------------------------------------------
    def shear(self, x, p, t, fill, v_stack=None):
        """Wall shear stress (n, 3) of the film on the stack surface (MPa).

        Lubrication flow between the stack (at rest in its own frame) and the tool sliding
        at U relative to it: u(ζ) = ∇p (ζ² − ζh)/(2μ) + U ζ/h, so on the stack
        τ = μ ∂u/∂ζ(0) = −(h/2) ∇_s p + μ U_t/h, U_t the tangential part of
        (tool − stack) velocity. Per quad at its centre, averaged to the nodes by area,
        weighted by the nodes' fill factor (a dry film carries no shear).
        """
        return self.shear_and_force(x, p, t, fill, v_stack)[0]

    def shear_and_force(self, x, p, t, fill, v_stack=None):
        """The nodal shear τ_a (n, 3) of :meth:`shear` (MPa) and the nodal tangential
        load it puts on the stack, F_a = τ_a A_a (n, 3) (N), A_a the nodal area.

        Σ_a F_a = Σ_a τ_a A_a is ∫ τ da of the nodal field; F_a is the consistent load of
        the quads' constant τ, ∫ N_a τ da = Σ_quads τ_q area_q/4, times the node's fill.
        """
        op = self.op
        x = np.asarray(x)
        grad = op.surface_gradient(x, p)                                   # (k, 3)
        h = self.h[op.quads].mean(axis=1)
        q = x[op.quads]
        nrm = np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1])
        area = 0.5 * np.linalg.norm(nrm, axis=1)
        nrm /= (2.0 * area)[:, None]
        u = np.broadcast_to(self.gap.velocity(t), (len(h), 3)).copy()
        if v_stack is not None:
            u = u - np.asarray(v_stack)[op.quads].mean(axis=1)
        u -= np.einsum("ki,ki->k", u, nrm)[:, None] * nrm                 # tangential part
        tau = -0.5 * h[:, None] * grad + self.mu * u / h[:, None]
        out = np.zeros((self.mesh.n_nodes, 3))
        w = np.zeros(self.mesh.n_nodes)
        np.add.at(out, op.quads.ravel(), np.repeat(tau * area[:, None] / 4, 4, axis=0))
        np.add.at(w, op.quads.ravel(), np.repeat(area / 4, 4))
        fill = np.asarray(fill)[:, None]
        force = out * fill if self.params.get("shear_load", True) else np.zeros_like(out)
        on = w > 0
        out[on] /= w[on, None]
        return out * fill, force

    def diagnostics(self, x, p, fill):
        """History columns ``film.*``: resin in the film, wetted area, force, peak."""
        wet = fill[self.nodes] >= 0.5
        xs = np.asarray(x)[self.nodes]
        d = {
            "film.resin_volume": float(np.dot(fill, self.volume)),
            "film.wet_area": float(np.dot(self.area[self.nodes], wet)),
            "film.force": float(np.dot(self.area, p)),
            "film.pressure_max": float(p[self.nodes].max()),
            "film.thickness_min": float(self.h[self.nodes].min()),
        }
        k = int(np.argmax(p[self.nodes]))
        d["film.peak_x"], d["film.peak_y"] = float(xs[k, 0]), float(xs[k, 1])
        for i, pool in enumerate(self.params["pools"]):
            # front: the farthest wetted film node from the pool's centre (in-plane)
            r = np.hypot(*(xs[:, :2] - np.asarray(pool["centre"])[:2]).T)
            d[f"film.front{i}"] = float(r[wet].max()) if wet.any() else 0.0
        return d

    def history_units(self):
        return {"film.resin_volume": "mm^3", "film.wet_area": "mm^2", "film.force": "N",
                "film.pressure_max": "MPa", "film.thickness_min": "mm", "film.peak_*": "mm",
                "film.front*": "mm"}


__all__ = ["SCHEMA", "FilmModel", "pool_mask", "scene_problems"]
