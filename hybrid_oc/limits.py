"""The sizes every entry point accepts, checked in one place.

A :class:`~hybrid_oc.scenarios.Scenario` checks them when it is built, and the engine
functions (:func:`~hybrid_oc.engines.continuous.simulate_continuous`, ...) check them
again for an automaton built by hand, so that a run that cannot fit is refused with a
message naming the field instead of failing after minutes (or allocating petabytes).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from hybrid_oc.errors import ConfigError, real_number

__all__ = [
    "MAX_HORIZON",
    "MAX_PRECISE_SWITCHES",
    "MAX_SAMPLES",
    "MAX_STATE",
    "MAX_STEPS",
    "MAX_SWITCHES",
    "MAX_TIE_TOL",
    "check_grid",
    "check_horizon",
    "check_sample_memory",
    "check_state",
    "check_switches",
    "check_tie_tol",
    "physical_memory",
]

#: Largest accepted ``|x0_i|``: beyond it squared errors overflow and ``delta`` is below
#: the state's floating-point resolution.
MAX_STATE = 1e9
#: Largest accepted horizon [s].
MAX_HORIZON = 1e12
#: Largest number of samples ``horizon / Ts`` of a metrics grid or of the sampled engine.
MAX_SAMPLES = 100_000_000
#: Largest number of integration steps ``horizon / max_step`` a ``max_step`` may force.
MAX_STEPS = 1_000_000_000
#: Most command switches (square-wave half periods) up to the horizon: the continuous
#: engine lists them and the exact engine tabulates the command at each (its set-up is
#: linear in them: about 3 s and 0.5 GB per 10^6 before the first event).
MAX_SWITCHES = 2_000_000
#: The same for the precise engine, which tabulates them in multiple precision (about
#: 0.1 ms each, before ``max_wall`` applies).
MAX_PRECISE_SWITCHES = 200_000
#: Largest ``tie_tol`` [s] of the continuous and exact engines: the window that merges
#: crossings into one simultaneous jump is a numerical tolerance, not a model parameter;
#: a wider one merges events that are distinct in the model (and changes the sequence).
MAX_TIE_TOL = 1e-6


def physical_memory() -> int:
    """Bytes of physical memory (8 GiB if the platform does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return 8 * 2**30


def check_state(value: Any, n: int, name: str = "x0") -> np.ndarray:
    """``value`` as a finite float vector of ``n`` entries, each ``|x_i| <= MAX_STATE``."""
    if isinstance(value, str | bytes | dict) or (
        isinstance(value, list | tuple) and any(isinstance(v, bool | str | bytes) for v in value)
    ):
        raise ConfigError(f"`{name}` must be a list of {n} numbers (got {value!r:.200}).")
    try:
        raw = np.asarray(value)
        if raw.dtype.kind not in "iuf":
            raise TypeError
        arr = raw.astype(float)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"`{name}` must be a list of {n} numbers (got {value!r:.200}).") from None
    if arr.ndim != 1:
        raise ConfigError(
            f"`{name}` must be a flat list of {n} numbers, one per node (got shape {arr.shape})."
        )
    if arr.size != n:
        raise ConfigError(
            f"`{name}` must have one entry per node (shape ({n},)): the network has {n} nodes, "
            f"`{name}` has {arr.size}."
        )
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ConfigError(f"`{name}` must be finite (got {name}[{i}] = {float(arr[i])!r}).")
    big = np.abs(arr) > MAX_STATE
    if big.any():
        i = int(np.flatnonzero(big)[0])
        raise ConfigError(
            f"`{name}` entries must have magnitude <= {MAX_STATE:g} (got {name}[{i}] = {float(arr[i])!r})."
        )
    return arr


def check_horizon(horizon: Any, *, name: str = "horizon") -> float:
    """``horizon`` as a float in ``(0, MAX_HORIZON]``; :class:`ConfigError` naming ``name`` otherwise."""
    T = real_number(name, horizon, positive=True)
    if T > MAX_HORIZON:
        raise ConfigError(f"`{name}` must be <= {MAX_HORIZON:g} s (got {horizon!r}).")
    return T


def check_tie_tol(value: float) -> None:
    """Refuse a ``tie_tol`` above :data:`MAX_TIE_TOL` (it must already be > 0 and finite)."""
    if value > MAX_TIE_TOL:
        raise ConfigError(
            f"`tie_tol` must be <= {MAX_TIE_TOL:g} s (got {value!r}): it is the window of round-off in "
            "which crossings count as simultaneous, and a wider one merges distinct events."
        )


def check_grid(horizon: float, Ts: float, *, name: str = "Ts") -> int:
    """Samples ``round(horizon / Ts)`` of the grid ``t_k = k Ts``; errors name ``name``.

    The grid must hold at least one sample and at most :data:`MAX_SAMPLES`.
    """
    Ts = real_number(name, Ts, positive=True)
    if Ts > horizon * (1 + 1e-9):
        raise ConfigError(
            f"`{name}` ({Ts!r}) must not exceed the horizon ({horizon!r}): the sample grid would be empty."
        )
    samples = horizon / Ts
    if samples > MAX_SAMPLES:
        raise ConfigError(
            f"`{name}` ({Ts!r}) gives horizon / Ts = {samples:.3g} samples, more than the limit of "
            f"{MAX_SAMPLES:.0e} (hybrid_oc.limits.MAX_SAMPLES); increase `{name}` or shorten the horizon."
        )
    return max(1, int(round(samples)))


def check_sample_memory(samples: int, n: int, m: int, *, name: str = "Ts") -> None:
    """Refuse a sampled run whose stored samples ``(samples + 1) x (n + 3 m)`` floats need
    more than half of this machine's memory."""
    need = (samples + 1) * (n + 3 * m) * 8
    have = physical_memory()
    if need > have // 2:
        raise ConfigError(
            f"the sampled engine would store {need / 2**30:.1f} GiB of samples ((horizon / Ts + 1) x "
            f"(n + 3 m) floats), more than half of this machine's {have / 2**30:.1f} GiB: "
            f"increase `{name}`, shorten the horizon or use the exact engine."
        )


def check_switches(command: Any, horizon: float, *, engine: str, limit: int = MAX_SWITCHES) -> None:
    """Refuse a horizon over which ``command`` switches more than ``limit`` times."""
    count = float(command.switch_count(horizon))
    if count > limit:
        raise ConfigError(
            f"`horizon`: the {engine} engine handles every switch of the command up front, and "
            f"{count:.3g} switches up to horizon={horizon!r} exceed {limit:.0e}; shorten the horizon "
            "or lengthen the command's period."
        )
