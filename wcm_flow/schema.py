"""The ``[flow]`` scene section: its keys, their checks and the mesh-dependent checks.

:data:`SCHEMA` is the validated table the submodel receives; :func:`scene_problems` adds
the checks that need the mesh (empty regions, a saturated part the resin cannot leave).
"""

from __future__ import annotations

import numpy as np

from wcm_core.plugins import permeability_laws
from wcm_core.schema import (
    REQUIRED,
    Choice,
    Float,
    History,
    Int,
    Named,
    Region,
    Regions,
    Section,
    SectionList,
    Str,
    Vector,
)

from . import film_model as _film
from . import solver as _solver


def _inlet_check(v, path):
    if (v["pressure"] is None) == (v["flow_rate"] is None):
        return [(path, "give exactly one of 'pressure' or 'flow_rate'")]
    return []


INLET = Section({
    "region": Region(doc="Region (face, node set or element set) where resin enters."),
    "pressure": History(1, None, "Prescribed resin pressure (constant or [[t, p], ...]).",
                        "MPa"),
    "flow_rate": History(1, None, "Prescribed total volume flow rate into the region "
                         "(constant or [[t, Q], ...]); spread over the region's boundary "
                         "faces by area, or over its nodes by volume for interior sets.",
                         "mm^3/s"),
}, "An inlet.", check=_inlet_check)

FRONT_PROBE = Section({
    "name": Str(doc="Column name in history.csv: flow.front.NAME."),
    "start": Vector(3, doc="Start point (reference geometry).", units="mm"),
    "end": Vector(3, doc="End point (reference geometry).", units="mm"),
    "n": Int(201, "Samples along the line.", ge=2),
})

SCHEMA = Section({
    "viscosity": Float(REQUIRED, "Resin viscosity μ (100 mPa·s = 1e-7 MPa·s).", "MPa·s",
                       gt=0),
    "resin_density": Float(1.1e-9, "Resin density ρ_f (gravity term only).", "t/mm^3", gt=0),
    "permeability": Named(permeability_laws, "exponential", "Permeability law K(φ) in the "
                          "material frame: \"constant\", \"exponential\" (UD-NCF fit, "
                          "default), \"kozeny-carman\", \"gebart\"."),
    "vents": Regions([], "Regions at p = 0 where resin leaves the part (outlets, vents)."),
    "inlets": SectionList(INLET, "Inlets with prescribed pressure or flow rate."),
    "initial_fill": Regions([], "Regions filled with resin at t = 0 (\"all\": saturated)."),
    "source": Choice(("pore_volume_change", "volume_rate"), "pore_volume_change",
                     "Skeleton source term: the change of the nodal pore volumes over the "
                     "coupling step (conserves resin to round-off), or the registry field "
                     "'volume_rate' (instantaneous ∫ N_a div v_s dv)."),
    "fill_tolerance": Float(1e-9, "A control volume with R ≥ (1 - tol) P counts as filled.",
                            "1", gt=0, lt=1e-3),
    "max_substeps": Int(1_000_000, "Stop with an error after this many fill sub-steps in "
                        "one coupling step.", ge=1),
    "solver": _solver.SCHEMA,
    "front_probes": SectionList(FRONT_PROBE, "Lines along which the flow-front position "
                                "is reported (history.csv)."),
    "film": _film.SCHEMA,
}, "Resin flow (Darcy) and filling. Present: the flow submodel runs.")


def initially_filled(params, mesh):
    """Nodes filled with resin at t = 0 (``initial_fill``), a boolean mask (n,).

    Parameters
    ----------
    params : dict
        The validated ``[flow]`` table.
    mesh : wcm_core.Mesh

    Returns
    -------
    ndarray of bool
    """
    mask = np.zeros(mesh.n_nodes, dtype=bool)
    for name in params["initial_fill"]:
        mask[mesh.region_nodes(name)] = True
    return mask


def scene_problems(params, mesh):
    """Checks of the ``[flow]`` table that need the mesh.

    Parameters
    ----------
    params : dict
        The validated ``[flow]`` table.
    mesh : wcm_core.Mesh

    Returns
    -------
    list of (str, str)
        ``(key, message)`` per problem: an empty vent, inlet or initial-fill region, or a
        saturated part without vent and pressure inlet (its pressure is undetermined).
    """
    problems = []
    for i, name in enumerate(params["vents"]):
        if mesh.has_region(name) and mesh.region_nodes(name).size == 0:
            problems.append((f"flow.vents[{i}]", f"vent region '{name}' has no nodes"))
    for i, inlet in enumerate(params["inlets"]):
        name = inlet["region"]
        if mesh.has_region(name) and mesh.region_nodes(name).size == 0:
            problems.append((f"flow.inlets[{i}].region",
                             f"inlet region '{name}' has no nodes"))
    for i, name in enumerate(params["initial_fill"]):
        if mesh.has_region(name) and mesh.region_nodes(name).size == 0:
            problems.append((f"flow.initial_fill[{i}]", f"region '{name}' has no nodes"))
    film = params.get("film")
    if film is not None:
        problems += _film.scene_problems(film, mesh)
        if params["source"] == "volume_rate":
            problems.append(("flow.source", "flow.film needs source = "
                             "\"pore_volume_change\" (the film's ∂h/∂t is a change of the "
                             "film nodes' volumes, not in 'volume_rate')"))
    if problems:
        return problems
    pressure_inlets = [i for i in params["inlets"] if i["pressure"] is not None]
    if initially_filled(params, mesh).all() and not params["vents"] and not pressure_inlets:
        problems.append(("flow.vents", "the part is saturated (initial_fill covers every "
                         "node) and has no vent and no pressure inlet: incompressible "
                         "resin cannot move and the pressure is undetermined (singular); "
                         "add a vent region or a pressure inlet"))
    return problems
