"""wcm_coupling: coupling schemes (weak, strong, monolithic), accelerators and the
Terzaghi force transfer.

Importing the package registers the schemes ``weak``, ``strong`` and ``monolithic`` and
the relaxations ``constant``, ``aitken`` and ``iqn-ils``.
"""

from . import monolithic, schemes  # noqa: F401  (register the schemes)
from .accelerators import relaxations
from .fluid_force import force_split, nodal_fluid_force

__all__ = ["force_split", "nodal_fluid_force", "relaxations"]
