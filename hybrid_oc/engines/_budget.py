"""Event budget, accumulation (Zeno) test and wall-time limit shared by the engines.

Every engine stops a run that cannot finish in reasonable time with its own
:class:`~hybrid_oc.result.TerminationCause` and a message that says what to do:

* ``EVENT_BUDGET_EXHAUSTED``: ``max_events`` events were reached, or the run is
  projected to need more than :data:`PROJECTION_MARGIN` times ``max_events`` events by
  the horizon (a run at ``delta = 1e-9`` is stopped after its first thousand events
  instead of running for hours). Projected means both at the mean event rate so far and
  at the event rate of the second half of the elapsed time (:func:`projection_exceeds`), from
  :func:`projection_min_events` events on: 1000, and at least
  :data:`PROJECTION_EVENTS_PER_NODE` per node. All of this is for start-up transients: a
  network's first milliseconds are a wave of a few events per node, far faster than the
  run's mean rate. On a Watts-Strogatz network of 10^5 nodes (the scaling benchmark,
  1.9e6 events over 20 s) the mean rate of the first 10^5 events (t = 5 ms) projects
  3.9e8 events, 208 times too many; that of the first 10^6 (t = 0.15 s) 1.3e8, 71 times,
  and the rate of their second half 2.8e7, 15 times;
* ``ZENO_SUSPECTED``: the last ``zeno_jumps`` jumps fell within ``zeno_window`` seconds
  of simulated time (the events accumulate);
* ``WALL_TIME_EXCEEDED``: more than ``max_wall`` seconds of wall time have passed.

A progress callback may also end a run: if it raises :class:`StopRun`, the engine stops
at that point (after the jump or segment it reported) and returns the arc so far with
the exception's cause and message (:func:`report_progress`). The ``hybrid-oc`` command
uses it for Ctrl-C / SIGTERM (``INTERRUPTED``) and for ``--max-wall`` on engines without
a ``max_wall`` option.
"""

from __future__ import annotations

import bisect
import time
from collections.abc import Sequence

import numpy as np

from hybrid_oc.result import TerminationCause

__all__ = [
    "StopRun",
    "budget_exceeded",
    "projected_events",
    "projection_exceeds",
    "projection_limit",
    "projection_min_events",
    "recent_projection",
    "report_progress",
    "wall_exceeded",
]

#: Events before the projection of the event rate is trusted (and see
#: :data:`PROJECTION_EVENTS_PER_NODE`).
MIN_EVENTS_FOR_PROJECTION = 1000

#: Mean events per node before the projection is trusted (a start-up wave is bounded per
#: node; a runaway is not).
PROJECTION_EVENTS_PER_NODE = 10

#: An early stop needs the projected count above this many times ``max_events`` (a
#: projection in between runs on, up to ``max_events`` itself).
PROJECTION_MARGIN = 10.0


class StopRun(Exception):
    """Raised by a progress callback to end the run where it was called, with ``cause``
    (a :class:`~hybrid_oc.result.TerminationCause`) and ``message``: the engine returns
    the arc up to that time, ``t_final`` included."""

    def __init__(self, cause: TerminationCause, message: str) -> None:
        super().__init__(message)
        self.cause, self.message = TerminationCause(cause), str(message)
        if self.cause is TerminationCause.T_REACHED_END:
            raise ValueError("StopRun: a run stopped early cannot have the cause t_reached_end.")


def report_progress(progress, t: float, events: int) -> tuple[TerminationCause, str] | None:
    """Call ``progress(t, events)`` (if any); ``(cause, message)`` if it raised :class:`StopRun`."""
    if progress is None:
        return None
    try:
        progress(t, events)
    except StopRun as stop:
        return stop.cause, stop.message
    return None


def projection_min_events(nodes: int) -> int:
    """Events before the projection is trusted in a network of ``nodes`` nodes."""
    return max(MIN_EVENTS_FOR_PROJECTION, PROJECTION_EVENTS_PER_NODE * int(nodes))


def projection_limit(max_events: int) -> float:
    """The projected count above which a run stops early: ``PROJECTION_MARGIN * max_events``."""
    return PROJECTION_MARGIN * max_events


def projected_events(t: float, n_events: int, horizon: float | None, nodes: int = 0) -> float | None:
    """The event count by ``horizon`` at the mean rate so far, ``n_events * horizon / t``
    (``None`` before :func:`projection_min_events` events, or without a horizon)."""
    if horizon is None or n_events < projection_min_events(nodes) or not t > 0:
        return None
    return n_events * horizon / t


def recent_projection(
    t: float, n_events: int, horizon: float, event_times: Sequence[float] | np.ndarray | None
) -> float:
    """The event count by ``horizon`` at the event rate of the second half of the elapsed
    time, ``(t / 2, t]`` (``event_times``: the sorted times of the ``n_events`` events so
    far; ``None``: the mean rate). Events, not jumps: a start-up wave can be a few jumps
    of many nodes each."""
    if event_times is None or len(event_times) == 0:
        return n_events * horizon / t
    if isinstance(event_times, np.ndarray):
        first_half = int(np.searchsorted(event_times, t / 2, side="right"))
    else:
        first_half = bisect.bisect_right(event_times, t / 2)
    rate = (len(event_times) - first_half) / (t / 2)
    return n_events + rate * (horizon - t)


def projection_exceeds(
    t: float,
    n_events: int,
    horizon: float | None,
    max_events: int,
    nodes: int = 0,
    event_times: Sequence[float] | np.ndarray | None = None,
) -> bool:
    """Whether the projected count is above ``PROJECTION_MARGIN * max_events`` both at
    the mean rate (:func:`projected_events`) and at the recent one
    (:func:`recent_projection`)."""
    limit = projection_limit(max_events)
    projected = projected_events(t, n_events, horizon, nodes)
    if projected is None or not projected > limit:
        return False
    return recent_projection(t, n_events, horizon, event_times) > limit


def wall_exceeded(t: float, start_wall: float | None, max_wall: float | None) -> tuple[TerminationCause, str] | None:
    """``(WALL_TIME_EXCEEDED, message)`` once ``max_wall`` seconds have passed since ``start_wall``."""
    if max_wall is None or start_wall is None:
        return None
    used = time.perf_counter() - start_wall
    if used > max_wall:
        return TerminationCause.WALL_TIME_EXCEEDED, (
            f"The wall-time limit max_wall={max_wall:g} s was reached at t = {float(t)!r} "
            f"({used:.1f} s). Raise `max_wall` or shorten the horizon."
        )
    return None


def budget_exceeded(
    t: float,
    n_events: int,
    jump_times: Sequence[float],
    *,
    max_events: int,
    zeno_jumps: int,
    zeno_window: float,
    horizon: float | None = None,
    start_wall: float | None = None,
    max_wall: float | None = None,
    nodes: int = 0,
    event_times: Sequence[float] | np.ndarray | None = None,
) -> tuple[TerminationCause, str] | None:
    """``(cause, message)`` if the run must stop after the jump at ``t``, else ``None``.

    Stops when ``n_events >= max_events`` or the projected count by ``horizon`` exceeds
    ``PROJECTION_MARGIN`` times it (``EVENT_BUDGET_EXHAUSTED``), when the last ``zeno_jumps`` jumps all fall within
    ``zeno_window`` seconds (``ZENO_SUSPECTED``), or past ``max_wall`` seconds of wall
    time since ``start_wall`` (``WALL_TIME_EXCEEDED``). ``nodes``: the network's size
    (:func:`projection_min_events`); ``event_times``: every event's time so far, sorted
    (:func:`recent_projection`).
    """
    if n_events >= max_events:
        return TerminationCause.EVENT_BUDGET_EXHAUSTED, (
            f"The event budget max_events={max_events} was used up at t = {float(t)!r}. "
            "Increase `max_events` or shorten the horizon."
        )
    if projection_exceeds(t, n_events, horizon, max_events, nodes, event_times):
        mean = projected_events(t, n_events, horizon, nodes)
        projected = min(mean, recent_projection(t, n_events, horizon, event_times))
        return TerminationCause.EVENT_BUDGET_EXHAUSTED, (
            f"{n_events} events by t = {t:.6g} s project at least {projected:.3g} events by the "
            f"horizon {horizon:g} s, more than {PROJECTION_MARGIN:g} x max_events={max_events}. "
            "Increase `delta` or `max_events`, or shorten the horizon."
        )
    if len(jump_times) >= zeno_jumps and t - jump_times[-zeno_jumps] < zeno_window:
        return TerminationCause.ZENO_SUSPECTED, (
            f"{zeno_jumps} jumps within {zeno_window} s before t = {float(t)!r}: "
            "the events accumulate (Zeno-like). Check `delta` and the command's "
            "derivative, or relax `zeno_jumps`/`zeno_window`."
        )
    return wall_exceeded(t, start_wall, max_wall)
