"""Naive baseline for the benchmarks (kept here only, never used by the package).

What a first attempt looks like: ``scipy.integrate.solve_ivp`` with

* one Python event function per node (``|x_i - xs_i| - delta``, terminal),
* a dense ``n x n`` weight matrix rebuilt in every right-hand-side call,
* a fresh ``solve_ivp`` call after every event (restart from the event state),

and no other care: no breakpoints at the command's switching times, no double-crossing
protection, no re-check of the other guards at a restart (only the nodes that
``solve_ivp`` reports jump). It shares the model's jump map
(:func:`hybrid_oc.coupling.apply_broadcasts`) and effective-weight rules
(:class:`hybrid_oc.coupling.EdgeRoles`), so its event count can be checked against the
engines'.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from hybrid_oc.automaton import HybridAutomaton
from hybrid_oc.coupling import apply_broadcasts

__all__ = ["simulate_naive"]


def simulate_naive(
    aut: HybridAutomaton, x0: Any, horizon: float, *, rtol: float = 1e-10, atol: float = 1e-12
) -> dict[str, Any]:
    """Run the naive loop; returns ``{"events", "times", "nodes", "wall_time", "rhs_evaluations"}``."""
    net, law = aut.network, aut.law
    n, m = net.n, net.m
    y, disc = aut.initial_state(x0)
    src, dst = net.src, net.dst
    k = net.k.astype(float)
    cmd = aut.command
    nfev = 0
    times: list[float] = []
    nodes: list[int] = []
    t = 0.0
    start = time.perf_counter()

    def rhs(tt: float, yy: np.ndarray) -> np.ndarray:
        a = aut.roles.effective(yy[n : n + m])
        A = np.zeros((n, n))
        A[src, dst] = a
        xs = disc.xs
        c = float(cmd.value(tt))
        diff = xs[:, None] - xs[None, :]
        u = -((A * diff).sum(axis=1) + k * A.sum(axis=1) * (xs - c))
        da, dth, dga = aut.weight_state_rates(yy, disc)
        return np.concatenate([u, da, dth, dga])

    def make_event(i: int):
        def ev(tt: float, yy: np.ndarray) -> float:
            return abs(yy[i] - disc.xs[i]) - aut.delta

        ev.terminal = True
        ev.direction = 1
        return ev

    events = [make_event(i) for i in range(n)]
    while t < horizon:
        sol = solve_ivp(rhs, (t, horizon), y, method="DOP853", rtol=rtol, atol=atol, events=events)
        nfev += sol.nfev
        if sol.status != 1:
            break
        fired = [i for i in range(n) if sol.t_events[i].size]
        t = float(min(sol.t_events[i][0] for i in fired))
        y = np.asarray(sol.y_events[fired[0]][0], dtype=float)
        who = np.array(sorted(fired), dtype=np.int64)
        apply_broadcasts(net, law, aut.delta, disc, who, y[who], in_place=True)
        times.extend([t] * who.size)
        nodes.extend(who.tolist())
    return {
        "events": len(times),
        "times": np.asarray(times),
        "nodes": np.asarray(nodes, dtype=np.int64),
        "wall_time": time.perf_counter() - start,
        "rhs_evaluations": nfev,
    }
