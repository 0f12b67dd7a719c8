"""Event budget and Zeno test shared by the event-locating engines."""

from __future__ import annotations

from collections.abc import Sequence

from hybrid_oc.result import TerminationCause

__all__ = ["budget_exceeded"]


def budget_exceeded(
    t: float,
    n_events: int,
    jump_times: Sequence[float],
    *,
    max_events: int,
    zeno_jumps: int,
    zeno_window: float,
) -> tuple[TerminationCause, str] | None:
    """``(cause, message)`` if the run must stop after the jump at ``t``, else ``None``.

    Stops when ``n_events >= max_events`` (``EVENT_BUDGET_EXHAUSTED``) or when the last
    ``zeno_jumps`` jumps all fall within ``zeno_window`` seconds (``ZENO_SUSPECTED``).
    """
    if n_events >= max_events:
        return TerminationCause.EVENT_BUDGET_EXHAUSTED, (
            f"The event budget max_events={max_events} was used up at t = {t!r}. "
            "Increase `max_events` or shorten the horizon."
        )
    if len(jump_times) >= zeno_jumps and t - jump_times[-zeno_jumps] < zeno_window:
        return TerminationCause.ZENO_SUSPECTED, (
            f"{zeno_jumps} jumps within {zeno_window} s before t = {t!r}: "
            "the events accumulate (Zeno-like). Check `delta` and the command's "
            "derivative, or relax `zeno_jumps`/`zeno_window`."
        )
    return None
