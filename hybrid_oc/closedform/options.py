"""Options of the exact engine."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hybrid_oc.errors import ConfigError
from hybrid_oc.limits import check_tie_tol

__all__ = ["ExactOptions"]


@dataclass(frozen=True)
class ExactOptions:
    """Options of the exact engine (all keyword, validated).

    Parameters
    ----------
    tie_tol : float
        Crossings within this many seconds of the earliest are one simultaneous jump.
    root_xtol : float
        Absolute tolerance of the Newton iteration on event times (plus 4 ulp of ``t``).
    budget : int
        Safe steps per prediction before it is parked as a *check* entry in the queue.
    max_iterations : int
        Search steps (safe steps and monotone advances) of one node since its last
        re-anchoring before the run stops (``SOLVER_FAILED``): a node that creeps towards
        its threshold without crossing it.
    kink_window : float
        Remark 4 ``max`` kinks are searched on ``[0, kink_window / lambda_min]`` after
        each re-anchoring (``lambda_min`` the slowest weight rate).
    max_events : int
        Event budget; the run stops with ``EVENT_BUDGET_EXHAUSTED`` past it, or earlier
        when the event rate projects more than ten times it by the horizon
        (``hybrid_oc/engines/_budget.py``, docs/numerics.md).
    zeno_jumps, zeno_window : int, float
        ``zeno_jumps`` consecutive jumps within ``zeno_window`` seconds stop the run with
        ``ZENO_SUSPECTED``.
    integrals : bool
        Compute the closed-form metric integrals.
    history : bool
        Keep every re-anchoring of a node's closed form and every change of an edge's
        filter (memory ``O(re-anchorings x basis size)``), so that the arc evaluates
        without replaying the run. Off: the arc replays the jump map on every evaluation (memory
        ``O(events + n + m)``, time ``O(events)`` per evaluation).
    compiled : bool
        Run the event loop, the crossing search and the re-anchorings in the compiled
        kernels (:mod:`hybrid_oc.closedform.kernels`, numba; the first call compiles them,
        a few tens of seconds, cached on disk afterwards). Off: the pure-Python
        reference path. Both give the same event tables bit for bit
        (tests/test_exact_kernels.py); only the effort integral is summed in another order
        (~1e-15 relative). A law whose filter inputs or modes the kernels cannot tabulate
        runs on the Python path (``stats["compiled"]`` says which path ran).
    profile : bool
        Measure the time spent per phase (prediction, queue, jump map, re-anchoring and
        evaluation, effort integral) into ``stats["phase_*_s"]``; costs a few percent.
    """

    tie_tol: float = 1e-10
    root_xtol: float = 1e-15
    budget: int = 64
    max_iterations: int = 100_000
    kink_window: float = 50.0
    max_events: int = 10_000_000
    zeno_jumps: int = 200
    zeno_window: float = 1e-9
    integrals: bool = True
    history: bool = True
    compiled: bool = True
    profile: bool = False

    def __post_init__(self) -> None:
        for name in ("tie_tol", "root_xtol", "kink_window", "zeno_window"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v > 0):
                raise ConfigError(f"`{name}` must be > 0 and finite (got {v!r}).")
        check_tie_tol(self.tie_tol)
        for name in ("budget", "max_iterations", "max_events", "zeno_jumps"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ConfigError(f"`{name}` must be an integer >= 1 (got {v!r}).")
        for name in ("integrals", "history", "compiled", "profile"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"`{name}` must be a bool (got {getattr(self, name)!r}).")
