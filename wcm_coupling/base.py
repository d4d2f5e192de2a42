"""The common ground of the coupling schemes: which submodel is the skeleton and which the
resin flow, where the resin presses on something outside the skeleton, and the fields
and history columns every scheme publishes.

- :class:`CoupledPair`: the skeleton (owner of the registry field ``coordinates``), the
  flow (owner of ``pressure``) and the other active submodels.
- :class:`TwoWayCoupling`: the public base class of ``weak``, ``strong`` and
  ``monolithic``, and of a scheme a research code adds (docs/coupling.md, "Adding a
  coupling scheme").

What crosses between the two sides is decided here and in the schemes, never in forming
or flow: the fields of the registry, the submodel methods ``advance``, ``snapshot`` and
``restore``, and for the monolithic scheme the protocols of :mod:`wcm_core.protocols`.
"""

from __future__ import annotations

import sys
import warnings
from typing import Any, Generic, NamedTuple, Protocol

import numpy as np

from wcm_core import hexgeom
from wcm_core.driver import CouplingScheme
from wcm_core.errors import SceneError
from wcm_core.protocols import ImplicitSkeleton, SaturatedFlow, Skeleton
from wcm_core.schema import Choice

from . import regime
from .fluid_force import face_pressure_force, force_split, nodal_fluid_force
from .reactions import REACTION_UNITS, region_reactions

#: smallest axis modulus of the pressure stabilisation, relative to the element's stiffest
STABILISATION_FLOOR = 1e-3

_DN0 = hexgeom.shape_gradients(np.zeros(3))   # dN/dξ at the element centre (8, 3)


#: ``coupling.time_scheme``: the time discretisation of the resin balance; a scheme
#: without ``time_schemes = ("backward-euler", "bdf2")`` refuses "bdf2" in its set-up
TIME_SCHEME = Choice(("backward-euler", "bdf2"), "backward-euler", "Time discretisation of "
                     "the resin balance (the skeleton is quasi-static): backward Euler (first "
                     "order) or the step-size-variable BDF2 (second order; only coupling."
                     "scheme = \"monolithic\"; its first step, steps after a restart and "
                     "steps that start with an open flow front are backward Euler; "
                     "docs/coupling.md).")


class RegimeWarning(UserWarning):
    """The chosen scheme or coupling step is outside the scene's valid regime."""


class CoupledPair(NamedTuple):
    """The two sides of a coupling and everything else that runs with them.

    Attributes
    ----------
    skeleton : Submodel
        The owner of ``coordinates`` (forming, or a research code's own submodel).
    flow : Submodel
        The owner of ``pressure``.
    others : list of Submodel
        The remaining active submodels; a scheme advances them after the pair.
    """

    skeleton: Any
    flow: Any
    others: list

    @classmethod
    def find(cls, submodels, registry, scheme):
        """Look the pair up by the owners of ``coordinates`` and ``pressure``.

        Parameters
        ----------
        submodels : list of Submodel
            The active submodels in run order.
        registry : wcm_core.registry.FieldRegistry
        scheme : str
            The scheme's name, for the error message.

        Raises
        ------
        SceneError
            (``coupling.scheme``) when one of the two sides is not active.
        """
        by = {m.section: m for m in submodels}

        def owner(field):
            return registry.spec(field).owner if registry.has(field) else None

        solid, fluid = owner("coordinates"), owner("pressure")
        if solid not in by or fluid not in by:
            raise SceneError([("coupling.scheme", f"'{scheme}' couples a skeleton and a flow "
                               f"submodel; active: {', '.join(by) or 'none'}")])
        skeleton, flow = by[solid], by[fluid]
        return cls(skeleton, flow, [m for m in submodels if m not in (skeleton, flow)])


def missing_members(obj, protocol):
    """Names of ``protocol`` (a :class:`typing.Protocol`) that ``obj`` does not have."""
    names = []
    for klass in reversed(protocol.__mro__):        # the base protocols' members first
        if klass in (Protocol, Generic, object):
            continue
        for name in (*vars(klass).get("__annotations__", {}), *vars(klass)):
            if not name.startswith("_") and name not in names:
                names.append(name)
    return [n for n in names if not hasattr(obj, n)]


class TwoWayCoupling(CouplingScheme):
    """Base class of the schemes between a skeleton and a resin flow.

    After :meth:`setup` the scheme knows ``skeleton``, ``flow`` and ``others``
    (:class:`CoupledPair`), the faces each tool presses on, and publishes the output
    fields ``fluid_force_buoyancy`` and ``fluid_force_drag``.

    A subclass registers itself with ``wcm_core.plugins.coupling_schemes.register(name)``
    and implements

    - ``parameters``: a :class:`wcm_core.schema.Section` of its ``[coupling]`` keys
      (``scheme`` is added by the core);
    - ``setup()``: call ``super().setup()`` first; a scheme that sends the resin's force
      back to the skeleton calls :meth:`setup_two_way` (declares ``external_force``;
      reads the scheme's keys ``immersed`` and ``pressure_stabilisation``, so declare
      them in ``parameters``) and :meth:`setup_force_controlled_tools`;
    - ``advance(t, dt)``: advance ``skeleton`` and ``flow`` (in any order, as often as
      it likes, going back with their ``snapshot``/``restore``), then every submodel of
      ``others``, then call :meth:`publish_split`; return the step taken (None: dt).

    and may override ``max_time_step``, ``diagnostics``, ``summary``, ``snapshot``,
    ``restore`` and ``close`` of :class:`wcm_core.driver.CouplingScheme`. The helpers
    :meth:`fluid_force`, :meth:`publish_stabilisation` and :meth:`tool_fluid_forces`
    compute what crosses.

    Attributes
    ----------
    params : dict
        The validated ``[coupling]`` table.
    registry, mesh, out_dir
        The field registry, the mesh and the output folder (None: write no files), set
        by the driver before :meth:`setup`.
    skeleton, flow : Submodel
        The two sides (:class:`CoupledPair`).
    others : list of Submodel
    tool_faces : dict of str to ndarray (k, 4)
        Per tool, the boundary faces of its side or region.
    immersed : ndarray (k, 4) or None
        Faces around which the stack is immersed in resin (after :meth:`setup_two_way`).
    force_tools : list of int
        Indices of the force-controlled tools (after :meth:`setup_force_controlled_tools`).
    """

    #: the ``coupling.time_scheme`` values the scheme implements
    time_schemes = ("backward-euler",)

    def setup(self):
        """Find the pair and the tool faces; declare and publish the fluid-force split."""
        ts = self.params.get("time_scheme", "backward-euler")
        if ts not in self.time_schemes:
            raise SceneError([("coupling.time_scheme", f"\"{ts}\" is implemented for "
                               f"coupling.scheme = \"monolithic\" only, not "
                               f"\"{self.params['scheme']}\" (its skeleton and flow steps "
                               f"are each backward Euler); use \"backward-euler\"")])
        pair = CoupledPair.find(self.submodels, self.registry, self.params["scheme"])
        self.skeleton, self.flow, self.others = pair
        # faces each tool presses on: the fluid part of its reaction is ∮ p n da there
        self.tool_faces = {t["name"]: self.mesh.region_faces(t["side"] or t["region"])
                           for t in self.tools()}
        self.immersed = None
        self.force_tools = []
        self.reset_densest()
        reg = self.registry
        reg.declare("fluid_force_buoyancy", "element", (3,), "N/mm^3", "coupling",
                    "Buoyancy share −φ∇p of the fluid force density (output only)")
        reg.declare("fluid_force_drag", "element", (3,), "N/mm^3", "coupling",
                    "Drag share −(1−φ)∇p of the fluid force density (output only)")
        self.publish_split()
        self.check_regime()

    def check_regime(self):
        """Consolidation numbers of the scene and the scheme's regime warnings
        (:mod:`wcm_coupling.regime`): ``regime`` (summary.json ``coupling.regime``),
        ``regime_warnings`` (summary.json ``warnings``, and one line each on stderr);
        the numbers are printed on stderr when the run writes outputs."""
        numbers = regime.scene_numbers(self)
        self.regime_warnings = regime.regime_warnings(numbers, self.params)
        self.regime = None if numbers is None else regime.jsonable(numbers)
        if numbers is not None and self.out_dir is not None:
            print(regime.format_block(numbers), file=sys.stderr)
        for w in self.regime_warnings:
            warnings.warn(w, RegimeWarning, stacklevel=3)

    def tools(self):
        """The scene's ``tools`` tables (the skeleton's scene data; [] without tools)."""
        return self.skeleton.scene.get("tools") or []

    # -- capabilities -------------------------------------------------------------------
    def require_implicit_skeleton(self, why):
        """Refuse a skeleton that cannot be solved in a Newton system of the coupling.

        Raises
        ------
        SceneError
            (``coupling.scheme``) naming ``SECTION.integrator`` when the skeleton runs
            explicitly, or the members of :class:`wcm_core.protocols.ImplicitSkeleton`
            it lacks.
        """
        sk, name = self.skeleton, self.params["scheme"]
        if isinstance(sk, Skeleton) and sk.integrator != "implicit":
            raise SceneError([("coupling.scheme", f"\"{name}\" needs {sk.section}.integrator "
                               f"= \"implicit\" ({why})")])
        if not isinstance(sk, ImplicitSkeleton):
            missing = ", ".join(missing_members(sk, ImplicitSkeleton))
            raise SceneError([("coupling.scheme", f"\"{name}\": the skeleton submodel "
                               f"'{sk.section}' does not implement "
                               f"wcm_core.protocols.ImplicitSkeleton (missing: {missing})")])

    def require_saturated_flow(self):
        """Refuse a flow without :class:`wcm_core.protocols.SaturatedFlow`.

        Raises
        ------
        SceneError
            (``coupling.scheme``) naming the missing members.
        """
        if not isinstance(self.flow, SaturatedFlow):
            missing = ", ".join(missing_members(self.flow, SaturatedFlow))
            raise SceneError([("coupling.scheme", f"\"{self.params['scheme']}\": the flow "
                               f"submodel '{self.flow.section}' does not implement "
                               f"wcm_core.protocols.SaturatedFlow (missing: {missing})")])

    # -- set-up of schemes that send a force back ----------------------------------------
    def setup_two_way(self):
        """Declare and publish what a two-way scheme sends back: the nodal fluid force
        ``external_force`` and, when ``pressure_stabilisation`` > 0, the stabilisation
        tensor of the flow; collect the ``immersed`` faces."""
        faces = [self.mesh.region_faces(r) for r in self.params["immersed"]]
        self.immersed = np.concatenate(faces) if faces else None
        reg = self.registry
        reg.declare("external_force", "node", (3,), "N", "coupling",
                    "Nodal fluid force on the skeleton, ∫ Bᵀ p m dv")
        reg.publish("external_force", np.zeros((self.mesh.n_nodes, 3)), "coupling")
        reg.declare("contact_held", "node", (), "1", "coupling",
                    "1 where a tool face is wetted: the contact holds the stack in tension "
                    "too (the resin seals the face)")
        self.publish_held()
        if self.params["pressure_stabilisation"] > 0:
            if not reg.has("tangent_modulus"):
                raise SceneError([("coupling.pressure_stabilisation", "the skeleton "
                                   "submodel publishes no 'tangent_modulus' field")])
            reg.declare("pressure_stabilisation", "element", (3, 3), "mm^2/MPa", "coupling",
                        "Stabilisation tensor τ of the flow balance (undrained limit)")
            reg.publish("pressure_stabilisation", np.zeros((self.mesh.n_elements, 3, 3)),
                        "coupling")

    def setup_force_controlled_tools(self, supported):
        """Refuse or prepare force-controlled tools.

        The resin presses on the tools directly, so a force-controlled tool must balance
        its press force with contact *and* resin force. An implicit skeleton takes the
        resin's part from :meth:`~wcm_core.protocols.ImplicitSkeleton.set_tool_fluid_force`;
        a scheme that provides it passes ``supported`` True (monolithic). Elsewhere the
        tool would be silently wrong (explicit: it does not see the resin's force) or have
        no equilibrium on a sub-iteration whose pressure lifts it off (strong + implicit:
        the Terzaghi column loaded by a press failed on the second step), so it is refused
        with an error naming ``tools[i].force``.
        """
        tools = self.tools()
        self.force_tools = [i for i, t in enumerate(tools) if t.get("force") is not None]
        if not self.force_tools:
            return
        sk = self.skeleton
        implicit = isinstance(sk, Skeleton) and sk.integrator == "implicit"
        if not supported or not implicit:
            i = self.force_tools[0]
            # one rule (docs/coupling.md): force control in a coupled scene is monolithic
            # + implicit only; the fix named is the part the scene does not have yet
            fix = (f"use {sk.section}.integrator = \"implicit\"" if supported else
                   f"use coupling.scheme = \"monolithic\" with {sk.section}.integrator = "
                   "\"implicit\"")
            raise SceneError([(f"tools[{i}].force", f"coupling scheme "
                               f"'{self.params['scheme']}': a force-controlled tool must "
                               f"balance the resin pressure on its face; {fix}, or prescribe "
                               "the tool's velocity or displacement")])
        self.registry.declare("tool_fluid_force", "global", (len(tools), 3), "N", "coupling",
                              "Resin part of the force each tool exerts on the stack, "
                              "−∮ p n da over the faces it presses on")
        self.registry.publish("tool_fluid_force", np.zeros((len(tools), 3)), "coupling")

    # -- what crosses --------------------------------------------------------------------
    def fluid_force(self, p, x=None):
        """f_a = ∫ p ∇N_a dv − ∮ N_a p n da over the :meth:`loaded_faces` (n, 3), N.

        On a tool face the resin presses on the tool itself, so the penalty contact of
        the skeleton carries only the effective stress (its stiffness is scaled to the
        drained skeleton; carrying the undrained load through it would let the tool
        penetrate). ``x`` defaults to the registry's ``coordinates``.
        """
        if x is None:
            x = np.asarray(self.registry.read("coordinates"))
        return nodal_fluid_force(x, self.mesh.cells, p, self.loaded_faces())

    def film_shear_force(self):
        """The tangential load (n, 3) of a resin film's wall shear on the stack surface
        (field ``film_shear_force`` of the flow, N), or None in a scene without a film.

        τ = −(h/2)∇_s p + μU_t/h of the film at its last published state (docs/flow.md,
        "Superficial resin film"); the schemes add it to the fluid force they send back.
        """
        reg = self.registry
        if not reg.has("film_shear_force"):
            return None
        f = reg.get("film_shear_force")
        return None if f is None else np.asarray(f, dtype=float)

    def tool_fluid_forces(self, x, p):
        """(n_tools, 3): −∮ p n da over the faces each tool presses on (n outward)."""
        return np.array([-face_pressure_force(np.asarray(x), faces, np.asarray(p)).sum(axis=0)
                         for faces in self.contact_faces().values()]).reshape(-1, 3)

    def contact_faces(self):
        """Per tool, the faces of its side where the resin presses on the tool.

        Every face of the side with a wetted node (``fill_factor`` > 0): the flow
        treats a tool's side as an impermeable wall, so resin at that wall pushes the
        tool with p n whether or not the skeleton touches it, and the contact carries
        only the effective stress (which may be zero). Nodes that are not filled have
        p = 0, so a partly wetted face carries the interpolated pressure. The set changes
        only when the flow front reaches the wall, between coupling steps, never with
        contact; it never loses a face in a saturated stack (a threshold at "filled",
        fill ≥ 1 − 1e-9, did: vent nodes dipping below it switched faces on the squeeze
        strip and its strong sub-iterations ran away).

        A shaped tool (``kind`` other than ``"plane"``: sphere, cylinder, die, mesh) covers
        only part of its side, so there the faces are further restricted to those with a
        node that touched a tool at the step start (``contact_pressure`` > 0, frozen by
        :meth:`publish_held`): elsewhere the stack's surface faces no tool, the resin's
        pressure acts on the skeleton, and a held contact would pull the free surface
        onto the distant tool (the pre-infiltrated hemisphere inverted an element after
        5 explicit steps so). "A node", not "all four": on a coarse mesh whose contact
        chatters (explicit, mass-scaled) all four corners of a face under the punch
        rarely touched at once, and the punch got no resin force at any step.
        """
        fill = self.registry.get("fill_factor") if self.registry.has("fill_factor") else None
        wet = None if fill is None else np.asarray(fill) > 0.0
        shaped = self._shaped_tools()
        touch = getattr(self, "_touching", None)
        if touch is None and shaped:   # not frozen (a scheme without publish_held): now
            touch = self._touch_now()
        out = {}
        for n, f in self.tool_faces.items():
            keep = np.ones(len(f), dtype=bool) if wet is None else np.any(wet[f], axis=1)
            if n in shaped:
                keep &= np.any(touch[f], axis=1)
            out[n] = f[keep]
        return out

    def _shaped_tools(self):
        """Names of the tools that are not planes (fixed for the run: found once)."""
        if getattr(self, "_shaped", None) is None:
            self._shaped = frozenset(t["name"] for t in self.tools()
                                     if t.get("kind", "plane") != "plane")
        return self._shaped

    def _touch_now(self):
        """Nodes (n,) bool touching a tool now (``contact_pressure`` > 0)."""
        reg = self.registry
        cp = reg.get("contact_pressure") if reg.has("contact_pressure") else None
        return np.zeros(self.mesh.n_nodes, dtype=bool) if cp is None else np.asarray(cp) > 0.0

    def freeze_touching(self):
        """Keep the nodes touching a tool now for :meth:`contact_faces` of the shaped
        tools, until the next step start."""
        self._touching = self._touch_now()

    def loaded_faces(self):
        """Faces where the resin presses on something outside the skeleton: the wetted
        faces of every tool's side and the immersed faces (None when there are none)."""
        faces = [f for f in self.contact_faces().values() if len(f)]
        if self.immersed is not None:
            faces.append(self.immersed)
        return np.concatenate(faces) if faces else None

    def publish_held(self):
        """Publish ``contact_held``: 1 on the nodes of the wetted tool faces, whose
        contact then also pulls. The resin seals those faces (the flow has no flux
        through a tool's side), so the stack cannot leave the tool there without a gap
        that nothing fills: the contact holds it (suction), else a gap would open for
        free and the resin, pressing on the tool, would no longer push the stack back
        (the strong scheme's sub-iterations then ran away on the squeeze strip).
        On a shaped tool's faces only the nodes that touch are held: a face's other
        corners may lie far from a curved tool (the coarse hemisphere inverted an element
        when they were pulled onto the sphere)."""
        self.freeze_touching()
        held = np.zeros(self.mesh.n_nodes)
        shaped = self._shaped_tools()
        for name, faces in self.contact_faces().items():
            nodes = faces.ravel()
            held[nodes[self._touching[nodes]] if name in shaped else nodes] = 1.0
        film = self.registry.get("film_thickness") if self.registry.has(
            "film_thickness") else None
        if film is not None:   # a resin film fills the gap there: the stack may leave the tool
            held[np.asarray(film) > 0.0] = 0.0
        self.registry.publish("contact_held", held, "coupling")

    def publish_stabilisation(self, factor):
        """Publish τ_e = factor Σ_i J_i J_iᵀ / M_i (mm²/MPa) on the current geometry.

        J_i = dx/dξ_i is the element's axis i at its centre (|J_i| = h_i/2, so τ holds
        h_i²/4 along it), and M_i the skeleton's tangent modulus along that axis: the
        moduli along the material axes a, b, n (``tangent_modulus``) weighted by the
        squared direction cosines of the axis with them, and never below
        ``STABILISATION_FLOOR`` times the stiffest of them. The pressure mode along an
        axis is then stabilised by the stiffness that resists it (a soft in-plane law
        no longer sets the stabilisation of a through-thickness flow). The pressure
        stabilisation of Aguilar, Gaspar,
        Lisbona and Rodrigo (2008), "Numerical stabilization of Biot's consolidation
        model by a perturbation on the flow equation", τ = h²/(4M).
        """
        reg = self.registry
        x = np.asarray(reg.read("coordinates"))[self.mesh.cells]
        J = np.einsum("mai,aj->mij", x, _DN0)             # columns: element axes
        frame = reg.get("material_frame") if reg.has("material_frame") else None
        frame = np.asarray(reg.read("material_frame_reference") if frame is None else frame)
        moduli = np.asarray(reg.read("tangent_modulus"), dtype=float)
        axes = J / np.linalg.norm(J, axis=1, keepdims=True)
        cos2 = np.einsum("mji,mkj->mik", axes, frame) ** 2   # (axis i, material axis k)
        m_axis = np.einsum("mik,mk->mi", cos2, moduli)
        # bound: no axis softer than STABILISATION_FLOOR × the element's stiffest tangent
        # (a law with a vanishing modulus must not make τ, and the pressure smoothing along
        # that axis, unbounded); see docs/coupling.md for why the bound is not set by Δt
        floor = STABILISATION_FLOOR * moduli.max(axis=1)
        m_axis = np.maximum(m_axis, np.maximum(floor, 1e-300)[:, None])
        tau = np.einsum("mji,mki,mi->mjk", J, J, 1.0 / m_axis)
        reg.publish("pressure_stabilisation", factor * tau, "coupling")

    def publish_split(self):
        """Publish the buoyancy and drag shares of the fluid force density (output)."""
        reg = self.registry
        x = reg.get("coordinates")
        p = reg.get("pressure")
        phi = reg.get("fiber_volume_content", reg.read("initial_fiber_volume_content"))
        if x is None or p is None:
            z = np.zeros((self.mesh.n_elements, 3))
            b, d = z, z
        else:
            b, d = force_split(np.asarray(x), self.mesh.cells, np.asarray(p), phi)
        reg.publish("fluid_force_buoyancy", b, "coupling")
        reg.publish("fluid_force_drag", d, "coupling")

    def reset_densest(self):
        """Forget the densest iterate (at the start of a coupling step)."""
        self._densest = (0.0, -1)

    def note_densest(self):
        """Keep the largest fiber volume content (and its element) of the iterates tried
        in this step, from the skeleton's published ``fiber_volume_content``."""
        phi = self.registry.get("fiber_volume_content")
        if phi is not None and len(phi):
            e = int(np.argmax(phi))
            if phi[e] > self._densest[0]:
                self._densest = (float(phi[e]), e)

    @property
    def densest(self):
        """(φ, element) of the densest iterate of this step (φ = 0, element −1: none)."""
        return self._densest

    def infeasibility(self):
        """Why a failed step may be a state that does not exist (text for the message).

        The step's iterates pushed the fibers of an element to φ (:meth:`note_densest`);
        when that is close to 1 and the resin's pressure drop exceeds the largest stress
        the element's compaction law carries below φ = 1 (``compaction_limit``, when the
        skeleton publishes it), no equilibrium exists below φ = 1. Empty when neither
        applies.
        """
        phi, element = self._densest
        reg = self.registry
        if element < 0 or phi < 0.9 or not reg.has("compaction_limit"):
            return ""
        limit = float(np.asarray(reg.read("compaction_limit"))[element])
        p = np.asarray(reg.read("pressure"), dtype=float)
        drop = float(p.max() - p.min())
        if drop <= limit:
            return (f". The iterates reached φ = {phi:.3f} in element {element} although "
                    f"the pressure drop ({drop:.3g} MPa) is below the {limit:.3g} MPa its "
                    "compaction law carries below φ = 1: a hard transient, try shorter "
                    "coupling steps or ramp the load")
        return (f". No state below φ = 1 exists for this load: the resin's pressure drop "
                f"({drop:.4g} MPa) exceeds the largest effective stress the compaction "
                f"law of element {element} carries below φ = 1 ({limit:.4g} MPa); the "
                f"iterates reached φ = {phi:.3f}")

    # -- history ---------------------------------------------------------------------------
    def tool_forces(self, effective):
        """History columns: effective, fluid and total reaction of each tool (N).

        Same convention as the skeleton's ``SECTION.NAME.force_*``: the force the tool
        exerts on the stack. The resin presses on the tool directly, so its part is
        −∮ p n da over the faces the tool presses on (n outward from the stack); the
        effective part is the skeleton's contact force (passed in ``effective``, the
        history row the driver already collected); the total is their sum.
        """
        reg = self.registry
        p, x = reg.get("pressure"), reg.get("coordinates")
        if p is None or x is None or not self.tool_faces:
            return {}
        out = {}
        for name, f in zip(self.contact_faces(), self.tool_fluid_forces(x, p)):
            for i, c in enumerate("xyz"):
                out[f"{name}.fluid_force_{c}"] = float(f[i])
                eff = effective.get(f"{self.skeleton.section}.{name}.force_{c}")
                if eff is not None:
                    out[f"{name}.total_force_{c}"] = float(eff) + float(f[i])
        return out

    def reactions(self, row):
        """The resin's part and the total of every tool's and held region's reaction
        (:meth:`tool_forces`, :func:`wcm_coupling.reactions.region_reactions`)."""
        return {**self.tool_forces(row), **region_reactions(self, row)}

    def diagnostics(self, row=None):
        return self.reactions(row or {})

    def history_units(self):
        return dict(REACTION_UNITS)


__all__ = ["CoupledPair", "RegimeWarning", "TwoWayCoupling", "missing_members"]
