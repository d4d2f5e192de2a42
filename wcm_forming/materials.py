"""Membrane laws of the fabric skeleton and the per-element material tables.

Stress is the second Piola–Kirchhoff stress S from the Green–Lagrange strain E,
both in the reference material frame (fiber a, in-plane perpendicular b, stacking
normal n; components 1, 2, 3). Frame-fixed S(E) laws are objective by construction:
a rigid rotation changes neither E nor S. The transverse compaction law
(:mod:`wcm_forming.compaction`) adds its own thickness term on top of the membrane
law (see :mod:`wcm_forming.element`).

A law does not evaluate stress itself: the numba element kernel does, for one of the
*kernel kinds* in :data:`KERNEL_KINDS`. A law (built in or a plugin registered in
:data:`wcm_core.plugins.membrane_laws`) maps its own parameters onto one kind's
parameter row with ``kernel_row() -> (kind, row)`` and gives its 6×6 stiffness at
E = 0 with ``small_strain_stiffness()`` (its normal moduli scale the hourglass
stiffness). A law whose kind the kernel does not know is refused with a SceneError; a
new stress function needs a new kind in :func:`wcm_forming.element.membrane_stress`.

Laws:

- ``linear-elastic``: isotropic Saint Venant–Kirchhoff, S = λ tr(E) I + 2μE;
- ``orthotropic-elastic``: S = C : E with engineering constants in the material frame;
- ``udncf``: a documented stand-in for the UD-NCF law of Schirmaier, Dörr, Henning and
  Kärger (2017), "A macroscopic approach to simulate the forming behaviour of stitched
  unidirectional non-crimp fabrics (UD-NCF)", whose parameters are not available. Fiber
  direction S11 = E1t·E11 in tension, E1c·E11 in compression (buckling rovings;
  ``E1_transition`` = δ > 0 blends them C¹ over 0 < E11 < δ);
  perpendicular S22 = E2·E22 + E2nl·E22³ (stitching, stiffening);
  in-plane shear S12 = G12·γ + G12nl·γ³ with γ = 2E12 (shear locking); soft
  out-of-plane shear S13 = G13·γ13, S23 = G23·γ23; no 33 term (the compaction law
  carries the thickness direction). **Every default value is a placeholder to calibrate.**
- ``udncf-hyperelastic``: the draping law of :mod:`wcm_forming.ncf_law` (invariants of the
  fiber and stitching material lines, shear on the true shear angle with locking).
"""

from __future__ import annotations

import numpy as np

from wcm_core.errors import SceneError
from wcm_core.plugins import membrane_laws
from wcm_core.schema import Float, Section

KIND_LINEAR, KIND_ORTHOTROPIC, KIND_UDNCF, KIND_UDNCF_HYPERELASTIC = 0, 1, 2, 3
#: length of a parameter row of a membrane law
N_PARAMS = 12
#: the kinds the element kernel evaluates, and the layout of their parameter rows
KERNEL_KINDS = {
    KIND_LINEAR: "isotropic Saint Venant–Kirchhoff, row = (λ, μ)",
    KIND_ORTHOTROPIC: "orthotropic Saint Venant–Kirchhoff, row = (C11, C22, C33, C12, C13, "
                      "C23, G12, G13, G23)",
    KIND_UDNCF: "UD-NCF stand-in, row = (E1_tension, E1_compression, E2, E2_cubic, G12, "
                "G12_cubic, G13, G23, E1_transition)",
    KIND_UDNCF_HYPERELASTIC: "UD-NCF draping law (wcm_forming.ncf_law), row = (E1_tension, "
                             "E1_compression, E2, E2_cubic, E2_compression, G12, G12_lock, "
                             "locking angle (rad), locking width (rad), G13, G23)",
}


class MembraneLaw:
    """Base class of membrane laws.

    Parameters
    ----------
    params : dict
        The validated parameters (the class attribute ``parameters`` is their schema).
    path : str
        Scene key of the material (``materials.NAME``), for error messages.

    Notes
    -----
    Subclasses implement ``kernel_row() -> (kind, row)``: ``kind`` one of
    :data:`KERNEL_KINDS`, ``row`` :data:`N_PARAMS` floats in that kind's layout (zero-padded);
    and ``small_strain_stiffness()``, the 6×6 Voigt stiffness at E = 0.
    """

    parameters = Section({})
    kind = -1

    def __init__(self, params, path="materials"):
        self.params = dict(params)
        self.path = path

    def kernel_row(self):  # pragma: no cover - abstract
        raise NotImplementedError

    def small_strain_stiffness(self):
        """6×6 Voigt stiffness at E = 0 (order 11, 22, 33, 12, 13, 23; engineering shear)."""
        raise NotImplementedError  # pragma: no cover


@membrane_laws.register("linear-elastic")
class LinearElastic(MembraneLaw):
    """Isotropic Saint Venant–Kirchhoff (verification law)."""

    kind = KIND_LINEAR
    parameters = Section({
        "youngs_modulus": Float(1000.0, "Young's modulus E.", "MPa", gt=0),
        "poisson_ratio": Float(0.0, "Poisson's ratio ν.", "1", gt=-1.0, lt=0.5),
    })

    def lame(self):
        e, nu = self.params["youngs_modulus"], self.params["poisson_ratio"]
        return e * nu / ((1 + nu) * (1 - 2 * nu)), e / (2 * (1 + nu))

    def kernel_row(self):
        row = np.zeros(N_PARAMS)
        row[:2] = self.lame()
        return self.kind, row

    def small_strain_stiffness(self):
        lam, mu = self.lame()
        c = np.zeros((6, 6))
        c[:3, :3] = lam
        c[[0, 1, 2], [0, 1, 2]] += 2 * mu
        c[[3, 4, 5], [3, 4, 5]] = mu
        return c


@membrane_laws.register("orthotropic-elastic")
class OrthotropicElastic(MembraneLaw):
    """Orthotropic Saint Venant–Kirchhoff in the material frame (verification law)."""

    kind = KIND_ORTHOTROPIC
    parameters = Section({
        "E1": Float(1000.0, "Modulus along the fiber a.", "MPa", gt=0),
        "E2": Float(100.0, "Modulus along the in-plane perpendicular b.", "MPa", gt=0),
        "E3": Float(100.0, "Modulus along the stacking normal n.", "MPa", gt=0),
        "nu12": Float(0.0, "Poisson's ratio ν12.", "1", gt=-1, lt=1),
        "nu13": Float(0.0, "Poisson's ratio ν13.", "1", gt=-1, lt=1),
        "nu23": Float(0.0, "Poisson's ratio ν23.", "1", gt=-1, lt=1),
        "G12": Float(50.0, "Shear modulus in the a–b plane.", "MPa", gt=0),
        "G13": Float(50.0, "Shear modulus in the a–n plane.", "MPa", gt=0),
        "G23": Float(50.0, "Shear modulus in the b–n plane.", "MPa", gt=0),
    })

    def normal_stiffness(self):
        p = self.params
        e1, e2, e3 = p["E1"], p["E2"], p["E3"]
        s = np.array([[1 / e1, -p["nu12"] / e1, -p["nu13"] / e1],
                      [-p["nu12"] / e1, 1 / e2, -p["nu23"] / e2],
                      [-p["nu13"] / e1, -p["nu23"] / e2, 1 / e3]])
        if np.any(np.linalg.eigvalsh(s) <= 0):
            raise SceneError([(f"{self.path}.membrane", "orthotropic constants are not "
                               "positive definite (check the Poisson's ratios against "
                               "ν_ij² < E_i/E_j)")])
        return np.linalg.inv(s)

    def kernel_row(self):
        c = self.normal_stiffness()
        p = self.params
        row = np.zeros(N_PARAMS)
        row[:9] = [c[0, 0], c[1, 1], c[2, 2], c[0, 1], c[0, 2], c[1, 2], p["G12"], p["G13"],
                   p["G23"]]
        return self.kind, row

    def small_strain_stiffness(self):
        c = np.zeros((6, 6))
        c[:3, :3] = self.normal_stiffness()
        p = self.params
        c[3, 3], c[4, 4], c[5, 5] = p["G12"], p["G13"], p["G23"]
        return c


@membrane_laws.register("udncf")
class UDNCF(MembraneLaw):
    """UD non-crimp fabric: stiff fiber tension, soft compression, soft nonlinear rest.

    Placeholder defaults (to calibrate against bias-extension, picture-frame and
    tensile tests of the actual fabric): fiber tension 2·10⁴ MPa (about 10 % of a
    carbon fiber modulus times φ, for a dry bundle that straightens first), fiber
    compression 10 MPa, perpendicular 1 MPa (soft: only the stitching holds the rovings
    together across the fibers), in-plane shear 0.2 MPa, out-of-plane shear 0.05 MPa.
    """

    kind = KIND_UDNCF
    parameters = Section({
        "E1_tension": Float(2.0e4, "Fiber direction, tension (placeholder).", "MPa", gt=0),
        "E1_compression": Float(10.0, "Fiber direction, compression: rovings buckle "
                                "(placeholder).", "MPa", gt=0),
        "E2": Float(1.0, "In-plane perpendicular, initial (placeholder).", "MPa", gt=0),
        "E2_cubic": Float(50.0, "Perpendicular cubic stiffening: S22 = E2·E + E2_cubic·E³ "
                          "(placeholder).", "MPa", ge=0),
        "G12": Float(0.2, "In-plane shear, initial (placeholder).", "MPa", gt=0),
        "G12_cubic": Float(5.0, "In-plane shear locking: S12 = G12·γ + G12_cubic·γ³ "
                           "(placeholder).", "MPa", ge=0),
        "G13": Float(0.05, "Out-of-plane shear a–n (placeholder).", "MPa", gt=0),
        "G23": Float(0.05, "Out-of-plane shear b–n (placeholder).", "MPa", gt=0),
        "E1_transition": Float(0.0, "Fiber strain over which the fiber modulus blends from "
                               "compression to tension (C¹ cubic on 0 < E11 < width, the "
                               "law exact outside); 0: the sharp switch at E11 = 0, on "
                               "which an implicit Newton at fiber strains below ~1e-7 "
                               "converges only linearly.", "1", ge=0),
    })

    def kernel_row(self):
        p = self.params
        row = np.zeros(N_PARAMS)
        row[:9] = [p["E1_tension"], p["E1_compression"], p["E2"], p["E2_cubic"], p["G12"],
                   p["G12_cubic"], p["G13"], p["G23"], p["E1_transition"]]
        return self.kind, row

    def small_strain_stiffness(self):
        p = self.params
        return np.diag([p["E1_tension"], p["E2"], 0.0, p["G12"], p["G13"], p["G23"]])


def make_membrane_law(spec, path):
    """Build the membrane law of ``spec`` (a validated ``membrane`` table) and check it.

    Parameters
    ----------
    spec : dict
        ``{"law": name, **parameters}``.
    path : str
        Scene key of the material, ``materials.NAME``.

    Raises
    ------
    SceneError
        At ``materials.NAME.membrane.law`` when the law does not give a kernel row of a
        kind the element kernel evaluates (:data:`KERNEL_KINDS`).
    """
    cls = membrane_laws.get(spec["law"])
    law = cls({k: v for k, v in spec.items() if k != "law"}, path)
    key = f"{path}.membrane.law"
    kinds = "; ".join(f"{k}: {v}" for k, v in KERNEL_KINDS.items())
    if not callable(getattr(law, "kernel_row", None)):
        raise SceneError([(key, f"membrane law '{spec['law']}' has no kernel_row(); a law "
                                f"maps its parameters onto a kernel kind ({kinds})")])
    kind, row = law.kernel_row()
    row = np.asarray(row, dtype=float)
    if not (isinstance(kind, int | np.integer) and int(kind) in KERNEL_KINDS):
        raise SceneError([(key, f"membrane law '{spec['law']}' asks for kernel kind "
                                f"{kind!r}, which the element kernel does not evaluate; "
                                f"kernel kinds: {kinds}")])
    if row.shape != (N_PARAMS,) or not np.all(np.isfinite(row)):
        raise SceneError([(key, f"membrane law '{spec['law']}' gives a kernel row of shape "
                                f"{row.shape} (expected {N_PARAMS} finite values, zero-padded, "
                                f"in the layout of kind {int(kind)}: "
                                f"{KERNEL_KINDS[int(kind)]})")])
    return law
