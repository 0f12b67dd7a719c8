"""Exact event-driven engine: closed form between broadcasts, a priority queue of crossings.

Between two broadcasts every target of the flow is constant, so every weight, the
control signal and the node states are exponential polynomials of the time since an
anchor (:mod:`hybrid_oc.expoly`; the law states its filters' closed form,
:meth:`hybrid_oc.coupling.CouplingLaw.filter_closed_form`). The state of the engine is a
:class:`~hybrid_oc.closedform.machine.ClosedFormMachine`; each node's next guard crossing
is found by a certified search (:mod:`hybrid_oc.closedform.crossing`) and kept in a
priority queue (:mod:`hybrid_oc.closedform.queue`). This module is the driver: it pops
the earliest event, merges every crossing within ``tie_tol`` seconds into one jump
(ascending node order), applies it, re-predicts the nodes it touched, re-anchors the
leaders at the command's switching times, and stops on the horizon, the event budget or
the accumulation test. docs/numerics.md, "Exact engine", explains the method.

Result
------
The :class:`~hybrid_oc.result.HybridArc` stores no dense grid: its trajectory
(:class:`~hybrid_oc.trajectories.ExactTrajectory`) keeps the initial state, the event
table and a log of the other state-changing operations (kinks, command switches),
``O(events + n + m)``, and replays the same closed forms in one forward pass on demand.
The metric integrals are exact closed forms, no quadrature.

Two implementations of the loop, with identical event tables (tests/test_exact_kernels.py):
``ExactOptions(compiled=True)`` (default) runs it in numba kernels
(:func:`hybrid_oc.closedform.kernels.run_events`), which return to Python only to drain
their output buffers, to stop, or for the progress callback (after every 256th jump);
``compiled=False`` runs the pure-Python loop below. 8-9 us of CPU per event on the
Watts-Strogatz benchmark at 10^3-10^4 nodes and 13 us at 10^5, against 0.4-0.6 ms for the
Python loop (benchmarks/results_exact.md).

Broadcast rules (:mod:`hybrid_oc.trigger`, docs/triggers.md): ``constant``, ``exponential``
and ``relative`` (``ENGINE_TRIGGERS["exact"]``), each in closed form. The paper's constant
rule ``|x_i - xs_i| >= delta`` with the automaton's ``delta`` runs on either loop. Any other
of them runs on the Python loop, chosen automatically (the compiled kernels implement
the constant rule only; ``arc.stats["loop"]`` is ``"python"`` or ``"compiled"``), with a
threshold piece per node (:mod:`hybrid_oc.closedform.crossing`): the exponential rule
``c0 + c1 exp(-alpha t)`` (Seyboth, Dimarogonas, Johansson 2013) as one decaying
exponential from the node's anchor; the relative rule ``sigma |z_i| + floor``
(Dimarogonas, Frazzoli, Johansson 2012; floor: Garcia, Cao, Casbeer 2014) constant
between broadcasts of ``i`` and its neighbours, except for a leader under a moving
command, where ``z_i = p_i - q_i c(t)`` carries the command's closed form. A jump
re-anchors the broadcasting nodes and their neighbours, so every relative threshold a
broadcast moves is re-predicted; a node whose guard is then ``>= 0`` fires at once, in a
later jump at the same instant (as the continuous engine's cascade). Without a floor the
relative rule can accumulate: the Zeno test and the event budget stop the run. A rule
without a closed form (``dynamic``) is refused with a :class:`ConfigError` naming it.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import numpy as np

from hybrid_oc.automaton import HybridAutomaton
from hybrid_oc.closedform.kernels_status import (
    RUN_BATCH,
    RUN_BUDGET,
    RUN_DRAIN,
    RUN_ERROR,
    RUN_PROJECTED,
    RUN_ZENO,
    STEPS_PER_BATCH,
)
from hybrid_oc.closedform.machine import ClosedFormMachine
from hybrid_oc.closedform.options import ExactOptions
from hybrid_oc.closedform.queue import CHECK, CROSS, KINK
from hybrid_oc.engines import ENGINE_TRIGGERS
from hybrid_oc.engines._budget import (
    budget_exceeded,
    projection_exceeds,
    projection_limit,
    projection_min_events,
    report_progress,
)
from hybrid_oc.errors import ConfigError, SimulationError
from hybrid_oc.limits import check_horizon
from hybrid_oc.result import EventTable, HybridArc, TerminationCause
from hybrid_oc.trajectories import ExactTrajectory

__all__ = ["ExactOptions", "simulate_exact"]

#: The compiled loop returns to Python after every this-many-th jump (progress callback,
#: projected event budget); the Python loop checks the projection after the same jumps.
_PROGRESS_BATCH = 256


# --------------------------------------------------------------------------- the engine
def simulate_exact(
    automaton: HybridAutomaton,
    x0: Any,
    horizon: float,
    *,
    options: ExactOptions | None = None,
    progress: Callable[[float, int], None] | None = None,
) -> HybridArc:
    """Simulate the closed loop on ``[0, horizon]`` in closed form between broadcasts.

    Parameters
    ----------
    automaton : HybridAutomaton
        The closed loop (command: ``FilteredSquareWave`` or ``Constant``).
    x0 : array_like, shape (n,)
        Initial node states (``xs(0) = x0``, not an event).
    horizon : float
        End time ``T``; events are reported in ``[0, T)``.
    options : ExactOptions, optional
        Tolerances and budgets.
    progress : callable, optional
        Called as ``progress(t, events_so_far)`` after each jump (by the compiled loop:
        after every 256th jump, and at a stop).

    Returns
    -------
    HybridArc
        ``engine="exact"``, trajectory :class:`ExactTrajectory`; ``stats`` has
        ``wall_time``, ``events``, ``intervals``, ``root_solves``, ``loop``
        (``"compiled"`` or ``"python"``: rules other than the paper's constant one run
        on the Python loop) and more.

    Raises
    ------
    ConfigError
        For a broadcast rule the engine does not run (``dynamic``), naming it.

    Examples
    --------
    >>> import hybrid_oc
    >>> arc = hybrid_oc.simulate("ex1-setc-a1", engine="exact", horizon=2.0)
    >>> arc.engine, arc.termination.name
    ('exact', 'T_REACHED_END')
    """
    opts = options or ExactOptions()
    T = check_horizon(horizon)
    if not isinstance(automaton, HybridAutomaton):
        raise ConfigError(f"`automaton` must be a HybridAutomaton (got {type(automaton).__name__}).")
    start_wall = _time.perf_counter()
    aut = automaton
    aut.require_trigger("exact", ENGINE_TRIGGERS["exact"])
    mach = ClosedFormMachine(aut, x0, T, opts, predict=True)
    n = aut.n
    try:
        mach.recompute(np.arange(n), 0.0)
    except SimulationError as exc:  # a first crossing search that stalls: an arc at t = 0
        mach.stats["loop"] = "compiled" if mach.compiled else "python"
        if mach.compiled:
            mach.drain_logs()  # the anchor records of the nodes set up before the stall
        no_events = EventTable.from_lists([], [], [], [], [])
        return _finish(
            mach, aut, x0, T, opts, start_wall, TerminationCause.SOLVER_FAILED, str(exc), 0.0, no_events,
            np.empty((0, 3)),
        )
    if mach.compiled:
        mach.stats["loop"] = "compiled"
        return _finish(mach, aut, x0, T, opts, start_wall, *_run_compiled(mach, opts, progress))
    st = mach.stats
    st["loop"] = "python"
    queue = mach.queue
    heap = queue.heap
    version = mach.version
    switches = mach.command_ep.switches
    k_sw = 0
    ev_t: list[float] = []
    ev_i: list[int] = []
    ev_j: list[int] = []
    ev_s: list[float] = []
    ev_x: list[float] = []
    ops: list[tuple[float, int, int]] = []
    jump_times: list[float] = []
    cause, message = TerminationCause.T_REACHED_END, "The horizon was reached."
    tie = opts.tie_tol
    compact_at = 8 * n + 4096
    t = 0.0
    steps = 0  # since the last progress call (STEPS_PER_BATCH, as the compiled loop)
    try:
        while True:
            if steps >= STEPS_PER_BATCH:  # however few the jumps, back to the callback
                steps = 0
                stop = report_progress(progress, t, len(ev_t))
                if stop is not None:
                    cause, message = stop
                    break
            steps += 1
            t_sw = switches[k_sw] if k_sw < len(switches) else T
            queue.drop_stale_head(version)
            if len(queue) > compact_at:
                queue.compact(version)  # drop superseded predictions: the queue stays O(n)
                st["queue_compactions"] += 1
            if not heap or heap[0][0] >= t_sw:
                if t_sw >= T:
                    break
                t = t_sw
                mach.switch(t)
                ops.append((t, 2, -1))
                st["switches"] += 1
                k_sw += 1
                continue
            t_e, kind, _, i, _ = queue.pop()
            if kind == CHECK:
                mach._predict(i, t_e)
                continue
            if kind == KINK:
                t = t_e
                mach.kink(i, t)
                ops.append((t, 1, i))
                st["kinks"] += 1
                continue
            # a crossing: gather the tie window
            t = t_e
            nodes = {i}
            deferred = []
            while heap and heap[0][0] <= t + tie:
                te2, kind2, _, i2, v2 = queue.pop()
                if v2 != version[i2]:
                    continue
                if kind2 == CROSS:
                    nodes.add(i2)
                elif kind2 == CHECK:
                    mach._predict(i2, te2)
                else:
                    deferred.append((te2, kind2, i2, v2))
            nodes_arr = np.array(sorted(nodes), dtype=np.int64)
            jump_index = len(jump_times)
            xv, slopes = mach.jump(nodes_arr, t)
            for te2, kind2, i2, v2 in deferred:
                if v2 == version[i2]:
                    queue.push(max(te2, t), kind2, i2, int(version[i2]))
            ops.append((t, 0, jump_index))
            jump_times.append(t)
            ev_t.extend([t] * nodes_arr.size)
            ev_i.extend(nodes_arr.tolist())
            ev_j.extend([jump_index + 1] * nodes_arr.size)
            ev_s.extend(slopes.tolist())
            ev_x.extend(np.asarray(xv).tolist())
            steps = 0
            stop = report_progress(progress, t, len(ev_t)) or budget_exceeded(
                t,
                len(ev_t),
                jump_times,
                max_events=opts.max_events,
                zeno_jumps=opts.zeno_jumps,
                zeno_window=opts.zeno_window,
            )
            if stop is None and len(jump_times) % _PROGRESS_BATCH == 0:
                stop = _projected_stop(t, len(ev_t), T, opts, aut.n, ev_t)
            if stop is not None:
                cause, message = stop
                break
    except SimulationError as exc:
        cause, message = TerminationCause.SOLVER_FAILED, str(exc)
    events = EventTable.from_lists(ev_t, ev_i, ev_j, ev_s, ev_x)
    return _finish(mach, aut, x0, T, opts, start_wall, cause, message, t, events, np.asarray(ops, float).reshape(-1, 3))


def _projected_stop(
    t: float, n_events: int, horizon: float, opts: ExactOptions, nodes: int, event_times: Any
) -> tuple[TerminationCause, str] | None:
    """The projected event budget (engines/_budget.py), checked after every
    ``_PROGRESS_BATCH``-th jump by both loops (``event_times``: every event's time so far)."""
    if projection_exceeds(t, n_events, horizon, opts.max_events, nodes, event_times):
        return budget_exceeded(
            float(t), n_events, [], max_events=opts.max_events, zeno_jumps=opts.zeno_jumps,
            zeno_window=opts.zeno_window, horizon=horizon, nodes=nodes, event_times=event_times,
        )  # fmt: skip
    return None


class _Times:
    """A growing array of floats (amortised doubling): the event times the projection
    searches after every batch (the event chunks themselves would be searched chunk by
    chunk, and a run can return after every 256th jump)."""

    def __init__(self) -> None:
        self._buf = np.empty(1024)
        self._n = 0

    def extend(self, values: np.ndarray) -> None:
        k = self._n + values.size
        if k > self._buf.size:
            grown = np.empty(max(2 * self._buf.size, k))
            grown[: self._n] = self._buf[: self._n]
            self._buf = grown
        self._buf[self._n : k] = values
        self._n = k

    def view(self) -> np.ndarray:
        return self._buf[: self._n]


def _run_compiled(
    mach: ClosedFormMachine, opts: ExactOptions, progress: Callable[[float, int], None] | None
) -> tuple[TerminationCause, str, float, EventTable, np.ndarray]:
    """The event loop in the compiled kernels (:func:`hybrid_oc.closedform.kernels.run_events`):
    the same loop as above, run in batches between which the buffers are drained."""
    chunks: list[tuple[np.ndarray, ...]] = []
    op_chunks: list[np.ndarray] = []
    n_events = 0
    # The loop returns to Python after every _PROGRESS_BATCH-th jump of the run (progress
    # lines, and the projection of the event count by the horizon, which stops runaway
    # runs early; the Python loop checks it after the same jumps).
    batch = _PROGRESS_BATCH
    mach.configure_batches(progress is not None, projection_min_events(mach.n), projection_limit(opts.max_events))
    cause, message = TerminationCause.T_REACHED_END, "The horizon was reached."
    loop_cpu = 0.0
    projected_stop = None
    et = _Times()  # every event's time so far (the recent rate of the projection)
    while True:
        c0 = _time.thread_time()
        status = mach.run_events(batch)
        loop_cpu += _time.thread_time() - c0
        mach.drain_logs()
        ev = mach.take_events()
        if ev[0].size:
            chunks.append(ev)
            n_events += ev[0].size
            et.extend(ev[0])
        op_chunks.append(mach.take_ops())
        t = mach.current_time
        if status in (RUN_BATCH, RUN_PROJECTED):
            requested = report_progress(progress, t, n_events)
            if requested is not None:
                projected_stop = requested
                break
        if status == RUN_BATCH:
            continue
        if status == RUN_PROJECTED:  # the mean rate projects too many: the recent rate too?
            projected_stop = _projected_stop(t, n_events, mach.horizon, opts, mach.n, et.view())
            if projected_stop is None:
                continue
            break
        if status == RUN_DRAIN:
            continue
        break
    if projected_stop is not None:
        cause, message = projected_stop
    elif status in (RUN_BUDGET, RUN_ZENO):
        report_progress(progress, t, n_events)  # the budget stops the run anyway
        ops_all = np.concatenate(op_chunks)
        jump_times = ops_all[ops_all[:, 1] == 0, 0].tolist()
        stop = budget_exceeded(
            np.float64(t),  # the Python loop's time is a numpy scalar there (same message)
            n_events,
            jump_times,
            max_events=opts.max_events,
            zeno_jumps=opts.zeno_jumps,
            zeno_window=opts.zeno_window,
        )
        assert stop is not None
        cause, message = stop
    elif status == RUN_ERROR:
        try:
            mach.raise_stalled()
        except SimulationError as exc:
            cause, message = TerminationCause.SOLVER_FAILED, str(exc)
    if chunks:
        cols = [np.concatenate(c) for c in zip(*chunks, strict=True)]
    else:
        cols = [np.empty(0), np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0), np.empty(0)]
    events = EventTable.adopt(*cols)  # the concatenated columns are this table's own
    mach.stats["loop_cpu_s"] = loop_cpu  # CPU time of this thread inside the compiled event loop
    return cause, message, t, events, np.concatenate(op_chunks)


def _finish(
    mach: ClosedFormMachine,
    aut: HybridAutomaton,
    x0: Any,
    T: float,
    opts: ExactOptions,
    start_wall: float,
    cause: TerminationCause,
    message: str,
    t: float,
    events: EventTable,
    ops: np.ndarray,
) -> HybridArc:
    """Integrals, statistics and the arc (both paths)."""
    t_final = T if cause is TerminationCause.T_REACHED_END else t
    integrals: dict[str, Any] = {}
    if opts.integrals:
        mach.close_effort(t_final)
        integrals = {
            "sq_err": _sq_err(mach, events.time, events.node, events.x, t_final, aut.network.n, x0),
            "effort": mach.effort,
        }
    mach.sync_stats()
    st = mach.stats
    st["events"] = len(events)
    st["jumps"] = int(np.count_nonzero(ops[:, 1] == 0))
    st["intervals"] = len(ops) + 1
    st["wall_time"] = _time.perf_counter() - start_wall
    st["rhs_evaluations"] = st["closed_form_evaluations"]
    if opts.profile:
        for phase, sec in mach.phase_seconds(st["wall_time"]).items():
            st[f"phase_{phase}_s"] = sec
    traj = ExactTrajectory(
        aut,
        np.asarray(x0, float),
        t_final,
        ops,
        events.node,
        events.x,
        events.jump - 1,
        asdict(opts),
        node_log=mach.node_log,
        edge_log=mach.edge_log,
    )
    return HybridArc(
        automaton=aut,
        x0=np.asarray(x0, dtype=float).copy(),
        horizon=T,
        t_final=float(t_final),
        events=events,
        trajectory=traj,
        termination=cause,
        message=message,
        engine="exact",
        options=asdict(opts),
        stats=st,
        integrals=integrals,
    )


def _sq_err(mach: ClosedFormMachine, ev_t: Any, ev_i: Any, ev_x: Any, T: float, n: int, x0: Any) -> np.ndarray:
    """``int_0^T (xs_i - c)^2 dt`` per node, in closed form (``xs_i`` piecewise constant).

    The command's integrals are evaluated once per event time (and at 0 and ``T``): every
    segment starts and ends at one of these; the segments are summed in one compiled pass
    (:func:`hybrid_oc.closedform.kernels.squared_error_sums`).
    """
    from hybrid_oc.closedform.kernels import squared_error_sums

    t = np.ascontiguousarray(ev_t, dtype=float)
    i = np.ascontiguousarray(ev_i, dtype=np.int64)
    xv = np.ascontiguousarray(ev_x, dtype=float)
    if not np.all(t[1:] >= t[:-1]):  # each node's events in time order
        order = np.lexsort((t, i))
        t, i, xv = t[order], i[order], xv[order]
    cum1, cum2 = mach.command_ep.cumulative(np.concatenate([t, [0.0, T]]))
    x0v = np.array(x0, dtype=float, copy=True).reshape(n)
    return squared_error_sums(
        t, i, xv, cum1[:-2], cum2[:-2], x0v, float(cum1[-2]), float(cum2[-2]), float(cum1[-1]), float(cum2[-1]), float(T)
    )
