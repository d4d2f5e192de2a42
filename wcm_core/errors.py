"""Exceptions of wcm.

Every error a user can cause names the scene key, region or field involved and what
was expected, so that one message is enough to fix the input.
"""


class WcmError(Exception):
    """Base class of all wcm errors."""


class SceneError(WcmError, ValueError):
    """A scene is invalid: unknown key, wrong type, out-of-range value, missing region.

    Parameters
    ----------
    problems : list of (str, str)
        ``(key_path, message)`` pairs; the string form lists one per line.
    """

    def __init__(self, problems):
        if isinstance(problems, tuple) and len(problems) == 2 and isinstance(problems[0], str):
            problems = [problems]
        self.problems = list(problems)
        lines = [f"scene key '{k}': {m}" if k else m for k, m in self.problems]
        super().__init__("\n".join(lines))

    @property
    def keys(self):
        """The key paths with problems, in order."""
        return [k for k, _ in self.problems]


class RegistryError(WcmError):
    """A field is missing a provider, claimed twice, or published with a wrong shape."""


class PluginError(WcmError, KeyError):
    """A name is not registered (submodel, law, scheme)."""

    def __str__(self):  # KeyError quotes its message; we want it plain
        return str(self.args[0])


class MeshError(WcmError, ValueError):
    """A mesh is invalid: inverted elements, unknown region, unsupported cells."""


class RunError(WcmError, RuntimeError):
    """A run stopped: non-finite values, inverted elements, a solver or a coupling failed.

    Parameters
    ----------
    message : str
        What failed and where.
    diagnostic : dict, optional
        Machine-readable details (step, time, submodel, residuals ...), copied to
        ``summary.json``.
    """

    def __init__(self, message, diagnostic=None):
        super().__init__(message)
        self.diagnostic = dict(diagnostic or {})


class OutputError(WcmError):
    """An output folder or file cannot be used: it cannot be created or written, or it
    holds another run (refused unless ``--overwrite`` / ``overwrite=True``)."""


class SizeError(SceneError):
    """A scene is too large to run: more coupling steps than ``time.max_steps`` or more
    memory than the machine has, refused before anything is allocated."""
