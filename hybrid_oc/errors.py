"""Exception hierarchy of hybrid-oc.

Every error raised on purpose by the package derives from :class:`HybridOCError`, so
``except hybrid_oc.HybridOCError`` catches all of them. Bad input raises
:class:`ConfigError`, which is also a :class:`ValueError`, and its message names the
argument and the offending value.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["ConfigError", "HybridOCError", "ScenarioError", "SimulationError", "real_number"]


class HybridOCError(Exception):
    """Base class of every error raised on purpose by hybrid-oc."""


class ConfigError(HybridOCError, ValueError):
    """Invalid argument: the message names the argument and the value."""


class ScenarioError(ConfigError):
    """Invalid scenario file or option: the message names the field."""


class SimulationError(HybridOCError, RuntimeError):
    """The simulation could not proceed (solver failure, non-finite state)."""


def real_number(name: str, value: Any, *, positive: bool = False) -> float:
    """``float(value)`` if it is a finite real number (``> 0`` with ``positive``).

    Raises :class:`ConfigError` naming ``name`` and the value otherwise (booleans too).
    """
    if isinstance(value, bool):
        raise ConfigError(f"`{name}` must be a real number (got {value!r}).")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"`{name}` must be a real number (got {value!r}).") from None
    if not math.isfinite(v):
        raise ConfigError(f"`{name}` must be finite (got {value!r}).")
    if positive and v <= 0:
        raise ConfigError(f"`{name}` must be > 0 (got {value!r}).")
    return v
