"""Exception hierarchy of hybrid-oc.

Every error raised on purpose by the package derives from :class:`HybridOCError`, so
``except hybrid_oc.HybridOCError`` catches all of them. Bad input raises
:class:`ConfigError`, which is also a :class:`ValueError`, and its message names the
argument and the offending value.
"""

from __future__ import annotations

__all__ = ["ConfigError", "HybridOCError", "ScenarioError", "SimulationError"]


class HybridOCError(Exception):
    """Base class of every error raised on purpose by hybrid-oc."""


class ConfigError(HybridOCError, ValueError):
    """Invalid argument: the message names the argument and the value."""


class ScenarioError(ConfigError):
    """Invalid scenario file or option: the message names the field."""


class SimulationError(HybridOCError, RuntimeError):
    """The simulation could not proceed (solver failure, non-finite state)."""
