"""Name -> class registries for submodels, laws and coupling schemes.

The pattern is meshio's format registry: a class registers itself under a name when its
module is imported, and a scene picks it by that name. Research codes register their own
classes from outside the library with the same decorator::

    from wcm_core.plugins import permeability_laws

    @permeability_laws.register("my-law")
    class MyLaw:
        ...

Packages that should be found by ``wcm run`` without an explicit import declare an
entry point in the group ``wcm.plugins`` (wcm_forming, wcm_flow and wcm_coupling do).
"""

from __future__ import annotations

import importlib
from importlib import metadata

from .errors import PluginError

_PLUGINS_LOADED = False
#: the library's own plugin packages, imported even when entry points are unavailable
_BUILTIN_PLUGINS = ("wcm_forming", "wcm_flow", "wcm_coupling")


def load_plugins():
    """Import the plugin packages once (built-ins and the ``wcm.plugins`` entry points)."""
    global _PLUGINS_LOADED
    if _PLUGINS_LOADED:
        return
    _PLUGINS_LOADED = True
    names = list(_BUILTIN_PLUGINS)
    try:
        names += [ep.value for ep in metadata.entry_points(group="wcm.plugins")]
    except Exception:  # pragma: no cover - broken metadata must not stop a run
        pass
    for name in dict.fromkeys(names):
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:  # the package exists but something it needs is missing
                raise


class Registry:
    """A name -> class mapping of one kind of plugin.

    Parameters
    ----------
    kind : str
        What the registry holds, used in error messages ("permeability law").
    """

    def __init__(self, kind):
        self.kind = kind
        self._classes = {}
        self._contract = None

    def set_contract(self, check):
        """Install the check every scene use of this kind must pass.

        Parameters
        ----------
        check : callable
            ``check(name, cls, params, path) -> [(key, message)]``, called by the scene
            validation with the registered name, its class, its validated parameters and
            the scene key of the table; an empty list accepts. The package that owns the
            kernel states the contract here (e.g. wcm_forming for friction laws), so that
            a plugin breaking it is refused with the scene key, before anything is built.
        """
        self._contract = check

    def check_contract(self, name, cls, params, path):
        """Problems ``[(key, message)]`` of using ``cls`` with ``params`` at ``path``."""
        if self._contract is None:
            return []
        return list(self._contract(name, cls, params, path))

    def register(self, name, cls=None, *, replace=False):
        """Register ``cls`` under ``name``; usable as a decorator.

        Parameters
        ----------
        name : str
            The name a scene uses.
        cls : type, optional
            The class; when omitted, a decorator is returned.
        replace : bool
            Allow replacing an existing entry (otherwise a second registration of a
            different class is an error, so that two plugins never shadow each other).
        """
        if cls is None:
            return lambda c: self.register(name, c, replace=replace)
        old = self._classes.get(name)
        if old is not None and old is not cls and not replace:
            if (old.__module__, old.__qualname__) != (cls.__module__, cls.__qualname__):
                raise PluginError(
                    f"{self.kind} '{name}' is already registered by "
                    f"{old.__module__}.{old.__qualname__}; pass replace=True to override"
                )
        cls.registered_name = name
        self._classes[name] = cls
        return cls

    def get(self, name):
        """Return the class registered as ``name`` or raise a PluginError listing the known ones."""
        if name not in self._classes:
            load_plugins()
        try:
            return self._classes[name]
        except KeyError:
            known = ", ".join(sorted(self._classes)) or "none"
            raise PluginError(f"unknown {self.kind} '{name}'; known: {known}") from None

    def names(self):
        """Sorted registered names (after loading the plugins)."""
        load_plugins()
        return sorted(self._classes)

    def items(self):
        load_plugins()
        return sorted(self._classes.items())

    def __contains__(self, name):
        load_plugins()
        return name in self._classes


#: submodels by the scene section that switches them on ("forming", "flow", ...)
submodels = Registry("submodel")
#: coupling schemes by ``coupling.scheme``
coupling_schemes = Registry("coupling scheme")
#: laws, each registry keyed by the value of ``law = "..."`` in the scene
permeability_laws = Registry("permeability law")
compaction_laws = Registry("compaction law")
membrane_laws = Registry("membrane law")
friction_laws = Registry("friction law")
