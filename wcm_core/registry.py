"""The field registry: how submodels exchange data.

A field is declared once with its name, location, per-entity shape, units and owner.
Its owner publishes values; anyone may read them. A submodel states which fields it
requires; :meth:`FieldRegistry.check` fails early, naming the field and the submodel,
when a required field has no provider. Forming and flow never import each other: all
that crosses between them goes through here, chosen by :mod:`wcm_coupling`.

Examples
--------
>>> import numpy as np
>>> reg = FieldRegistry(n_nodes=4, n_elements=1)
>>> spec = reg.declare("pressure", "node", (), "MPa", owner="flow")
>>> spec.units
'MPa'
>>> reg.publish("pressure", np.zeros(4), by="flow")
>>> reg.read("pressure").shape
(4,)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import RegistryError

LOCATIONS = ("node", "element", "qp", "global")


@dataclass(frozen=True)
class FieldSpec:
    """Declaration of one field.

    Attributes
    ----------
    name : str
        Field name in the field's words (``pressure``, ``fiber_volume_content``).
    location : {'node', 'element', 'qp', 'global'}
        Where values live; ``qp`` fields have shape ``(n_elements, n_qp, *shape)``.
    shape : tuple of int
        Shape per entity: ``()`` scalar, ``(3,)`` vector, ``(3, 3)`` tensor.
    units : str
        Units in the mm-N-s-t system (``MPa``, ``mm``, ``1`` for dimensionless).
    owner : str
        The submodel (or ``core``) that publishes it.
    doc : str
        One line for the reference page and ParaView users.
    n_qp : int
        Quadrature points per element for ``qp`` fields.
    """

    name: str
    location: str
    shape: tuple
    units: str
    owner: str
    doc: str = ""
    n_qp: int = 0

    def expected_shape(self, n_nodes, n_elements):
        lead = {
            "node": (n_nodes,),
            "element": (n_elements,),
            "qp": (n_elements, self.n_qp),
            "global": (),
        }[self.location]
        return lead + tuple(self.shape)


class FieldRegistry:
    """Declared fields, their current values, and who requires what.

    Parameters
    ----------
    n_nodes, n_elements : int
        Entity counts of the mesh, used to check published shapes.
    """

    def __init__(self, n_nodes, n_elements):
        self.n_nodes = int(n_nodes)
        self.n_elements = int(n_elements)
        self._specs: dict[str, FieldSpec] = {}
        self._values: dict[str, np.ndarray] = {}
        # read-only views of _values (made at the first read after a publish, not at
        # every read: a monolithic step reads ~80 times) and expected shapes per name
        self._views: dict[str, np.ndarray] = {}
        self._shapes: dict[str, tuple] = {}
        self._required: dict[str, list[str]] = {}

    # -- declarations -------------------------------------------------------------
    def declare(self, name, location, shape, units, owner, doc="", n_qp=0):
        """Declare a field owned by ``owner``.

        Raises
        ------
        RegistryError
            If another owner already declared ``name`` or the location is unknown.
        """
        if location not in LOCATIONS:
            raise RegistryError(
                f"field '{name}': location '{location}' is not one of {', '.join(LOCATIONS)}"
            )
        if location == "qp" and n_qp <= 0:
            raise RegistryError(f"field '{name}': a 'qp' field needs n_qp > 0")
        spec = FieldSpec(name, location, tuple(shape), units, owner, doc, n_qp)
        old = self._specs.get(name)
        if old is not None:
            if old.owner != owner:
                raise RegistryError(
                    f"field '{name}' is claimed by two submodels: '{old.owner}' and '{owner}'"
                )
            if old != spec:
                raise RegistryError(f"field '{name}' re-declared by '{owner}' with another spec")
        self._specs[name] = spec
        self._shapes[name] = spec.expected_shape(self.n_nodes, self.n_elements)
        return spec

    def require(self, name, by):
        """Record that submodel ``by`` needs field ``name`` (checked by :meth:`check`)."""
        self._required.setdefault(name, [])
        if by not in self._required[name]:
            self._required[name].append(by)

    def check(self):
        """Raise a RegistryError naming every required field without a provider."""
        missing = [(n, who) for n, who in self._required.items() if n not in self._specs]
        if missing:
            lines = [f"field '{n}' required by {', '.join(who)} has no provider"
                     for n, who in missing]
            provided = ", ".join(sorted(self._specs)) or "none"
            raise RegistryError("; ".join(lines) + f" (fields provided: {provided})")

    # -- values -------------------------------------------------------------------
    def publish(self, name, value, by):
        """Set the value of ``name``; only its owner may publish.

        The array is stored as given (no copy): the owner must not modify it in place
        after publishing unless it means to change the field.
        """
        spec = self.spec(name)
        if by != spec.owner:
            raise RegistryError(f"field '{name}' is owned by '{spec.owner}', not '{by}'")
        self._store(spec, value)

    def write(self, name, value):
        """Overwrite a field from outside its owner (research codes, between steps)."""
        self._store(self.spec(name), value)

    def _store(self, spec, value):
        arr = np.asarray(value, dtype=float) if not isinstance(value, np.ndarray) else value
        want = self._shapes[spec.name]
        if arr.shape != want:
            raise RegistryError(
                f"field '{spec.name}' ({spec.location}) must have shape {want}, got {arr.shape}"
            )
        self._values[spec.name] = arr
        self._views.pop(spec.name, None)

    def read(self, name):
        """Current value of ``name`` as a read-only view."""
        view = self._views.get(name)
        if view is None:
            arr = self._values.get(name)
            if arr is None:
                spec = self.spec(name)
                raise RegistryError(
                    f"field '{name}' (owner '{spec.owner}') has not been published yet")
            view = self._views[name] = arr.view()
            view.flags.writeable = False
        return view

    def get(self, name, default=None):
        """Value of ``name`` if it is declared and published, else ``default``."""
        view = self._views.get(name)
        if view is not None:
            return view
        return self.read(name) if name in self._values else default

    def has(self, name):
        """True when ``name`` is declared (whether or not it has a value yet)."""
        return name in self._specs

    def spec(self, name):
        try:
            return self._specs[name]
        except KeyError:
            known = ", ".join(sorted(self._specs)) or "none"
            raise RegistryError(f"field '{name}' is not declared; declared: {known}") from None

    def first_nonfinite(self):
        """The spec of the first published float field (by name) with an inf or NaN
        entry, or None: one sum per field (finite unless an entry is not, or the sum
        overflows, then the entries are checked)."""
        for name in sorted(self._values):
            v = self._values[name]
            if v.dtype.kind != "f" or math.isfinite(v.sum()):
                continue
            if not np.all(np.isfinite(v)) and name in self._specs:
                return self._specs[name]
        return None

    def specs(self):
        """All declarations, sorted by name."""
        return [self._specs[k] for k in sorted(self._specs)]

    def values(self):
        """Dict of the published values (read-only views)."""
        return {k: self.read(k) for k in sorted(self._values)}

    def snapshot(self):
        """Copies of all published values (for restart)."""
        return {k: np.array(v, copy=True) for k, v in self._values.items()}

    def restore(self, state):
        for k, v in state.items():
            self._values[k] = np.array(v, copy=True)
            self._views.pop(k, None)

    def __contains__(self, name):
        return name in self._values
