"""wcm_coupling: coupling schemes (weak, strong), accelerators and the Terzaghi force transfer.

Importing the package registers the schemes ``weak`` and ``strong`` and the relaxations
``constant``, ``aitken`` and ``iqn-ils``.
"""

from . import schemes  # noqa: F401  (registers the schemes)
from .accelerators import relaxations
from .fluid_force import force_split, nodal_fluid_force

__all__ = ["force_split", "nodal_fluid_force", "relaxations"]
