"""Friction laws between the stack and the rigid tools, and their kernel contract.

Both contact kernels (explicit :func:`wcm_forming.explicit.contact_forces`, implicit
:func:`wcm_forming.implicit.contact_forces`) evaluate one family, a regularised
Coulomb–Tresca law: the tangential traction grows with the relative slip at the stick
stiffness k_t = ``stiffness_ratio`` × the normal penalty, and is returned to

    |t_T| ≤ min(μ p, τ_max)

(p the contact pressure). A friction law is a class registered in
:data:`wcm_core.plugins.friction_laws`; its instance, built from the validated
parameters, *is* a point of that family. The contract, checked when a scene is read:

- ``coefficient`` μ: a float ≥ 0, ``inf`` allowed (then τ_max bounds the traction:
  a pressure-independent Tresca law);
- ``tau_max``: a float > 0 (MPa), ``inf`` for no limit;
- ``stiffness_ratio``: a finite float > 0;
- not both μ and τ_max infinite (that would be a glued contact without a limit).

A law whose parameters come from something else (a temperature, a resin state) computes
the three numbers in its constructor. A law that cannot be written in this family needs
its own kernel branch.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from wcm_core.errors import SceneError
from wcm_core.plugins import friction_laws
from wcm_core.schema import Float, Section

#: the attributes every friction law provides to the kernels
KERNEL_PARAMETERS = ("coefficient", "tau_max", "stiffness_ratio")


@friction_laws.register("coulomb")
class Coulomb:
    """Coulomb friction with a maximal shear stress, |t_T| ≤ min(μ_f p, τ_max) (Abaqus TAUMAX).

    Elastic-slip regularisation: the tangential traction grows with the slip at
    k_t = ``stiffness_ratio`` × the normal penalty until it reaches the limit, so the
    elastic (reversible) slip is |t_T|/k_t; beyond it the node slides.
    """

    parameters = Section({
        "coefficient": Float(0.2, "Friction coefficient μ_f.", "1", ge=0),
        "tau_max": Float(None, "Maximal shear stress τ_max; absent: no limit.", "MPa", gt=0),
        "stiffness_ratio": Float(1.0, "Tangential stiffness of the elastic slip, relative to "
                                 "the normal penalty.", "1", gt=0),
    })

    def __init__(self, params):
        self.coefficient = params["coefficient"]
        self.tau_max = np.inf if params["tau_max"] is None else params["tau_max"]
        self.stiffness_ratio = params["stiffness_ratio"]


@friction_laws.register("frictionless")
class Frictionless(Coulomb):
    """No tangential traction."""

    parameters = Section({})

    def __init__(self, params):
        self.coefficient, self.tau_max, self.stiffness_ratio = 0.0, np.inf, 1.0


def contract_problems(name, law):
    """What ``law`` (an instance) breaks of the kernel contract, as a list of sentences."""
    values = {}
    for attr in KERNEL_PARAMETERS:
        v = getattr(law, attr, None)
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            return [f"friction law '{name}' must give '{attr}' as a number, got {v!r}"]
        values[attr] = float(v)
    mu, tau, ratio = values["coefficient"], values["tau_max"], values["stiffness_ratio"]
    bad = []
    if not mu >= 0.0:
        bad.append(f"coefficient μ = {mu!r} (need ≥ 0, inf allowed)")
    if not tau > 0.0:
        bad.append(f"tau_max = {tau!r} (need > 0, inf: no limit)")
    if not (ratio > 0.0 and math.isfinite(ratio)):
        bad.append(f"stiffness_ratio = {ratio!r} (need finite > 0)")
    if math.isinf(mu) and math.isinf(tau):
        bad.append("both μ and tau_max infinite (no limit at all)")
    if bad:
        return [f"friction law '{name}' gives " + "; ".join(bad)]
    return []


def _check(name, cls, params, path):
    """Scene-time contract check (installed on :data:`friction_laws`)."""
    key = f"{path}.law"
    try:
        law = cls(params)
    except SceneError as exc:
        return list(exc.problems)
    except Exception as exc:  # a plugin's constructor failing is a bad law, not a crash
        return [(key, f"friction law '{name}' could not be built from its parameters: "
                      f"{type(exc).__name__}: {exc}")]
    return [(key, m + _FAMILY) for m in contract_problems(name, law)]


_FAMILY = (". A friction law gives the kernel's regularised Coulomb–Tresca family "
           "|t_T| ≤ min(μ p, τ_max): attributes coefficient (μ ≥ 0), tau_max (> 0, inf: none) "
           "and stiffness_ratio (> 0)")

friction_laws.set_contract(_check)


def make_friction(spec, path="tools.friction"):
    """Build the friction law of ``spec`` (``{"law": name, **parameters}``, validated).

    Raises
    ------
    SceneError
        At ``path.law`` when the law breaks the kernel contract (module docstring).
    """
    cls = friction_laws.get(spec["law"])
    params = {k: v for k, v in spec.items() if k != "law"}
    law = cls(params)
    problems = contract_problems(spec["law"], law)
    if problems:
        raise SceneError([(f"{path}.law", problems[0] + _FAMILY)])
    return law
