"""wcm_coupling: coupling schemes (weak, strong, monolithic), accelerators and the
Terzaghi force transfer.

Importing the package registers the schemes ``weak``, ``strong`` and ``monolithic`` and
the relaxations ``constant``, ``aitken`` and ``iqn-ils``. A new scheme subclasses
:class:`TwoWayCoupling` (docs/coupling.md, "Adding a coupling scheme").
"""

from . import monolithic, strong, weak  # noqa: F401  (register the schemes)
from .accelerators import relaxations
from .base import CoupledPair, TwoWayCoupling
from .fluid_force import force_split, nodal_fluid_force

__all__ = ["CoupledPair", "TwoWayCoupling", "force_split", "nodal_fluid_force",
           "relaxations"]
