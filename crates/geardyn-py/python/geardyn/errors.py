"""The exceptions of geardyn.

Each carries the library's message, the text the ``geardyn`` CLI prints for
the same error, and its parts as attributes (``None`` where the error has no
such part). All derive from :class:`GeardynError`.
"""

from __future__ import annotations

from typing import Any, Optional, Sequence, Tuple

__all__ = [
    "GeardynError",
    "ConfigError",
    "SimulationError",
    "AnalysisError",
    "InternalError",
]


class GeardynError(Exception):
    """Base class of geardyn's exceptions."""


class ConfigError(GeardynError, ValueError):
    """A configuration (a file, a dict or an override) that cannot be used.

    The message names the file, the TOML key, the value given, why it cannot
    be used and what is allowed; for a misspelt key, the closest allowed one.

    Attributes:
        key: the dotted TOML key concerned (e.g. ``"pair.module_mm"``), or
            for a malformed table the table's file.
        suggestion: for an unknown key or value, the closest allowed one.
        path: the configuration file, if the configuration came from one.
        value: the value given (in SI units where the message says so).
        reason: why the value cannot be used.
        allowed: what would be accepted.
    """

    def __init__(
        self,
        message: str,
        key: Optional[str] = None,
        suggestion: Optional[str] = None,
        path: Optional[str] = None,
        value: Optional[str] = None,
        reason: Optional[str] = None,
        allowed: Optional[str] = None,
    ) -> None:
        super().__init__(message)
        self.key = key
        self.suggestion = suggestion
        self.path = path
        self.value = value
        self.reason = reason
        self.allowed = allowed

    def __reduce__(self) -> Tuple[Any, ...]:
        return (
            type(self),
            (str(self), self.key, self.suggestion, self.path, self.value, self.reason, self.allowed),
        )


class SimulationError(GeardynError, RuntimeError):
    """A run that failed: Newton did not converge, a singular matrix, a value
    that is not finite, a runaway, or no static equilibrium to start from.

    Attributes:
        kind: ``"newton"``, ``"singular"``, ``"non_finite"``, ``"runaway"`` or
            ``"static_equilibrium"``.
        time_s: time of the failed step (s); ``None`` for the static equilibrium.
        step: index of the failed step; ``None`` for the static equilibrium.
        state: the six displacements at the failure (m, m, rad, m, m, rad:
            x_p, y_p, phi_p, x_g, y_g, phi_g), as a tuple.
        response: the :class:`geardyn.Response` of the samples recorded before
            the failure, where :func:`geardyn.simulate` raised it; else ``None``.
    """

    def __init__(
        self,
        message: str,
        kind: Optional[str] = None,
        time_s: Optional[float] = None,
        step: Optional[int] = None,
        state: Optional[Sequence[float]] = None,
    ) -> None:
        super().__init__(message)
        self.kind = kind
        self.time_s = time_s
        self.step = step
        self.state: Optional[Tuple[float, ...]] = None if state is None else tuple(state)
        self.response: Any = None

    def __reduce__(self) -> Tuple[Any, ...]:
        return (type(self), (str(self), self.kind, self.time_s, self.step, self.state))


class AnalysisError(GeardynError, ValueError):
    """An analysis of results that cannot be carried out (too few samples)."""


class InternalError(GeardynError, RuntimeError):
    """A bug in geardyn (a panic of the native library), turned into an exception."""
