"""Inter-event bounds of the broadcast rules and accumulation (Zeno) evidence.

The counterpart of :mod:`analysis.zeno` (Theorem 2's ``delta / sup|u_i|``) for every rule
of :mod:`hybrid_oc.trigger`:

* :func:`check_trigger_bounds` measures, per node, every inter-event time (the first
  from ``t = 0``, where ``xs(0) = x(0)`` plays the role of a broadcast) and compares it
  with the rule's own lower bound :meth:`~hybrid_oc.trigger.TriggerRule.inter_event_bound`,
  ``event_margin(t_end) / sup_{[t_start, t_end]} |u_i|``. ``sup|u_i|`` is measured on the
  arc: both one-sided values at every jump inside the interval and a uniform grid; an
  interval that seems to violate the bound is re-sampled finely before it is reported
  (exact for piecewise-constant ``u``, an estimate otherwise). The margin reads ``|z_i|``
  in force at the event (the smaller of the values before and after a simultaneous
  neighbour broadcast) and ``eta_i`` at the event (dynamic rule: as the engine recorded
  it in the event table; its a-priori lower bound when the arc carries no ``eta``). A violation is a simulator bug (an event
  located too early) or a wrong bound, and is reported as such.
* :func:`accumulation_report` tests any event table for an accumulation point: per node
  and over all jump instants (:func:`tail_accumulation`: a tail of geometrically
  shrinking inter-event times whose sum converges where the arc stops, before the
  horizon, or inter-event times at the time resolution), with the event rate per unit time and
  its growth at the end of the run as supporting evidence. Where the rule's bound holds
  on every interval and is positive (:func:`check_trigger_bounds`), accumulation is
  excluded and the heuristic's verdict is reported, not counted.
* :func:`rule_conditions` lists the papers' parameter conditions that are not validated
  when a rule is built (they involve the network or are convergence conditions).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from analysis._results import ConditionCheck, Evidence, ResultMixin, format_rows
from analysis.zeno import AccumulationTest, inter_event_prologue, inter_event_times
from hybrid_oc.closed_loop import closed_loop_dense
from hybrid_oc.errors import ConfigError
from hybrid_oc.network import Network
from hybrid_oc.trigger import (
    DynamicTrigger,
    ExponentialThreshold,
    RelativeThreshold,
    broadcasts_in_force,
    disagreement,
    trigger_from_dict,
)

__all__ = [
    "AccumulationReport",
    "TriggerBoundReport",
    "accumulation_report",
    "check_trigger_bounds",
    "exponential_rate_condition",
    "rule_conditions",
    "tail_accumulation",
]


# --------------------------------------------------------------------------- accumulation
def tail_accumulation(
    event_times: Any,
    *,
    node: int = 0,
    t_final: float,
    horizon: float | None = None,
    t0: float = 0.0,
    min_run: int = 6,
    max_ratio: float = 0.9,
    time_resolution: float = 1e-12,
    end_slack: float = 10.0,
) -> AccumulationTest:
    """Does one sequence of event times end at an accumulation point?

    Suspected when

    * an inter-event time is at the time resolution (``<= time_resolution max(1, t)``), or
    * the sequence ends with at least ``min_run`` strictly shrinking inter-event times
      whose ratio over the *last* ``min_run`` of them (the median of the consecutive
      ratios ``tau_(k+1) / tau_k``, not moved by one outlier gap) is ``r <= max_ratio``,
      their sum converges to ``t* = t_last + tau_last r / (1 - r)``, the arc did not get
      past it (``t_final <= t* + end_slack tau_last``), and ``t*`` lies before the horizon
      (or the arc stopped early).

    Unlike :func:`analysis.zeno.detect_accumulation` the ratio is fitted on the last
    ``min_run`` intervals only, so a slowly decreasing tail after one long interval (a
    decaying threshold) is not mistaken for an accumulation.

    Examples
    --------
    >>> k = np.arange(1, 30)
    >>> res = tail_accumulation(1.0 - 0.5**k, t_final=1.0, horizon=2.0)
    >>> res.suspected, round(res.projected_limit, 6), round(res.ratio, 3)
    (True, 1.0, 0.5)
    """
    hz = float(t_final if horizon is None else horizon)
    t, tau, min_tau, early = inter_event_prologue(event_times, node, t0, time_resolution)
    if early is not None:
        return early
    tail = 1
    while tail < tau.size and tau[tau.size - 1 - tail] > tau[tau.size - tail]:
        tail += 1
    if tail < max(min_run, 2):
        return AccumulationTest(
            node,
            False,
            int(tail),
            float(t[-1]),
            math.nan,
            math.inf,
            min_tau,
            f"the table ends with {tail} shrinking inter-event times (< {min_run})",
        )
    seg = tau[-min(tail, max(min_run, 2)) :]
    r = float(np.median(seg[1:] / seg[:-1]))
    lim = float(t[-1] + seg[-1] * r / (1 - r)) if r < 1 else math.inf
    stopped_early = t_final < hz * (1 - 1e-12)
    at_limit = t_final <= lim + end_slack * seg[-1]
    before_horizon = lim <= hz or stopped_early
    suspected = r <= max_ratio and at_limit and before_horizon
    if suspected:
        reason = (
            f"the table ends with {tail} shrinking inter-event times (last ratio {r:.3g}) summing to "
            f"t* = {lim:.10g}, where the arc stops (t_final = {t_final:.10g})"
        )
    elif r > max_ratio:
        reason = f"shrinking tail of {tail} with ratio {r:.3g} > {max_ratio:g}: not geometric enough"
    elif not at_limit:
        reason = f"shrinking tail of {tail} projects t* = {lim:.6g}, before the arc's end: transient"
    else:
        reason = f"shrinking tail of {tail} projects t* = {lim:.6g}, beyond the horizon {hz:.6g}"
    return AccumulationTest(node, bool(suspected), int(tail), float(t[-1]), r, lim, min_tau, reason)


@dataclass(frozen=True)
class AccumulationReport(ResultMixin):
    """Accumulation-point evidence on an event table.

    Attributes
    ----------
    n : int
    t_final : float
        Where the arc stops.
    horizon : float
        Requested horizon (``t_final`` if unknown).
    per_node : list of AccumulationTest
    jumps : AccumulationTest
        The same test over the distinct jump instants of all nodes (``node = -1``).
    rate_edges, rate_counts : ndarray
        Event-rate histogram (all nodes), shapes (B+1,) and (B,).
    rate_growth : float
        Events per unit time in the last non-empty bin over the median of the
        non-empty bins (``nan`` with fewer than 2 non-empty bins).
    suspected : bool
    accumulation_time : float
        Smallest projected accumulation point among the suspected tests (``nan`` if none).
    reason : str
    """

    n: int
    t_final: float
    horizon: float
    per_node: list
    jumps: AccumulationTest
    rate_edges: np.ndarray
    rate_counts: np.ndarray
    rate_growth: float
    suspected: bool
    accumulation_time: float
    reason: str

    def check(self) -> ConditionCheck:
        """``trigger.accumulation``: holds when no accumulation is suspected."""
        mt = min((a.min_tau for a in self.per_node), default=math.inf)
        return ConditionCheck(
            "trigger.accumulation",
            not self.suspected,
            mt,
            0.0,
            mt,
            ">=",
            Evidence.MEASURED,
            "Zeno behaviour",
            self.reason,
        )

    def format_table(self) -> str:
        rows = [
            [a.node, a.suspected, a.run_length, a.ratio, a.projected_limit, a.min_tau, a.reason]
            for a in [*self.per_node, self.jumps]
        ]
        head = ["node", "suspected", "run", "ratio", "limit", "min tau", "reason"]
        return format_rows(head, rows, max_width=80) + f"\nverdict: {self.reason}"


def accumulation_report(
    times: Any,
    nodes: Any,
    n: int,
    t_final: float,
    *,
    horizon: float | None = None,
    min_run: int = 6,
    max_ratio: float = 0.9,
    time_resolution: float = 1e-12,
    end_slack: float = 10.0,
    rate_bins: int = 50,
    lower_bound: float | None = None,
) -> AccumulationReport:
    """Accumulation-point (Zeno) evidence on any event table.

    With ``lower_bound``, a positive lower bound that every inter-event time of every
    node respects on the arc (a rule's inter-event bound that holds, e.g.
    :func:`check_trigger_bounds`), accumulation is excluded: each node has at most
    ``t_final / lower_bound`` events. No test is then ``suspected``; a test the
    gap-ratio heuristic flagged says so in its reason. The heuristic decides only
    without such a bound.

    Parameters
    ----------
    times, nodes : array_like, shape (E,)
        The event table (any order; ``arc.events.time``, ``arc.events.node``).
    n : int
    t_final : float
        Where the arc stops (an engine that stopped on a Zeno cause stops near the
        accumulation point).
    horizon : float, optional
        Requested horizon, for the report.
    min_run, max_ratio, time_resolution, end_slack
        As in :func:`tail_accumulation`.
    rate_bins : int
        Bins of the event-rate histogram over ``[0, t_final]``.
    lower_bound : float, optional
        Proven positive lower bound on every inter-event time on the arc (ignored unless
        ``> time_resolution max(1, t_final)``).

    Examples
    --------
    >>> k = np.arange(1, 40)
    >>> rep = accumulation_report(1.0 - 0.5**k, np.zeros(k.size, int), 2, t_final=1.0)
    >>> rep.suspected, round(rep.accumulation_time, 6)
    (True, 1.0)
    """
    t = np.asarray(times, dtype=float).ravel()
    nd = np.asarray(nodes, dtype=np.int64).ravel()
    if t.shape != nd.shape:
        raise ConfigError(f"`times` and `nodes` must have equal length (got {t.size}, {nd.size}).")
    if nd.size and (nd.min() < 0 or nd.max() >= n):
        raise ConfigError(f"`nodes` must lie in 0..{n - 1}.")
    t_final = float(t_final)
    hz = t_final if horizon is None else float(horizon)
    kw = {
        "t_final": t_final,
        "horizon": hz,
        "min_run": min_run,
        "max_ratio": max_ratio,
        "time_resolution": time_resolution,
        "end_slack": end_slack,
    }
    per_node = [tail_accumulation(t[nd == i], node=i, **kw) for i in range(n)]
    jumps = tail_accumulation(np.unique(t), node=-1, **kw)
    excluded = (
        lower_bound is not None
        and math.isfinite(lower_bound)
        and lower_bound > time_resolution * max(1.0, abs(t_final))
    )
    if excluded:

        def _excl(a: AccumulationTest) -> AccumulationTest:
            if not a.suspected:
                return a
            why = (
                f"excluded: every inter-event time >= {lower_bound:.4g} s > 0 (the rule's bound holds); "
                f"the gap-ratio heuristic alone: {a.reason}"
            )
            return dataclasses.replace(a, suspected=False, reason=why)

        per_node = [_excl(a) for a in per_node]
        jumps = _excl(jumps)
    width = max(t_final, 1e-300) / rate_bins
    edges = np.linspace(0.0, max(t_final, 1e-300), rate_bins + 1)
    counts, _ = np.histogram(t, bins=edges)
    nz = np.flatnonzero(counts)
    growth = float(counts[nz[-1]] / np.median(counts[nz])) if nz.size >= 2 else math.nan
    tests = [a for a in [*per_node, jumps] if a.suspected]
    suspected = bool(tests)
    if suspected:
        when = min(a.projected_limit for a in tests)
        reason = "accumulation suspected: " + "; ".join(
            f"{'jumps' if a.node < 0 else f'node {a.node}'}: {a.reason}" for a in tests
        )
        if math.isfinite(growth):
            reason += (
                f"; event rate in the last bin {growth:.3g}x the median ({counts[nz[-1]] / width:.4g}/s)"
            )
    elif excluded:
        when = math.nan
        flagged = [a for a in [*per_node, jumps] if a.reason.startswith("excluded")]
        reason = (
            f"no accumulation: excluded by the rule's inter-event bound (every inter-event time "
            f">= {lower_bound:.4g} s > 0 on the arc)"
            + (
                "; the gap-ratio heuristic, which only decides without such a bound, flagged "
                + ", ".join("jumps" if a.node < 0 else f"node {a.node}" for a in flagged)
                if flagged
                else ""
            )
        )
    else:
        when = math.nan
        reason = "no accumulation: no tail of geometrically shrinking inter-event times converging where the arc stops"
    return AccumulationReport(
        n=n,
        t_final=t_final,
        horizon=hz,
        per_node=per_node,
        jumps=jumps,
        rate_edges=edges,
        rate_counts=counts,
        rate_growth=growth,
        suspected=suspected,
        accumulation_time=float(when),
        reason=reason,
    )


# --------------------------------------------------------------------------- bounds
def _sorted_eval(fn: Any, times: np.ndarray) -> np.ndarray:
    """``fn`` (which wants sorted times) at arbitrary ``times``, rows in the input order."""
    if times.size == 0:
        return np.empty((0, 0))
    order = np.argsort(times, kind="stable")
    vals = np.asarray(fn(times[order]), dtype=float)
    if vals.ndim == 1:
        vals = vals[None, :]
    out = np.empty_like(vals)
    out[order] = vals
    return out


def _sup_speed(
    arc: Any, i: int, starts: np.ndarray, ends: np.ndarray, jumps: np.ndarray, n_sub: int
) -> np.ndarray:
    """``max |u_i|`` on each ``[starts[k], ends[k]]``: grid plus both sides of inner jumps."""
    K = ends.size
    if K == 0:
        return np.empty(0)
    frac = np.linspace(0.0, 1.0, n_sub + 1)
    grid = starts[:, None] + (ends - starts)[:, None] * frac
    lo = np.searchsorted(jumps, starts, side="right")
    hi = np.searchsorted(jumps, ends, side="left")
    cnt = np.maximum(hi - lo, 0)
    jid = np.repeat(np.arange(K), cnt)
    jt = (
        jumps[np.concatenate([np.arange(a, b) for a, b in zip(lo, hi, strict=True)])]
        if cnt.sum()
        else np.empty(0)
    )
    ids = np.repeat(np.arange(K), n_sub)
    right_t = np.concatenate([grid[:, :-1].ravel(), jt])
    right_id = np.concatenate([ids, jid])
    left_t = np.concatenate([grid[:, 1:].ravel(), jt])
    left_id = np.concatenate([ids, jid])
    speed = np.zeros(K)
    np.maximum.at(speed, right_id, np.abs(_sorted_eval(arc.u, right_t)[:, i]))
    np.maximum.at(speed, left_id, np.abs(_sorted_eval(arc.u_left, left_t)[:, i]))
    return speed


def _in_force(arc: Any, t: np.ndarray, nd: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Candidate broadcasts in force when each event row's node fired, and the command.

    With the table's ``jump`` and ``x`` columns: the exact ones
    (:func:`hybrid_oc.trigger.broadcasts_in_force`). Without: those before the instant
    and those after it (own broadcast excluded); the margin takes the smaller ``|z|``.
    """
    xs_left = _sorted_eval(lambda tt: arc.xs(tt, side="left"), t)
    c = _sorted_eval(lambda tt: np.asarray(arc.c(tt), dtype=float).reshape(-1, 1), t)[:, 0]
    ev = arc.events
    if hasattr(ev, "jump") and hasattr(ev, "x"):
        return [broadcasts_in_force(t, nd, ev.jump, ev.x, xs_left)], c
    xs_right = _sorted_eval(lambda tt: arc.xs(tt, side="right"), t)
    rows = np.arange(t.size)
    xs_right[rows, nd] = xs_left[rows, nd]
    return [xs_left, xs_right], c


@dataclass(frozen=True)
class TriggerBoundReport(ResultMixin):
    """Inter-event times against a rule's lower bound, per node, and accumulation evidence.

    Attributes
    ----------
    rule : dict
        ``rule.to_dict()``.
    n : int
    has_bound : bool
        Whether the rule's paper gives a bound (``False``: relative rule without floor,
        dynamic over it with ``eta0 = 0``).
    counts : ndarray of int, shape (n,)
    min_tau : ndarray, shape (n,)
        Minimum inter-event time per node (``inf`` without events).
    bound : ndarray, shape (n,)
        Bound of the binding interval (where ``tau / bound`` is smallest); ``nan`` without
        a bound or events.
    ratio : ndarray, shape (n,)
        ``min_k tau_k / bound_k`` (``inf`` without events, ``nan`` without a bound).
    holds : list of bool or None
        ``ratio >= 1 - rtol`` per node (``None`` without a bound; ``True`` without events).
    violations : ndarray of int, shape (n,)
        Intervals below their bound (must be 0).
    refined_intervals : int
    taus, bounds, speeds : list of ndarray
        Per node, per interval: ``tau``, the bound, ``sup |u_i|``.
    accumulation : AccumulationReport
    eta_source : str
        ``"arc"``, ``"given"``, ``"a priori"`` or ``"-"``.
    """

    rule: dict
    n: int
    has_bound: bool
    counts: np.ndarray
    min_tau: np.ndarray
    bound: np.ndarray
    ratio: np.ndarray
    holds: list
    violations: np.ndarray
    refined_intervals: int
    taus: list
    bounds: list
    speeds: list
    accumulation: AccumulationReport
    eta_source: str

    @property
    def all_hold(self) -> bool | None:
        """Every node respects its bound (``None`` when the rule has none)."""
        if not self.has_bound:
            return None
        return all(bool(h) for h in self.holds)

    def checks(self) -> list[ConditionCheck]:
        out = []
        if self.has_bound:
            worst = int(np.argmin(np.where(np.isfinite(self.ratio), self.ratio, np.inf)))
            nviol = int(np.sum(self.violations))
            out.append(
                ConditionCheck.ge(
                    "trigger.bound",
                    float(self.ratio[worst]),
                    1.0,
                    rtol=1e-9,
                    evidence=Evidence.MEASURED,
                    equation=self.rule.get("kind", ""),
                    detail=(
                        f"min_i min_k tau / (margin / sup|u_i|) (node {worst}); "
                        + (
                            "all inter-event times respect the rule's bound"
                            if nviol == 0
                            else f"{nviol} inter-event times below the bound: SIMULATOR BUG OR WRONG BOUND"
                        )
                    ),
                )
            )
        else:
            out.append(
                ConditionCheck(
                    "trigger.bound",
                    None,
                    float(np.min(self.min_tau)) if self.min_tau.size else math.nan,
                    math.nan,
                    math.nan,
                    ">=",
                    Evidence.MEASURED,
                    self.rule.get("kind", ""),
                    "the rule's paper gives no inter-event lower bound (Zeno not excluded); see trigger.accumulation",
                )
            )
        out.append(self.accumulation.check())
        return out

    def format_table(self) -> str:
        rows = [
            [
                i,
                int(self.counts[i]),
                float(self.min_tau[i]),
                float(self.bound[i]),
                float(self.ratio[i]),
                self.holds[i],
                int(self.violations[i]),
            ]
            for i in range(self.n)
        ]
        head = ["node", "events", "min tau", "bound", "tau/bound", "holds", "viol."]
        return format_rows(head, rows) + f"\naccumulation: {self.accumulation.reason}"


def check_trigger_bounds(
    arc: Any,
    rule: Any,
    *,
    eta: Any = None,
    n_sub: int = 16,
    refine: int = 64,
    rtol: float = 1e-9,
    min_run: int = 6,
    max_ratio: float = 0.9,
) -> TriggerBoundReport:
    """Per node: minimum inter-event time, the rule's bound, their ratio, holds/fails.

    Parameters
    ----------
    arc : HybridArc or compatible
        Needs ``network`` (a :class:`~hybrid_oc.network.Network`), ``t_final``,
        ``events.time``, ``events.node``, ``u(t)``, ``u_left(t)`` (sorted ``t``, shape
        (K, n)); for rules that read ``z`` also ``xs(t, side)`` and ``c(t)``; optionally
        ``horizon`` and, for the dynamic rule, a callable ``eta(t)`` (K, n).
    rule : TriggerRule or dict
    eta : callable or ndarray, optional
        Dynamic rule: ``eta(t) -> (K, n)``, or ``eta_i`` at each event in the table's
        row order (E,). Default: the event table's ``internal`` column (the continuous
        and sampled engines record ``eta_i(t*)`` at every event), else ``arc.eta`` if
        callable, else the a-priori lower bound ``eta0 exp(-(beta + delta_eta/theta) t)``.
    n_sub : int
        Grid points per inter-event interval for ``sup |u_i|``.
    refine : int
        Factor by which a seemingly violating interval is re-sampled.
    rtol : float
        Relative tolerance of the comparison.
    min_run, max_ratio
        Of the accumulation test.

    Returns
    -------
    TriggerBoundReport
    """
    rule = trigger_from_dict(rule)
    net: Network = arc.network
    n = net.n
    ev = arc.events
    t_all = np.asarray(ev.time, dtype=float).ravel()
    nd_all = np.asarray(ev.node, dtype=np.int64).ravel()
    jumps = np.unique(t_all)
    taus = inter_event_times(t_all, nd_all, n)
    eta_source = "-"
    eta_fn = None
    eta_rows = None
    if isinstance(rule, DynamicTrigger):
        if callable(eta):
            eta_fn, eta_source = eta, "given"
        elif eta is not None:
            eta_rows, eta_source = np.asarray(eta, dtype=float).ravel(), "given"
            if eta_rows.shape != t_all.shape:
                raise ConfigError(f"`eta` must have shape {t_all.shape} (got {eta_rows.shape}).")
        elif getattr(ev, "internal", None) is not None:
            eta_rows, eta_source = np.asarray(ev.internal, dtype=float).ravel(), "arc"
        elif callable(getattr(arc, "eta", None)):
            eta_fn, eta_source = arc.eta, "arc"
        else:
            eta_source = "a priori"
    # Whether the paper guarantees a positive margin (a-priori, whatever eta is measured).
    has_bound = rule.event_margin(np.zeros(1), np.ones(1)) is not None
    xs_fire = c_fire = None
    if rule.uses_disagreement and t_all.size:
        xs_fire, c_fire = _in_force(arc, t_all, nd_all)
    counts = np.array([d.size for d in taus])
    min_tau = np.array([float(d.min()) if d.size else math.inf for d in taus])
    bound = np.full(n, math.nan)
    ratio = np.full(n, math.inf if has_bound else math.nan)
    holds: list = []
    violations = np.zeros(n, dtype=np.int64)
    bounds_out: list = []
    speeds_out: list = []
    refined = 0
    for i in range(n):
        sel = np.flatnonzero(nd_all == i)
        sel = sel[np.argsort(t_all[sel], kind="stable")]
        ends = t_all[sel]
        starts = np.concatenate([[0.0], ends[:-1]])
        tau = taus[i]
        if not ends.size:
            holds.append(True if has_bound else None)
            bounds_out.append(np.empty(0))
            speeds_out.append(np.empty(0))
            continue
        speed = _sup_speed(arc, i, starts, ends, jumps, n_sub)
        z_abs = None
        if rule.uses_disagreement:
            z_abs = np.min([np.abs(disagreement(net, xf[sel], c_fire[sel])[:, i]) for xf in xs_fire], axis=0)
        eta_i = None
        if eta_fn is not None:
            eta_i = _sorted_eval(eta_fn, ends)[:, i]
        elif eta_rows is not None:
            eta_i = eta_rows[sel]
        b = rule.inter_event_bound(ends, speed, z_abs, eta_i) if has_bound else None
        if b is None:
            holds.append(None)
            bounds_out.append(np.full(ends.size, math.nan))
            speeds_out.append(speed)
            continue
        bad = np.flatnonzero(tau < b * (1 - rtol))
        if bad.size:
            fine = _sup_speed(arc, i, starts[bad], ends[bad], jumps, n_sub * refine)
            refined += int(bad.size)
            speed = speed.copy()
            speed[bad] = np.maximum(speed[bad], fine)
            b = rule.inter_event_bound(ends, speed, z_abs, eta_i)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(b > 0, tau / b, np.inf)
        k = int(np.argmin(r))
        ratio[i] = float(r[k])
        bound[i] = float(b[k])
        violations[i] = int(np.sum(tau < b * (1 - rtol)))
        holds.append(bool(ratio[i] >= 1 - rtol))
        bounds_out.append(np.asarray(b, dtype=float))
        speeds_out.append(speed)
    # A bound that holds for every interval and is positive excludes accumulation.
    proven = None
    if has_bound and all(h is True for h in holds) and any(b.size for b in bounds_out):
        proven = float(min(float(np.min(b)) for b in bounds_out if b.size))
        if not (math.isfinite(proven) and proven > 0):
            proven = None
    acc = accumulation_report(
        t_all,
        nd_all,
        n,
        float(arc.t_final),
        horizon=getattr(arc, "horizon", None),
        min_run=min_run,
        max_ratio=max_ratio,
        lower_bound=proven,
    )
    return TriggerBoundReport(
        rule=rule.to_dict(),
        n=n,
        has_bound=bool(has_bound),
        counts=counts,
        min_tau=min_tau,
        bound=bound,
        ratio=ratio,
        holds=holds,
        violations=violations,
        refined_intervals=refined,
        taus=taus,
        bounds=bounds_out,
        speeds=speeds_out,
        accumulation=acc,
        eta_source=eta_source,
    )


# --------------------------------------------------------------------------- conditions
def exponential_rate_condition(rule: Any, network: Network, weights: Any = 1.0) -> ConditionCheck:
    """Seyboth et al.'s ``alpha < lambda_2(L)``, read here as ``alpha < min Re lambda(F)``.

    ``F = L + K D`` with constant ``weights`` (a scalar ``a`` for SETC, or per directed
    edge); ``min Re lambda(F)`` is the decay rate of ``x - c 1`` under continuous
    communication, the role ``lambda_2(L)`` plays for average consensus. For
    time-varying weights evaluate it at the weights of interest (e.g. the box's lower
    corner); it is then an indication, not a certificate.
    """
    rule = trigger_from_dict(rule)
    if not isinstance(rule, ExponentialThreshold):
        raise ConfigError(f"`rule` must be an exponential rule (got {rule.kind!r}).")
    w = np.broadcast_to(np.asarray(weights, dtype=float), (network.m,))
    lam = np.linalg.eigvals(closed_loop_dense(network, np.array(w)))
    rate = float(np.min(lam.real))
    return ConditionCheck.le(
        "trigger.exponential_rate",
        rule.alpha,
        rate,
        evidence=Evidence.CERTIFIED,
        equation="Seyboth et al. 2013: 0 < alpha < lambda_2(L)",
        detail="alpha below the closed loop's decay rate min Re lambda(L + K D) (convergence condition)",
    )


def rule_conditions(rule: Any, network: Network | None = None, weights: Any = 1.0) -> list[ConditionCheck]:
    """The papers' conditions on a rule that building it does not enforce.

    * exponential: ``alpha < min Re lambda(F)`` (needs ``network``);
    * relative: ``floor > 0`` (Zeno excluded; without it the paper excludes Zeno for
      one agent only);
    * dynamic: Yi et al.'s ``theta > (1 - delta_eta) / beta`` (exponential convergence),
      and ``eta0 > 0`` when the base rule alone gives no positive margin.
    """
    rule = trigger_from_dict(rule)
    out: list[ConditionCheck] = []
    if isinstance(rule, ExponentialThreshold) and network is not None:
        out.append(exponential_rate_condition(rule, network, weights))
    base = rule.base if isinstance(rule, DynamicTrigger) else rule
    if isinstance(base, RelativeThreshold):
        zeno_free = base.floor > 0 or (isinstance(rule, DynamicTrigger) and rule.eta0 > 0)
        out.append(
            ConditionCheck(
                "trigger.zeno_excluded",
                bool(zeno_free),
                base.floor if not isinstance(rule, DynamicTrigger) else rule.eta0,
                0.0,
                base.floor if not isinstance(rule, DynamicTrigger) else rule.eta0,
                ">=",
                Evidence.CERTIFIED,
                "Garcia et al. 2014 (floor) / Yi et al. 2019 (eta0 > 0)",
                "positive margin at every event"
                if zeno_free
                else "no positive margin: Zeno behaviour not excluded",
            )
        )
    if isinstance(rule, DynamicTrigger):
        need = (1.0 - rule.delta_eta) / rule.beta
        out.append(
            ConditionCheck(
                "trigger.yi_convergence",
                rule.theta > need,
                rule.theta,
                need,
                rule.theta - need,
                ">=",
                Evidence.CERTIFIED,
                "Yi et al. 2019: theta > (1 - delta) / beta",
                "exponential convergence condition of the dynamic rule",
            )
        )
    return out
