"""Return codes of the compiled event loop (:func:`hybrid_oc.closedform.kernels.run_events`).

A module of its own so that the driver can test them without importing numba.
"""

from __future__ import annotations

__all__ = ["RUN_BATCH", "RUN_BUDGET", "RUN_DONE", "RUN_DRAIN", "RUN_ERROR", "RUN_PROJECTED", "RUN_ZENO", "STEPS_PER_BATCH"]

#: The horizon was reached.
RUN_DONE = 0
#: An output buffer may not hold one more operation: drain and call again.
RUN_DRAIN = 1
#: The batch of jumps asked for is done (progress callback): call again.
RUN_BATCH = 2
#: ``max_events`` events, after the jump that reached it.
RUN_BUDGET = 3
#: ``zeno_jumps`` jumps within ``zeno_window`` seconds.
RUN_ZENO = 4
#: A stalled crossing search (a grazing contact): the run stops.
RUN_ERROR = 5
#: The event rate so far projects more than max_events by the horizon (checked after
#: every batch of jumps, engines/_budget.py).
RUN_PROJECTED = 6

#: With a progress callback, the loop also returns ``RUN_BATCH`` after this many steps of
#: any kind (command switches, Remark 4 kinks, re-predictions, jumps) since its last
#: return: a run whose broadcasts are rare (hours of command switches between two jumps)
#: still reports progress, and a wall-time limit or an interruption stops it.
STEPS_PER_BATCH = 4096
