"""Precise engine: the exact engine's closed forms in ``mpmath``, a certified event order.

From the paper's initial states, which lie on the ``delta`` lattice, the double-precision
engines meet exact ties: threshold tests ``|xs_m - xs_j| = delta`` (or ``eps``) at jumps
and crossings of two nodes at the same instant. Which way a tie goes is then decided by
round-off (docs/readings.md, "Ties and simultaneous events"). This engine runs the same
closed forms (:mod:`hybrid_oc.precise.machine`) at ``digits`` decimal digits
(``PreciseOptions(digits=50)``), so that

* every crossing time and threshold test that exact arithmetic decides is decided, and
* what is equal to working precision (``10^-(digits-10)`` relative) is a **true tie**,
  resolved by the documented rules: a threshold tie holds (``data_recording`` /
  ``inner_triggering`` not violated), crossings at the same instant are one jump in
  ascending node order (``outer_event_rule``, the jump map steps 1-5); every true tie is
  recorded.

**Inputs are the paper's decimals.** Each float of the scenario (``x0``, ``delta``,
``eps``, the law's gains, the command's parameters, the horizon) is read as the decimal
of its shortest ``repr``: ``x0 = (0.5, -0.3, 0.8, -0.9)`` is ``mpf('0.5'), mpf('-0.3'),
...`` and ``delta = 0.05`` is ``mpf('0.05')``, not the binary roundings of those
decimals. ``x0`` may also be given as strings, integers, ``Fraction`` or ``Decimal``.

:func:`simulate_precise` returns a :class:`~hybrid_oc.precise.result.PreciseResult`
(the sequence in mp numbers, its ties, and a :class:`~hybrid_oc.result.HybridArc`
``engine="precise"`` in ``.arc``); :func:`simulate_precise_arc` returns only the arc (the
engine registry's signature); :func:`hybrid_oc.precise.certify.certify` compares a
double-precision arc with it.
"""

from __future__ import annotations

import heapq
import time as _time
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import numpy as np

from hybrid_oc.automaton import HybridAutomaton
from hybrid_oc.closedform.options import ExactOptions
from hybrid_oc.engines._budget import budget_exceeded, report_progress
from hybrid_oc.errors import ConfigError, SimulationError
from hybrid_oc.limits import MAX_PRECISE_SWITCHES, check_horizon, check_switches
from hybrid_oc.precise.machine import CHECK, CROSS, KINK, PreciseMachine
from hybrid_oc.precise.numbers import MPNumbers
from hybrid_oc.precise.options import PreciseOptions
from hybrid_oc.precise.result import PreciseResult
from hybrid_oc.result import EventTable, HybridArc, TerminationCause
from hybrid_oc.trajectories import ExactTrajectory

__all__ = ["PreciseOptions", "PreciseResult", "simulate_precise", "simulate_precise_arc"]


def _f(v: Any) -> float:
    return float(v)


def simulate_precise(
    automaton: HybridAutomaton,
    x0: Any,
    horizon: Any,
    *,
    options: PreciseOptions | None = None,
    progress: Callable[[float, int], None] | None = None,
    build_arc: bool = True,
) -> PreciseResult:
    """Simulate the closed loop on ``[0, horizon]`` in ``mpmath`` at ``options.digits`` digits.

    Parameters
    ----------
    automaton : HybridAutomaton
        The closed loop (command ``FilteredSquareWave`` or ``Constant``; static or
        orchestrated law, Remarks 3 and 4, ``remark4="max"`` or ``"mirror"``).
    x0 : array_like, shape (n,)
        Initial states: floats are read as the decimals they print as (``0.5``,
        ``-0.3``), strings/``Fraction``/``Decimal``/integers exactly.
    horizon : float or str
        End time ``T`` (events in ``[0, T)``).
    options : PreciseOptions, optional
        ``digits`` and budgets.
    progress : callable, optional
        ``progress(t, events_so_far)`` after each jump.
    build_arc : bool
        Also build the :class:`~hybrid_oc.result.HybridArc` (``result.arc``).

    Returns
    -------
    PreciseResult
        Events in mp numbers and as an :class:`~hybrid_oc.result.EventTable`, every true
        threshold tie and simultaneous jump, near ties, termination, ``stats``
        (``cpu_time`` among them).

    Examples
    --------
    >>> import hybrid_oc as hoc
    >>> from hybrid_oc.engines.precise import PreciseOptions, simulate_precise
    >>> sc = hoc.get_scenario("ex1-setc-a1")
    >>> res = simulate_precise(sc.automaton(), sc.x0, 1.0, options=PreciseOptions(digits=30))
    >>> res.termination.name, len(res) > 0
    ('T_REACHED_END', True)
    """
    opts = options or PreciseOptions()
    if not isinstance(opts, PreciseOptions):
        raise ConfigError(f"`options` must be PreciseOptions (got {type(opts).__name__}).")
    if not isinstance(automaton, HybridAutomaton):
        raise ConfigError(f"`automaton` must be a HybridAutomaton (got {type(automaton).__name__}).")
    nums = MPNumbers(opts.digits)
    T = nums.num(horizon, "horizon")
    if not (nums.ctx.isfinite(T) and T > 0):
        raise ConfigError(f"`horizon` must be > 0 and finite (got {horizon!r}).")
    check_horizon(float(T))
    check_switches(automaton.command, float(T), engine="precise", limit=MAX_PRECISE_SWITCHES)
    x0_mp = nums.vector(x0, automaton.n, "x0")
    x0_float = np.array([float(v) for v in x0_mp])
    start_cpu = _time.process_time()
    start_wall = _time.perf_counter()
    mach = PreciseMachine(automaton, x0_mp, T, opts, nums)
    ties: list[dict] = []
    near_thr: list[dict] = []
    _record_thresholds(mach, list(range(mach.m)), 0, 0, ties, near_thr, opts)
    mach.recompute(list(range(mach.n)), nums.zero)
    heap = mach.queue
    version = mach.version
    switches = mach.switches
    k_sw = 0
    ev_t: list = []
    ev_i: list[int] = []
    ev_j: list[int] = []
    ev_s: list = []
    ev_x: list = []
    ops: list[tuple[float, int, int]] = []
    jump_times: list[float] = []
    jump_mp: list = []
    jump_first: list[int] = []
    simultaneous: list[dict] = []
    grazing: list[dict] = []
    n_kinks = 0
    cause, message = TerminationCause.T_REACHED_END, "The horizon was reached."
    t = nums.zero
    marginal = nums.mpf(10) ** (-(opts.digits - 5))

    def pop():
        return heapq.heappop(heap)

    try:
        while True:
            t_sw = switches[k_sw] if k_sw < len(switches) else T
            while heap and heap[0][4] != version[heap[0][3]]:
                pop()
            if not heap or heap[0][0] >= t_sw:
                if not t_sw < T:
                    break
                t = t_sw
                mach.switch(t)
                ops.append((_f(t), 2, -1))
                k_sw += 1
                continue
            t_e, kind, _, i, _ = pop()
            if kind == CHECK:
                mach.predict(i, t_e)
                continue
            if kind == KINK:
                t = t_e
                mach.rekink(i, t)
                ops.append((_f(t), 1, i))
                n_kinks += 1
                continue
            # a crossing: gather every crossing equal to it to working precision
            t = t_e
            tol = mach.rtol * max(nums.one, abs(t))
            found = {i: t_e}
            deferred = []
            while heap and heap[0][0] <= t + tol:
                te2, kind2, _, i2, v2 = pop()
                if v2 != version[i2]:
                    continue
                if kind2 == CROSS:
                    found.setdefault(i2, te2)
                elif kind2 == CHECK:
                    mach.predict(i2, te2)
                else:
                    deferred.append((te2, kind2, i2, v2))
            nodes = sorted(found)
            jump_index = len(jump_times) + 1
            n_grazing_before = len(mach.grazing)
            vals, slopes = mach.jump(nodes, t, own={q: found[q] for q in nodes if found[q] != t})
            for te2, kind2, i2, v2 in deferred:
                if v2 == version[i2]:
                    mach.push(max(te2, t), kind2, i2)
            first_event = len(ev_t)
            if len(nodes) > 1:
                ts = [found[q] for q in nodes]
                spread = max(ts) - min(ts)
                simultaneous.append(
                    {
                        "jump": jump_index,
                        "first_event": first_event,
                        "time": nums.text(t, 30),
                        "nodes": nodes,
                        "spread": _f(spread),
                        # far above rounding, yet within the tie tolerance: possibly an
                        # asymptotic near tie (two nodes synchronising) that a higher
                        # precision would split (check with confirm_precision)
                        "marginal": bool(spread > marginal * max(nums.one, abs(t))),
                    }
                )
            for tg, ig in mach.grazing[n_grazing_before:]:
                grazing.append({"event": first_event, "node": int(ig), "time": nums.text(tg, 30)})
            _record_thresholds(
                mach,
                sorted({e for q in nodes for e in mach.out_edges(q)}),
                jump_index,
                first_event + len(nodes),
                ties,
                near_thr,
                opts,
            )
            ops.append((_f(t), 0, jump_index - 1))
            jump_times.append(_f(t))
            jump_mp.append(t)
            jump_first.append(first_event)
            ev_t.extend([t] * len(nodes))
            ev_i.extend(nodes)
            ev_j.extend([jump_index] * len(nodes))
            ev_s.extend(slopes)
            ev_x.extend(vals)
            stop = report_progress(progress, _f(t), len(ev_t)) or budget_exceeded(
                _f(t),
                len(ev_t),
                jump_times,
                max_events=opts.max_events,
                zeno_jumps=opts.zeno_jumps,
                zeno_window=opts.zeno_window,
            )
            if stop is not None:
                cause, message = stop
                break
            if opts.max_wall is not None and _time.perf_counter() - start_wall > opts.max_wall:
                cause = TerminationCause.WALL_TIME_EXCEEDED
                message = f"The wall-time limit max_wall={opts.max_wall} s was reached at t = {_f(t)!r}."
                break
    except SimulationError as exc:
        cause, message = TerminationCause.SOLVER_FAILED, str(exc)
    t_final = T if cause is TerminationCause.T_REACHED_END else t
    # near-simultaneous jumps: consecutive jumps closer than near_time (true ties were merged)
    near_sim = []
    for q in range(1, len(jump_mp)):
        gap = jump_mp[q] - jump_mp[q - 1]
        if gap < opts.near_time:
            near_sim.append(
                {
                    "jump": q + 1,
                    # a float64 engine may merge the pair: its ascending node order then
                    # rewrites the sequence from the earlier jump's first event on
                    "first_event": jump_first[q - 1],
                    "gap": _f(gap),
                    "nodes": [int(ev_i[jump_first[q - 1]]), int(ev_i[jump_first[q]])],
                    "time": nums.text(jump_mp[q], 30),
                }
            )
    stats = dict(mach.stats)
    stats.update(
        events=len(ev_t),
        jumps=len(jump_times),
        kinks=n_kinks,
        switches=k_sw,
        cpu_time=_time.process_time() - start_cpu,
        wall_time=_time.perf_counter() - start_wall,
        digits=opts.digits,
    )
    events = EventTable.from_lists(
        [_f(v) for v in ev_t], ev_i, ev_j, [_f(v) for v in ev_s], [_f(v) for v in ev_x]
    )
    arc = None
    if build_arc:
        arc = _build_arc(
            automaton,
            x0_float,
            _f(T),
            _f(t_final),
            events,
            ops,
            cause,
            message,
            opts,
            stats,
            ties,
            simultaneous,
        )
    return PreciseResult(
        digits=opts.digits,
        horizon=_f(T),
        t_final=_f(t_final),
        events=events,
        time=tuple(ev_t),
        x=tuple(ev_x),
        slope=tuple(ev_s),
        threshold_ties=tuple(ties),
        simultaneous=tuple(simultaneous),
        near_simultaneous=tuple(near_sim),
        near_threshold=tuple(near_thr),
        grazing=tuple(grazing),
        termination=cause,
        message=message,
        stats=stats,
        arc=arc,
    )


def _record_thresholds(
    mach: PreciseMachine,
    edges: list[int],
    jump: int,
    first_event: int,
    ties: list,
    near: list,
    opts: PreciseOptions,
) -> None:
    """Record the true and near ties of the threshold tests of ``edges`` (undirected, once)."""
    seen = set()
    for e, name, rel in mach.threshold_margins(edges):
        i, j = mach.src[e], mach.dst[e]
        key = (min(i, j), max(i, j), name)
        if key in seen:
            continue
        seen.add(key)
        a = abs(rel)
        if a <= mach.rtol:
            ties.append(
                {
                    "jump": jump,
                    "first_event": first_event,
                    "edge": [key[0], key[1]],
                    "directed": sorted([e, mach.rev[e]]),
                    "threshold": name,
                    "margin": _f(rel),
                }
            )
        elif a <= opts.near_threshold:
            near.append(
                {
                    "jump": jump,
                    "first_event": first_event,
                    "edge": [key[0], key[1]],
                    "threshold": name,
                    "margin": _f(rel),
                }
            )


def _build_arc(
    aut: HybridAutomaton,
    x0: np.ndarray,
    T: float,
    t_final: float,
    events: EventTable,
    ops: list,
    cause: TerminationCause,
    message: str,
    opts: PreciseOptions,
    stats: dict,
    ties: list,
    simultaneous: list,
) -> HybridArc:
    """The run as a :class:`HybridArc`: the float closed forms replayed at the precise events."""
    xopts = asdict(ExactOptions(history=False, integrals=False))
    traj = ExactTrajectory(
        aut, x0, t_final, np.asarray(ops, float).reshape(-1, 3), events.node, events.x, events.jump - 1, xopts
    )
    st = {k: v for k, v in stats.items() if isinstance(v, int | float)}
    st["threshold_ties"] = len(ties)
    st["simultaneous_jumps"] = len(simultaneous)
    return HybridArc(
        automaton=aut,
        x0=x0,
        horizon=T,
        t_final=t_final,
        events=events,
        trajectory=traj,
        termination=cause,
        message=message,
        engine="precise",
        options=asdict(opts),
        stats=st,
        integrals={},
    )


def simulate_precise_arc(
    automaton: HybridAutomaton,
    x0: Any,
    horizon: float,
    *,
    options: PreciseOptions | None = None,
    progress: Callable[[float, int], None] | None = None,
) -> HybridArc:
    """:func:`simulate_precise` returning only its :class:`~hybrid_oc.result.HybridArc`.

    The signature of the engine registry (:mod:`hybrid_oc.engines`): ``engine="precise"``.
    The arc's ``stats`` count the true ties (``threshold_ties``, ``simultaneous_jumps``);
    the ties themselves are in :func:`simulate_precise`'s result. It has no metric
    integrals (``arc.metrics()`` gives the grid metrics; the exact versions are NaN).
    """
    res = simulate_precise(automaton, x0, horizon, options=options, progress=progress, build_arc=True)
    assert res.arc is not None
    return res.arc
