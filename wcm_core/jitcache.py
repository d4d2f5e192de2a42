"""Whether a run will compile numba kernels first, so the command line can say so.

The kernels of forming and flow are compiled on their first call and cached on disk
(``@njit(cache=True)``, numba's index files ``*.nbi`` in the package's ``__pycache__``
or numba's cache folder). On a fresh install nothing is cached and the first run is
silent for one to three minutes while numba compiles. :func:`cold_packages` tells,
without compiling anything, which packages of a scene have no cached kernel yet (none
of their cached dispatchers has an index file); ``wcm run`` then prints :data:`MESSAGE` on stderr.
"""

from __future__ import annotations

import os
import sys

MESSAGE = "compiling kernels (first run only)…"


def _dispatchers(package):
    try:
        from numba.core.registry import CPUDispatcher
    except ImportError:          # pragma: no cover
        return []
    out = []
    for name, mod in list(sys.modules.items()):
        if mod is None or not (name == package or name.startswith(package + ".")):
            continue
        for v in list(vars(mod).values()):
            if isinstance(v, CPUDispatcher) and getattr(v, "__module__", None) == name:
                out.append(v)
    return out


def _index_path(dispatcher):
    try:
        return dispatcher._cache._cache_file._index_path
    except AttributeError:       # not cached (cache=False) or another numba layout
        return None


def cold_packages(classes):
    """The packages of ``classes`` (submodel and scheme classes) with cached kernels of
    which none is in numba's on-disk cache yet."""
    cold = []
    for pkg in sorted({c.__module__.split(".")[0] for c in classes}):
        paths = [p for p in map(_index_path, _dispatchers(pkg)) if p is not None]
        if paths and not any(os.path.exists(p) for p in paths):
            cold.append(pkg)
    return cold


def announce_compile(classes, file=None):
    """Print :data:`MESSAGE` when :func:`cold_packages` finds any; return the packages."""
    cold = cold_packages(classes)
    if cold:
        print(f"{MESSAGE} ({', '.join(cold)})", file=file or sys.stderr, flush=True)
    return cold
