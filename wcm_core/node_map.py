"""The bonded view of a stack with sliding ply interfaces, for submodels that need one
field through the stack (the flow: one pressure across an interface where the skeleton
slides).

A submodel class with ``merged_nodes = True`` gets from the driver the mesh of
:func:`wcm_core.mesh.merged_mesh` (the two coincident nodes of every sliding pair are
one node, elements and regions unchanged) and a :class:`MergedRegistry`, which maps the
node fields between the numberings:

- read: a node field of the split mesh becomes one value per merged node: the sum of
  the copies for nodal integrals (units ``mm^3…`` such as ``volume_rate``, or ``N``),
  their mean otherwise (``coordinates``: the interface plane between the two sides;
  ``fill_factor``, pressures);
- publish: a merged value goes to every copy (``pressure``, ``fill_factor``: both sides
  of an interface carry the same value, continuous by construction).

Element and global fields pass unchanged. Without sliding interfaces nothing is wrapped.
"""

from __future__ import annotations

import numpy as np

from .mesh import merged_mesh


def _extensive(units):
    return units.startswith("mm^3") or units == "N"


class MergedRegistry:
    """A :class:`~wcm_core.registry.FieldRegistry` seen in the merged node numbering.

    Parameters
    ----------
    registry : FieldRegistry
        The run's registry (split numbering).
    split_of : ndarray (n_split,) of int
        Merged node of every node of the split mesh.
    """

    def __init__(self, registry, split_of):
        self._reg = registry
        self._map = np.asarray(split_of, dtype=np.int64)
        self._n = int(self._map.max()) + 1
        self._count = np.bincount(self._map, minlength=self._n).astype(float)
        self.n_nodes = self._n
        self.n_elements = registry.n_elements

    def __getattr__(self, name):        # declare, require, has, spec, specs, check, ...
        return getattr(self._reg, name)

    def __contains__(self, name):
        return name in self._reg

    def merge(self, value, extensive=False):
        """Values (n_split, ...) as merged-node values: the sum or the mean of the copies."""
        a = np.asarray(value, dtype=float)
        flat = a.reshape(len(a), -1)
        out = np.stack([np.bincount(self._map, flat[:, c], self._n)
                        for c in range(flat.shape[1])], axis=1)
        if not extensive:
            out /= self._count[:, None]
        out = out.reshape((self._n,) + a.shape[1:])
        out.flags.writeable = False
        return out

    def split(self, value):
        """Merged-node values (n_merged, ...) on every node of the split mesh."""
        return np.asarray(value)[self._map]

    def _node(self, name):
        return self._reg.has(name) and self._reg.spec(name).location == "node"

    def read(self, name):
        v = self._reg.read(name)
        return self.merge(v, _extensive(self._reg.spec(name).units)) if self._node(name) else v

    def get(self, name, default=None):
        if name not in self._reg:
            return default
        return self.read(name)

    def publish(self, name, value, by):
        self._reg.publish(name, self.split(value) if self._node(name) else value, by)

    def write(self, name, value):
        self._reg.write(name, self.split(value) if self._node(name) else value)


def submodel_view(model, registry, mesh):
    """(registry, mesh) a submodel works on: the merged view for ``merged_nodes`` classes
    on a mesh with sliding interfaces, else the run's own."""
    if not getattr(model, "merged_nodes", False) or mesh.merged_node is None:
        return registry, mesh
    merged = merged_mesh(mesh)
    return MergedRegistry(registry, merged.split_of), merged


def to_mesh_nodes(mesh, values):
    """Node values of a (possibly merged) mesh on the nodes of the run's mesh: what a
    merged-view submodel returns to a caller outside (a coupling scheme)."""
    split_of = getattr(mesh, "split_of", None)
    return values if split_of is None else np.asarray(values)[split_of]
