"""wcm_core: registry, submodel protocol, meshes, scenes, time loop, outputs and CLI.

>>> import wcm_core
>>> callable(wcm_core.run)
True
"""

# isort: off
# first: sets the thread variables that numpy, numba and libgomp read once, when they load
from . import threads  # noqa: F401
# isort: on
from . import motion  # noqa: F401  (registers the [motion] submodel)
from .driver import CouplingScheme, RunResult, Simulation, declare_core_fields, run
from .errors import MeshError, PluginError, RegistryError, RunError, SceneError, WcmError
from .mesh import Mesh, stack_mesh
from .meshfile import read_mesh, write_vtu
from .plugins import (
    compaction_laws,
    coupling_schemes,
    friction_laws,
    membrane_laws,
    permeability_laws,
    submodels,
)
from .registry import FieldRegistry, FieldSpec
from .scene import Scene, load_scene, reference_markdown
from .submodel import Submodel, register_submodel

__version__ = "0.1.0"

__all__ = [
    "CouplingScheme", "FieldRegistry", "FieldSpec", "Mesh", "MeshError", "PluginError",
    "RegistryError", "RunError", "RunResult", "Scene", "SceneError", "Simulation", "Submodel",
    "WcmError", "compaction_laws", "coupling_schemes", "declare_core_fields", "friction_laws",
    "load_scene",
    "membrane_laws", "permeability_laws", "read_mesh", "reference_markdown",
    "register_submodel", "run", "stack_mesh", "submodels", "write_vtu",
]
