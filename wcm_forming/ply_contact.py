"""Sliding ply interfaces of the forming model: the ``[forming.plies]`` keys, the contact
pairs built from the mesh's :class:`wcm_core.mesh.PlyInterface` list, what the
integrators call each step (penalty, wet weights, slip check, implicit tangent and work),
and the interface node fields for ParaView (:data:`INTERFACE_FIELDS`).

The kernels are in :mod:`wcm_forming.ply_kernels`. Limits of the node-to-node
(small-sliding) formulation: the pairs are the nodes that coincided in the reference
stack, with the reference normal; the relative tangential displacement of a pair must
stay below ``slip_limit`` × the in-plane element size there (checked at every coupling
step end: an error, or with ``slip_check = "warn"`` one warning), and the interface
should rotate little (the normal is not updated).
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp

from wcm_core.errors import RunError
from wcm_core.plugins import friction_laws
from wcm_core.schema import Choice, Float, Named, Section

from .contact import nodal_areas, quad_owners
from .friction import WetDry, kernel_table, make_friction, uses_fill, wet_weights
from .ply_kernels import PLY_STATE, empty_pairs, ply_forces_implicit

#: the ``[forming.plies]`` section
PLIES = Section({
    "friction": Named(friction_laws, "coulomb", "Friction law of every sliding ply "
                      "interface: coulomb, frictionless, viscous (resin film) or wet-dry "
                      "(switched by the local fill factor of the flow)."),
    "penalty": Float(10.0, "Penalty factor of the ply–ply contact: stiffness per area = "
                     "penalty × the smaller tangent / element length of the two plies.",
                     "1", gt=0),
    "slip_limit": Float(0.5, "Largest relative tangential slip of a node pair, as a "
                        "fraction of the in-plane element size (node-to-node contact is a "
                        "small-sliding formulation).", "1", gt=0),
    "slip_check": Choice(("error", "warn"), "error", "Beyond slip_limit: stop the run with "
                         "an error, or warn once and go on."),
}, "Contact of the sliding ply interfaces (mesh.plies.interfaces = \"sliding\").")


class PlyContact:
    """The sliding interfaces of a mesh as contact pairs (:class:`PlyPairs` ``pp``).

    Parameters
    ----------
    mesh : wcm_core.Mesh
        With ``interfaces`` (may be empty: no pairs).
    spec : dict
        The validated ``[forming.plies]`` section.
    """

    def __init__(self, mesh, spec):
        self.spec = spec
        self.law = make_friction(spec["friction"], "forming.plies.friction", tool=False)
        self.band = self.law.band if isinstance(self.law, WetDry) else None
        self.warned = False
        lower, upper, area, normal, elo, eup, index, size = [], [], [], [], [], [], [], []
        for itf in mesh.interfaces:
            a = nodal_areas(mesh.points, itf.lower_quads, mesh.n_nodes)
            p = mesh.points[itf.lower_quads]
            qn = 0.5 * np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
            nrm = np.zeros((mesh.n_nodes, 3))
            np.add.at(nrm, itf.lower_quads.ravel(), np.repeat(qn, 4, axis=0))
            edge = np.full(mesh.n_nodes, np.inf)
            for c in range(4):
                q0, q1 = itf.lower_quads[:, c], itf.lower_quads[:, (c + 1) % 4]
                le = np.linalg.norm(mesh.points[q1] - mesh.points[q0], axis=1)
                np.minimum.at(edge, q0, le)
                np.minimum.at(edge, q1, le)
            own_lo = np.zeros(mesh.n_nodes, dtype=np.int64)
            own_lo[itf.lower_quads.ravel()] = np.repeat(quad_owners(mesh, itf.lower_quads), 4)
            own_up = np.zeros(mesh.n_nodes, dtype=np.int64)
            own_up[itf.upper_quads.ravel()] = np.repeat(quad_owners(mesh, itf.upper_quads), 4)
            keep = a[itf.lower] > 0
            lo, up = itf.lower[keep], itf.upper[keep]
            lower.append(lo)
            upper.append(up)
            area.append(a[lo])
            normal.append(nrm[lo] / np.linalg.norm(nrm[lo], axis=1)[:, None])
            elo.append(own_lo[lo])
            eup.append(own_up[up])
            index.append(np.full(len(lo), itf.index))
            size.append(edge[lo])
        n = int(sum(len(v) for v in lower))
        pp = empty_pairs(n)
        if n:
            pp.lower[:], pp.upper[:] = np.concatenate(lower), np.concatenate(upper)
            pp.area[:], pp.normal[:] = np.concatenate(area), np.concatenate(normal)
            pp.law[:] = kernel_table(self.law)[None]
            self.elem = (np.concatenate(elo), np.concatenate(eup))
            self.dirs = tuple(np.argmax(np.abs(np.einsum("pij,pj->pi", mesh.frames[e],
                                                         pp.normal)), axis=1)
                              for e in self.elem)
            self.index = np.concatenate(index)
            self.size = np.concatenate(size)
        else:
            self.elem = self.dirs = (np.zeros(0, np.int64),) * 2
            self.index = np.zeros(0, np.int64)
            self.size = np.zeros(0)
        self.pp = pp
        self.interfaces = sorted({int(i) for i in self.index})
        self.kc = np.zeros((n, 3, 3))

    @property
    def n_pairs(self):
        return len(self.pp.lower)

    # -- per coupling step ------------------------------------------------------------
    def update_penalty(self, kdir, grad_norms, start):
        """Penalty per area of the pairs for the coming step: factor × min over both
        sides of K_d/L_d (the element's tangent over its length in the direction d
        closest to the normal), from its current value (``start``: also the start)."""
        if not self.n_pairs:
            return
        kl = [kdir[e, d] * np.sqrt(2.0 * grad_norms[e, d]) for e, d in zip(self.elem, self.dirs)]
        target = self.spec["penalty"] * np.minimum(*kl)
        pp = self.pp
        pp.k0[:] = target if start else pp.k
        pp.k1[:] = target

    def update_wet(self, registry):
        """Wet weights of a wet-dry law from the registry's ``fill_factor`` (the mean of
        the pair's two nodes; equal when the flow merges them)."""
        if self.band is None or not self.n_pairs:
            return
        self.pp.wet[:] = wet_weights(registry, self.band, self.pp.lower, self.pp.upper)

    def slip(self, x):
        """Relative tangential displacement (k,) of every pair (mm; 0 at t = 0)."""
        pp = self.pp
        r = x[pp.upper] - x[pp.lower]
        r -= np.sum(r * pp.normal, axis=1)[:, None] * pp.normal
        return np.linalg.norm(r, axis=1)

    def check_slip(self, x, t):
        """The small-sliding limit (module docstring): RunError or one warning."""
        if not self.n_pairs:
            return
        ratio = self.slip(x) / self.size
        j = int(np.argmax(ratio))
        if ratio[j] <= self.spec["slip_limit"]:
            return
        msg = (f"forming: ply interface {int(self.index[j])} slipped {ratio[j]:.3g} element "
               f"sizes at node pair ({int(self.pp.lower[j])}, {int(self.pp.upper[j])}) at "
               f"t = {t:.6g} s, beyond forming.plies.slip_limit = {self.spec['slip_limit']:g}: "
               "the node-to-node contact assumes small sliding")
        if self.spec["slip_check"] == "error":
            raise RunError(msg + " (slip_check = \"warn\" to go on)",
                           {"interface": int(self.index[j]), "t": t})
        if not self.warned:
            self.warned = True
            warnings.warn(msg, stacklevel=2)

    def springs(self, omega2_pairs, pair_node):
        """The tool springs' ω² and nodes with the ply pairs' appended (each pair's
        two-body ω² at both its nodes): what mass scaling must bring to the target."""
        if not self.n_pairs:
            return omega2_pairs, pair_node
        pp = self.pp
        return (np.concatenate([omega2_pairs, pp.omega2, pp.omega2]),
                np.concatenate([pair_node, pp.lower, pp.upper]))

    # -- implicit ---------------------------------------------------------------------
    def begin_implicit(self):
        """Keep the step start's pair state (return mapping, work, restore)."""
        pp = self.pp
        self.start = {k: getattr(pp, k).copy() for k in PLY_STATE}

    def restore_implicit(self):
        for k, v in self.start.items():
            getattr(self.pp, k)[:] = v

    def implicit_forces(self, x, x0, h, fcon):
        """Pair forces at x (added to fcon) and their tangent blocks (kept in ``kc``)."""
        if self.n_pairs:
            ply_forces_implicit(x, x0, h, self.pp, self.start["traction"], fcon, self.kc)

    def stiffness(self, n_nodes):
        """The pairs' part of ∂r/∂x (3n × 3n CSR): kc on the diagonal blocks, −kc off."""
        pp = self.pp
        n = self.n_pairs
        if not n:
            return None
        a = np.arange(3)
        iu = 3 * pp.upper[:, None] + a
        il = 3 * pp.lower[:, None] + a
        rows, cols, vals = [], [], []
        for ra, ca, sgn in ((iu, iu, 1), (il, il, 1), (iu, il, -1), (il, iu, -1)):
            rows.append(np.repeat(ra, 3, axis=1).ravel())
            cols.append(np.tile(ca, (1, 3)).ravel())
            vals.append(sgn * self.kc.reshape(n, 9).ravel())
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows),
                                                     np.concatenate(cols))),
                             shape=(3 * n_nodes, 3 * n_nodes))

    def implicit_work(self, dx):
        """Contact energy increment of the load step: −Σ ½(f⁰ + f)·Δr."""
        if not self.n_pairs:
            return 0.0
        pp = self.pp
        dr = dx[pp.upper] - dx[pp.lower]
        return -float(np.sum(0.5 * (self.start["force"] + pp.force) * dr))

    # -- reports ----------------------------------------------------------------------
    def state_arrays(self):
        return [getattr(self.pp, k) for k in PLY_STATE]

    def columns(self, x):
        """history.csv columns per sliding interface k: ``plies.interface<k>.shear_force``
        (N, |Σ tangential force on the upper ply|), ``.normal_force`` (N), ``.slip_max``
        (mm) and, with a wet-dry law, ``.wet_weight`` (mean w of the touching pairs)."""
        out = {}
        if not self.n_pairs:
            return out
        pp = self.pp
        fn = np.sum(pp.force * pp.normal, axis=1)
        ft = pp.force - fn[:, None] * pp.normal
        slip = self.slip(x)
        for k in self.interfaces:
            s = self.index == k
            key = f"plies.interface{k}"
            out[f"{key}.shear_force"] = float(np.linalg.norm(ft[s].sum(axis=0)))
            out[f"{key}.normal_force"] = float(fn[s].sum())
            out[f"{key}.slip_max"] = float(slip[s].max())
            if self.band is not None:
                out[f"{key}.wet_weight"] = float(pp.wet[s].mean())
        return out

    def publish(self, registry, x, section):
        """Publish the interface fields (:data:`INTERFACE_FIELDS`) of the pairs' state."""
        if not registry.has("ply_pressure"):
            return
        pp, n = self.pp, len(x)
        pres, slip, shear = np.zeros(n), np.zeros(n), np.zeros((n, 3))
        s = self.slip(x)
        for side, sign in ((pp.upper, 1.0), (pp.lower, -1.0)):
            pres[side] = pp.pressure
            slip[side] = s
            shear[side] = sign * pp.traction
        registry.publish("ply_pressure", pres, section)
        registry.publish("ply_shear", shear, section)
        registry.publish("ply_slip", slip, section)
        if registry.has("ply_wet_weight"):
            wet = np.zeros(n)
            wet[pp.lower] = wet[pp.upper] = pp.wet
            registry.publish("ply_wet_weight", wet, section)


#: history.csv units of :meth:`PlyContact.columns`
HISTORY_UNITS = {"plies.*.shear_force": "N", "plies.*.normal_force": "N",
                 "plies.*.slip_max": "mm", "plies.*.wet_weight": "1"}


def scene_problems(scene, mesh):
    """What a scene with sliding interfaces cannot do: ``[(key, message)]``."""
    if not mesh.interfaces:
        return []
    problems = []
    cp = scene.get("coupling") or {}
    if cp.get("scheme") == "monolithic":
        problems.append(("coupling.scheme", "the monolithic scheme does not take sliding ply "
                         "interfaces (mesh.plies.interfaces = \"sliding\"): its u–p blocks "
                         "assume one node numbering for the skeleton and the resin; use "
                         "coupling.scheme = \"weak\" or \"strong\", or "
                         "mesh.plies.interfaces = \"bonded\""))
    return problems


def _is_wet_dry(spec):
    return uses_fill(spec["friction"])


def require_fields(registry, spec, section):
    """A wet-dry law reads the flow's ``fill_factor``: required when declared."""
    if _is_wet_dry(spec):
        registry.require("fill_factor", by=section)


#: the interface fields (ParaView): (name, shape, unit, description); ``ply_wet_weight``
#: only with a wet-dry law. Both nodes of a pair carry the pair's value (the shear with
#: the sign of the force on that node's ply), every other node 0.
INTERFACE_FIELDS = (
    ("ply_pressure", (), "MPa", "Contact pressure p of the sliding ply interface at the "
     "node pair (penalty, effective: the resin pressure is not in it)"),
    ("ply_shear", (3,), "MPa", "Tangential traction of the sliding ply interface on this "
     "node's ply (the pair's two nodes carry opposite values)"),
    ("ply_slip", (), "mm", "Relative tangential displacement |r_T| of the node pair of a "
     "sliding ply interface (0 at t = 0)"),
    ("ply_wet_weight", (), "1", "Wet weight w of the wet-dry interface friction at the node "
     "pair (0 dry, 1 wet; from the fill factor of the coupling step start)"),
)


def declare_fields(registry, mesh, spec, section):
    """Declare :data:`INTERFACE_FIELDS` when the mesh has sliding interfaces."""
    if not mesh.interfaces:
        return
    for name, shape, unit, doc in INTERFACE_FIELDS:
        if name != "ply_wet_weight" or _is_wet_dry(spec):
            registry.declare(name, "node", shape, unit, section, doc)


__all__ = ["HISTORY_UNITS", "INTERFACE_FIELDS", "PLIES", "PlyContact", "declare_fields",
           "require_fields", "scene_problems"]
