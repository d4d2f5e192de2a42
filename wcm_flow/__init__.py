"""wcm_flow: resin flow through the fiber stack (Darcy, FE/CV fill factor).

Importing the package registers the ``[flow]`` submodel and the permeability laws
``constant``, ``exponential``, ``kozeny-carman`` and ``gebart``.

Modules: :mod:`~wcm_flow.schema` (the ``[flow]`` section and its checks),
:mod:`~wcm_flow.permeability` (laws, tensors in the material frame),
:mod:`~wcm_flow.assembly` (Darcy operator on the current geometry),
:mod:`~wcm_flow.inlets` (vents, inlets and their boundary data),
:mod:`~wcm_flow.pressure` (the pressure solve of a sub-step, coupling terms),
:mod:`~wcm_flow.solver` (direct and AMG-CG), :mod:`~wcm_flow.krylov` (the CG kernel),
:mod:`~wcm_flow.fill` (fill-step limit, front limiter, front probes),
:mod:`~wcm_flow.resin` (resin volumes and balance), :mod:`~wcm_flow.submodel` (the
submodel).
"""

from .permeability import (
    ConstantLaw,
    ExponentialLaw,
    GebartLaw,
    KozenyCarmanLaw,
    permeability_tensors,
)
from .submodel import FlowSubmodel

__all__ = ["ConstantLaw", "ExponentialLaw", "FlowSubmodel", "GebartLaw", "KozenyCarmanLaw",
           "permeability_tensors"]
