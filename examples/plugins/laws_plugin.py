"""A research code's forming laws: a membrane law and a friction law from outside wcm.

Both map their own parameters onto what wcm's kernels evaluate (docs/extending.md):

- ``transversely-isotropic``: a membrane law with five engineering constants of a
  fabric that is isotropic in the plane normal to the fibers (the usual idealisation of
  a UD ply). It is an orthotropic Saint Venant–Kirchhoff law with E2 = E3, ν12 = ν13,
  G12 = G13 and G23 = E2 / (2 (1 + ν23)), so it runs on the kernel's orthotropic kind.
- ``tresca``: shear friction against the tool, |t_T| ≤ min(μ p, τ0). Without a
  coefficient it is the pressure-independent Tresca law |t_T| ≤ τ0 used for
  resin-lubricated contacts, where a film of sheared resin carries a shear stress that
  does not grow with the contact pressure; with one, Coulomb friction up to τ0.

tests/test_extending.py runs scenes with both and checks them against the laws.
"""

import math

from wcm_core import friction_laws, membrane_laws
from wcm_core.schema import Float, Section
from wcm_forming.materials import KIND_ORTHOTROPIC, MembraneLaw, OrthotropicElastic


@membrane_laws.register("transversely-isotropic")
class TransverselyIsotropic(MembraneLaw):
    """Saint Venant–Kirchhoff, isotropic in the b–n plane normal to the fiber a."""

    kind = KIND_ORTHOTROPIC
    parameters = Section({
        "E_fiber": Float(doc="Modulus along the fiber a.", units="MPa", gt=0),
        "E_transverse": Float(doc="Modulus normal to the fiber (b and n).", units="MPa", gt=0),
        "nu_fiber": Float(0.0, "Poisson's ratio ν12 = ν13 (strain normal to the fiber per "
                          "strain along it).", "1", gt=-1, lt=1),
        "nu_transverse": Float(0.0, "Poisson's ratio ν23 in the transverse plane.", "1",
                               gt=-1, lt=1),
        "G_fiber": Float(doc="Shear modulus G12 = G13 of the planes containing the fiber.",
                         units="MPa", gt=0),
    })

    def __init__(self, params, path="materials"):
        super().__init__(params, path)
        p = self.params
        self.orthotropic = OrthotropicElastic({
            "E1": p["E_fiber"], "E2": p["E_transverse"], "E3": p["E_transverse"],
            "nu12": p["nu_fiber"], "nu13": p["nu_fiber"], "nu23": p["nu_transverse"],
            "G12": p["G_fiber"], "G13": p["G_fiber"],
            "G23": p["E_transverse"] / (2.0 * (1.0 + p["nu_transverse"])),
        }, path)

    def kernel_row(self):
        return self.orthotropic.kernel_row()

    def small_strain_stiffness(self):
        return self.orthotropic.small_strain_stiffness()


@friction_laws.register("tresca")
class Tresca:
    """|t_T| ≤ min(μ p, τ0); no coefficient: pressure-independent shear friction τ0."""

    parameters = Section({
        "shear_strength": Float(doc="Shear stress τ0 the contact carries when it slides.",
                                units="MPa", gt=0),
        "coefficient": Float(None, "Coulomb coefficient μ below τ0; absent: none (Tresca).",
                             "1", ge=0),
        "stiffness_ratio": Float(1.0, "Stick stiffness relative to the normal penalty.", "1",
                                 gt=0),
    })

    def __init__(self, params):
        # the kernel's family: μ = ∞ makes min(μ p, τ_max) = τ_max wherever p > 0
        mu = params["coefficient"]
        self.coefficient = math.inf if mu is None else mu
        self.tau_max = params["shear_strength"]
        self.stiffness_ratio = params["stiffness_ratio"]
