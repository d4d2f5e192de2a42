"""wcm_forming: explicit solid mechanics of the fabric skeleton.

Importing the package registers the ``forming`` submodel, the membrane laws
(``linear-elastic``, ``orthotropic-elastic``, ``udncf``), the compaction laws
(``kit-exponential``, ``power-law``, ``table``) and the friction laws (``coulomb``,
``frictionless``). See :mod:`wcm_forming.element` for the element and the stable step,
:mod:`wcm_forming.explicit` for the integrator and :mod:`wcm_forming.contact` for tools.
"""

from . import compaction, contact, materials  # noqa: F401  (register the laws)
from .submodel import FormingSubmodel

__all__ = ["FormingSubmodel"]
