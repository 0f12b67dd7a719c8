"""Exception hierarchy of hybrid-oc.

Every error raised on purpose by the package derives from :class:`HybridOCError`, so
``except hybrid_oc.HybridOCError`` catches all of them. Bad input raises
:class:`ConfigError`, which is also a :class:`ValueError`, and its message names the
argument and the offending value.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

__all__ = [
    "ConfigError",
    "HybridOCError",
    "MissingExtraError",
    "OutputBusyError",
    "ScenarioError",
    "SimulationError",
    "integer",
    "real_number",
]


class HybridOCError(Exception):
    """Base class of every error raised on purpose by hybrid-oc."""


class ConfigError(HybridOCError, ValueError):
    """Invalid argument: the message names the argument and the value."""


class ScenarioError(ConfigError):
    """Invalid scenario file or option: the message names the field."""


class SimulationError(HybridOCError, RuntimeError):
    """The simulation could not proceed (solver failure, non-finite state)."""


class MissingExtraError(HybridOCError, ImportError):
    """An optional dependency is missing: the message names the extra to install."""


class OutputBusyError(HybridOCError):
    """Another process holds the lock on an output (a second sweep into the same CSV)."""


def real_number(
    name: str,
    value: Any,
    *,
    positive: bool = False,
    minimum: float | None = None,
    maximum: float | None = None,
    max_abs: float | None = None,
) -> float:
    """``float(value)`` if it is a finite real number (``> 0`` with ``positive``).

    ``minimum``/``maximum`` are inclusive bounds, ``max_abs`` bounds ``|value|``.
    Raises :class:`ConfigError` naming ``name`` and the value otherwise (booleans, numpy's
    too, strings and arrays: ``"1.0"`` is not a number here). numpy scalars
    (``np.float32(0.5)``, ``np.int64(2)``) are real numbers.

    >>> real_number("rtol", 1e-9, positive=True)
    1e-09
    >>> real_number("rtol", float("inf"), positive=True)
    Traceback (most recent call last):
    ...
    hybrid_oc.errors.ConfigError: `rtol` must be finite (got inf).
    """
    # numpy's booleans and arrays of one entry convert to float too: refused like bool
    if isinstance(value, bool | str | bytes | np.bool_) or (isinstance(value, np.ndarray) and value.ndim):
        raise ConfigError(f"`{name}` must be a real number (got {value!r}).")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"`{name}` must be a real number (got {value!r}).") from None
    if not math.isfinite(v):
        raise ConfigError(f"`{name}` must be finite (got {value!r}).")
    if positive and v <= 0:
        raise ConfigError(f"`{name}` must be > 0 (got {value!r}).")
    if minimum is not None and v < minimum:
        raise ConfigError(f"`{name}` must be >= {minimum:g} (got {value!r}).")
    if maximum is not None and v > maximum:
        raise ConfigError(f"`{name}` must be <= {maximum:g} (got {value!r}).")
    if max_abs is not None and abs(v) > max_abs:
        raise ConfigError(f"`{name}` must have magnitude <= {max_abs:g} (got {value!r}).")
    return v


def integer(name: str, value: Any, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """``int(value)`` if it is an integer, or a float with an integral value (``4.0``).

    ``2.5``, ``nan``, booleans and strings raise :class:`ConfigError` naming ``name``.

    >>> integer("network.n", 4.0)
    4
    >>> integer("network.n", 2.5)
    Traceback (most recent call last):
    ...
    hybrid_oc.errors.ConfigError: `network.n` must be an integer (got 2.5).
    """
    if isinstance(value, bool | str | bytes):
        raise ConfigError(f"`{name}` must be an integer (got {value!r}).")
    if isinstance(value, numbers.Integral):
        v = int(value)
    elif isinstance(value, numbers.Real) and math.isfinite(float(value)) and float(value).is_integer():
        v = int(float(value))
    else:
        raise ConfigError(f"`{name}` must be an integer (got {value!r}).")
    if minimum is not None and v < minimum:
        raise ConfigError(f"`{name}` must be an integer >= {minimum} (got {value!r}).")
    if maximum is not None and v > maximum:
        raise ConfigError(f"`{name}` must be an integer <= {maximum} (got {value!r}).")
    return v
