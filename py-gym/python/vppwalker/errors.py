"""Exception tree of vppwalker. Every error raised by the Rust core is one of these.

``VppWalkerError`` is the root; each subclass also derives from the matching builtin, so
``except ValueError`` keeps working for callers that do not know this package.
"""

from __future__ import annotations

__all__ = [
    "VppWalkerError",
    "ConfigError",
    "ParameterError",
    "ActionError",
    "ActionTypeError",
    "ProtocolError",
    "MetricsError",
    "InternalError",
]


class VppWalkerError(Exception):
    """Root of all vppwalker errors."""


class ConfigError(VppWalkerError, ValueError):
    """An env option (kwarg) is unknown, mistyped or out of range."""


class ParameterError(VppWalkerError, ValueError):
    """A model parameter set or parameter file is invalid (unknown key, out of bounds, bad JSON)."""


class ActionError(VppWalkerError, ValueError):
    """An action has the wrong shape, is not finite or is outside the action space."""


class ActionTypeError(ActionError, TypeError):
    """An action has a non-floating dtype."""


class ProtocolError(VppWalkerError, RuntimeError):
    """A call out of order (step before reset, step after the episode ended without autoreset)."""


class MetricsError(VppWalkerError, ValueError):
    """A metric cannot be computed from the given samples."""


class InternalError(VppWalkerError, RuntimeError):
    """A bug: a Rust panic was caught at the boundary. Please report it."""
