"""The field table (docs/fields.md), generated from the registry declarations.

Which fields exist depends on the scene (gravity, a force-controlled tool, fixed-stress
stabilisation ...) and on where in its set-up a submodel or coupling scheme declares
them. So the table is not read from the code: a few small representative scenes are
built as a :class:`~wcm_core.driver.Simulation` (no output directory, meshes of a few
elements) and every field their registries declare is listed, with its location,
shape, units, owner and description. A per-entity size that follows the scene (one row
per tool) is found by building the scene again with one tool more, and is shown by name
(``n_tools``).

``wcm reference --fields`` prints the page; ``tests/test_fields_doc.py`` fails when the
committed docs/fields.md is not current.
"""

from __future__ import annotations

from dataclasses import dataclass

_NO_OUTPUT = {"vtu": False, "plots": False}
_PINS = [{"region": "left", "pin": ["x"]}, {"region": "right", "pin": ["x"]},
         {"region": "front", "pin": ["y"]}, {"region": "back", "pin": ["y"]}]


def _stack(n_tools, elements=(2, 1), plies=2):
    """Forming input of a small UD-NCF stack between a punch and ``n_tools - 1`` more tools."""
    tools = [{"name": "punch", "side": "top", "velocity": [0.0, 0.0, -0.05]},
             {"name": "plate", "side": "bottom"}]
    extra = [{"name": f"side_{i}", "side": side}
             for i, side in enumerate(("left", "right", "front", "back"))]
    return {
        "time": {"end": 0.1, "step": 0.05},
        "mesh": {"size": [2.0, 1.0], "elements": list(elements),
                 "plies": {"count": plies, "thickness": 0.4}},
        "preform": {"fiber_volume_content": 0.42},
        "materials": {"ncf": {"membrane": {"law": "udncf"},
                              "compaction": {"law": "kit-exponential", "phi_ref": 0.12}}},
        "tools": (tools + extra)[:n_tools],
        "output": _NO_OUTPUT,
    }


def _wet(scene):
    scene["flow"] = {"viscosity": 1e-7, "permeability": {"law": "exponential"},
                     "initial_fill": ["all"], "vents": ["right"]}
    return scene


def strong_scene(n_tools=2):
    """Explicit forming + flow, strong coupling with fixed-stress and pressure
    stabilisation, under gravity.

    Parameters
    ----------
    n_tools : int
        Number of tools (punch, plate, then side tools).

    Returns
    -------
    dict
        A scene as :func:`wcm_core.load_scene` takes it.
    """
    scene = _wet(_stack(n_tools))
    scene["scene"] = {"name": "fields_strong"}
    scene["gravity"] = {"acceleration": [0.0, 0.0, -9810.0]}
    scene["boundary"] = [{"region": "left", "pin": ["x"]}]
    scene["forming"] = {"mass_scaling": {"type": "selective", "target_dt": 2e-5},
                        "damping": 200.0}
    scene["coupling"] = {"scheme": "strong", "pressure_stabilisation": 1.0,
                         "subiterations": {"relaxation": "iqn-ils", "fixed_stress": 1.0}}
    return scene


def monolithic_scene(n_tools=2):
    """Implicit forming + flow, monolithic coupling, a force-controlled press.

    Parameters
    ----------
    n_tools : int
        Number of tools (the press first).

    Returns
    -------
    dict
        A scene as :func:`wcm_core.load_scene` takes it.
    """
    scene = _wet(_stack(n_tools))
    scene["scene"] = {"name": "fields_monolithic"}
    del scene["tools"][0]["velocity"]
    scene["tools"][0].update({"force": 0.002, "mass": 1e-6})
    scene["boundary"] = _PINS
    scene["forming"] = {"integrator": "implicit"}
    scene["coupling"] = {"scheme": "monolithic"}
    return scene


def motion_scene(n_tools=2):
    """Prescribed closing ([motion]) + flow with a superficial film ([flow.film]): the
    flow on a moving mesh without forming.

    Parameters
    ----------
    n_tools : int
        Number of tools: unused, the scene has none (the builders share one signature).

    Returns
    -------
    dict
        A scene as :func:`wcm_core.load_scene` takes it.
    """
    del n_tools
    scene = _wet({"time": {"end": 0.1, "step": 0.05},
                  "mesh": {"size": [2.0, 1.0], "elements": [2, 1],
                           "plies": {"count": 1, "thickness": 1.0}},
                  "preform": {"fiber_volume_content": 0.42}, "output": _NO_OUTPUT})
    scene["scene"] = {"name": "fields_motion"}
    scene["motion"] = {"closing_velocity": 0.05}
    scene["flow"]["film"] = {"gap": 0.5}     # a resin film on the top face
    return scene


def plies_scene(n_tools=2):
    """Implicit forming with sliding ply interfaces and wet-dry friction + flow, weak
    coupling.

    Parameters
    ----------
    n_tools : int
        Number of tools (punch, plate, then side tools).

    Returns
    -------
    dict
        A scene as :func:`wcm_core.load_scene` takes it.
    """
    scene = _wet(_stack(n_tools))
    scene["scene"] = {"name": "fields_plies"}
    scene["mesh"]["plies"]["interfaces"] = "sliding"
    scene["boundary"] = _PINS
    scene["forming"] = {"integrator": "implicit", "plies": {"friction": {
        "law": "wet-dry", "band": [0.3, 0.7], "dry": {"law": "coulomb", "coefficient": 0.3},
        "wet": {"law": "viscous", "coefficient": 0.1, "viscosity": 1e-7}}}}
    scene["coupling"] = {"scheme": "weak"}
    return scene


#: the representative scenes, in the order their owners are listed
SCENES = (strong_scene, monolithic_scene, motion_scene, plies_scene)


@dataclass
class FieldRow:
    """One row of the field table: a field as the representative scenes declare it.

    Attributes
    ----------
    name : str
    location : str
        ``node``, ``element``, ``qp`` or ``global``.
    shape : str
        Per-entity shape as written in the table, e.g. ``(3,)``, ``(n_tools, 3)``.
    units, doc : str
    owners : list of str
        Every owner that declares it in some scene (``forming`` and ``motion`` both
        provide the kinematics).
    scenes : list of str
        Names of the representative scenes that declare it.
    """

    name: str
    location: str
    shape: str
    units: str
    doc: str
    owners: list
    scenes: list


def _declared(build, n_tools):
    """(scene name, {field: FieldSpec}) of the scene ``build(n_tools)`` once built."""
    from .driver import Simulation

    sim = Simulation(build(n_tools))
    try:
        return sim.scene["scene"]["name"], {s.name: s for s in sim.registry.specs()}
    finally:
        sim.close()


def _shape(spec, other, n_tools):
    """The shape of ``spec``, with a size that changed with the tool count by its name."""
    if spec.location == "qp":
        head = f"{spec.n_qp} qp × "
    else:
        head = ""
    dims = [str(d) for d in spec.shape]
    if other is not None and len(other.shape) == len(spec.shape):
        dims = ["n_tools" if a != b and a == n_tools else str(a)
                for a, b in zip(spec.shape, other.shape)]
    return head + ("()" if not dims else "(" + ", ".join(dims) + (",)" if len(dims) == 1
                                                                  else ")"))


def collect_fields(scenes=SCENES, n_tools=2):
    """Every field the given scenes declare, merged by name.

    Parameters
    ----------
    scenes : sequence of callables
        Scene builders ``build(n_tools) -> dict``. A scene that declares a size equal
        to ``n_tools`` is built again with one tool more to tell whether it follows the
        tool count.
    n_tools : int
        Tools in the scenes; not 3, the size of vectors.

    Returns
    -------
    list of FieldRow
        Sorted by owner (``core`` first, in the order the scenes declare them) and name.
    """
    rows: dict[str, FieldRow] = {}
    owner_order = ["core"]
    for build in scenes:
        name, specs = _declared(build, n_tools)
        # a size equal to the tool count may follow it: build once more to tell
        more = {}
        if any(n_tools in spec.shape for spec in specs.values()):
            _, more = _declared(build, n_tools + 1)
        for spec in specs.values():
            if spec.owner not in owner_order:
                owner_order.append(spec.owner)
            shape = _shape(spec, more.get(spec.name), n_tools)
            row = rows.get(spec.name)
            if row is None:
                rows[spec.name] = FieldRow(spec.name, spec.location, shape, spec.units,
                                           spec.doc, [spec.owner], [name])
                continue
            if spec.owner not in row.owners:
                row.owners.append(spec.owner)
                # another owner's declaration: show where it differs
                for attr, value in (("location", spec.location), ("shape", shape),
                                    ("units", spec.units)):
                    if value not in getattr(row, attr).split(" / "):
                        setattr(row, attr, f"{getattr(row, attr)} / {value} ({spec.owner})")
            if name not in row.scenes:
                row.scenes.append(name)
    return sorted(rows.values(), key=lambda r: (owner_order.index(r.owners[0]), r.name))


def _cell(text):
    return text.replace("|", "\\|")


def fields_markdown(rows=None):
    """The page docs/fields.md: the table of every field of the representative scenes."""
    rows = collect_fields() if rows is None else rows
    lines = [
        "# Fields",
        "",
        "Generated from the registry declarations by `wcm reference --fields` — do not "
        "edit by hand.",
        "Every field that the scenes below declare (a field exists only in scenes that "
        "need it:",
        "`gravity` with `[gravity]`, the stabilisation fields with the strong or "
        "monolithic coupling's",
        "stabilisation, `tool_fluid_force` with a force-controlled tool). Submodels "
        "exchange data",
        "through these fields; a coupling scheme also calls the protocol methods of",
        "[architecture.md](architecture.md). Read any field between steps with "
        "`sim.registry.read(name)`,",
        "sample it with `[[output.probes]]`; node and element fields are written to the "
        "ParaView files.",
        "",
        "Scenes (built by `wcm_core.fields_doc`):",
        "",
    ]
    for build in SCENES:
        summary = build.__doc__.split("\n\n")[0]
        lines.append(f"- `{build.__name__}`: {' '.join(summary.split())}")
    lines += ["", "| field | location | shape | units | owner | meaning |",
              "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| `{r.name}` | {r.location} | {r.shape} | {_cell(r.units)} | "
                     f"{' or '.join(r.owners)} | {_cell(r.doc)} |")
    return "\n".join(lines) + "\n"


__all__ = ["SCENES", "FieldRow", "collect_fields", "fields_markdown", "monolithic_scene",
           "motion_scene", "plies_scene", "strong_scene"]
