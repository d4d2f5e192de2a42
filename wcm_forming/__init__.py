"""wcm_forming: solid mechanics of the fabric skeleton (explicit or implicit quasi-static).

Importing the package registers the ``forming`` submodel, the membrane laws
(``linear-elastic``, ``orthotropic-elastic``, ``udncf``, ``udncf-hyperelastic``), the
compaction laws
(``kit-exponential``, ``power-law``, ``table``) and the friction laws (``coulomb``,
``frictionless``). Other packages use :class:`FormingSubmodel` only through the
submodel protocol and :class:`wcm_core.protocols.ImplicitSkeleton`. See
:mod:`wcm_forming.element` for the element and the stable step,
:mod:`wcm_forming.explicit` and :mod:`wcm_forming.implicit` for the integrators,
:mod:`wcm_forming.contact` for tools and :mod:`wcm_forming.state` for the named state
of the kernels.
"""

from . import compaction, contact, materials, ncf_law  # noqa: F401  (register the laws)
from .submodel import FormingSubmodel

__all__ = ["FormingSubmodel"]
