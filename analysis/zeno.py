"""Zeno evidence for Theorem 2 (eqs. ``zeno_first_bound`` to ``upper_bound_three``).

The proof: between two broadcasts of node ``i`` the gap ``|x_i - x_si|`` starts at 0
(``limit_zero``) and grows at most at rate ``xi_i = sup |x_i'|`` (``zeno_first_bound``),
and an event needs it to reach ``delta`` (``limit_nonzero``, ``eta_i = delta``), so
every inter-event time satisfies ``t_(d+1)i - t_di >= delta / xi_i``.

This module checks that statement on an event table:

* per node inter-event times (the first measured from ``t = 0``, where
  ``x_s(0) = x(0)`` plays the role of a broadcast), min, percentiles, running minimum;
* the bound ``delta / xi_i`` with ``xi_i`` measured on the arc (``max |u_i|`` on the
  sample grid; an interval that seems to violate it is re-sampled finely before it
  is reported) and an a-priori ``xi_i`` from the weight box and the ultimate bound;
  a violation is a simulator bug or a broken theorem and is reported as such;
* the event rate over time and an accumulation-point test (runs of geometrically
  shrinking inter-event times whose projected limit lies in the horizon, or
  inter-event times at the time resolution). Where the bound ``delta / xi_i`` holds on
  the arc and is positive, accumulation is excluded (at most ``t_final xi_i / delta``
  events per node) and the heuristic's verdict is reported, not counted: the heuristic
  decides only where no such bound holds (:func:`zeno_report`);
* the conditioning of every event time from the slope ``x_i'`` at the crossing
  (time error ~ state error / ``|slope|``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from analysis._results import ConditionCheck, Evidence, ResultMixin, format_rows
from hybrid_oc.errors import ConfigError
from hybrid_oc.network import Network

__all__ = [
    "AccumulationTest",
    "ZenoReport",
    "apriori_xi",
    "detect_accumulation",
    "inter_event_prologue",
    "inter_event_times",
    "zeno_report",
]


def inter_event_times(times: Any, nodes: Any, n: int, *, t0: float = 0.0) -> list[np.ndarray]:
    """Per-node inter-event times, the first measured from ``t0``.

    Parameters
    ----------
    times : array_like, shape (E,)
        Event times (any order).
    nodes : array_like of int, shape (E,)
        Node of each event.
    n : int
        Number of nodes.

    Returns
    -------
    list of ndarray
        ``out[i]`` has shape (E_i,).

    Examples
    --------
    >>> [d.tolist() for d in inter_event_times([0.5, 1.0, 2.0], [0, 1, 0], 2)]
    [[0.5, 1.5], [1.0]]
    """
    t = np.asarray(times, dtype=float).ravel()
    nd = np.asarray(nodes).ravel()
    if t.shape != nd.shape:
        raise ConfigError(f"`times` and `nodes` must have equal length (got {t.size}, {nd.size}).")
    if nd.size and (nd.min() < 0 or nd.max() >= n):
        raise ConfigError(f"`nodes` must lie in 0..{n - 1}.")
    out = []
    for i in range(n):
        ti = np.sort(t[nd == i])
        out.append(np.diff(np.concatenate([[t0], ti])))
    return out


@dataclass(frozen=True)
class AccumulationTest(ResultMixin):
    """Accumulation-point evidence for one node.

    Attributes
    ----------
    suspected : bool
    run_length : int
        Longest run of strictly shrinking consecutive inter-event times.
    run_end_time : float
        Time of the last event of that run.
    ratio : float
        Median ratio ``tau_(k+1) / tau_k`` over the last ``min_run`` inter-event times of
        the run.
    projected_limit : float
        ``t_last + tau_last r / (1 - r)`` (``inf`` if ``r >= 1``).
    min_tau : float
    reason : str
    """

    node: int
    suspected: bool
    run_length: int
    run_end_time: float
    ratio: float
    projected_limit: float
    min_tau: float
    reason: str


def inter_event_prologue(
    event_times: Any, node: int, t0: float, time_resolution: float
) -> tuple[np.ndarray, np.ndarray, float, AccumulationTest | None]:
    """``(t, tau, min_tau, verdict)`` shared by the accumulation tests: the sorted event
    times, the inter-event times from ``t0``, their minimum, and a verdict already
    reached (no events; an inter-event time at the time resolution
    ``<= time_resolution * max(1, t)``, suspected), else ``None``."""
    t = np.sort(np.asarray(event_times, dtype=float).ravel())
    if t.size == 0:
        return t, t, math.inf, AccumulationTest(node, False, 0, math.nan, math.nan, math.inf, math.inf, "no events")
    tau = np.diff(np.concatenate([[t0], t]))
    min_tau = float(np.min(tau))
    tiny = tau <= time_resolution * np.maximum(1.0, np.abs(t))
    if np.any(tiny):
        k = int(np.argmax(tiny))
        why = f"inter-event time {tau[k]:.3g} at the time resolution (t = {t[k]:.9g})"
        return t, tau, min_tau, AccumulationTest(node, True, 0, float(t[k]), 0.0, float(t[k]), min_tau, why)
    return t, tau, min_tau, None


def detect_accumulation(
    event_times: Any,
    *,
    node: int = 0,
    t_final: float,
    t0: float = 0.0,
    min_run: int = 6,
    max_ratio: float = 0.9,
    time_resolution: float = 1e-12,
    end_slack: float = 10.0,
) -> AccumulationTest:
    """Test one node's event times for an accumulation point.

    A finite table cannot show infinitely many events, so this weighs evidence:

    * suspected if an inter-event time is at the time resolution
      (``<= time_resolution * max(1, t)``);
    * suspected if the node's table *ends* with a run of at least ``min_run`` strictly
      shrinking inter-event times, ratio ``r <= max_ratio``, whose projected limit
      ``t* = t_last + tau_last r / (1 - r)`` is where the arc stops
      (``t_final <= t* + end_slack tau_last``): the signature of a simulation stalled at
      an accumulation point. ``r`` is the *median* of the consecutive ratios
      ``tau_(k+1) / tau_k`` over the last ``min_run`` inter-event times of the run (the
      tail of the gap sequence): a geometric mean over the whole run telescopes to
      ``(tau_last / tau_first)^(1 / (L - 1))`` and is set by one long first gap; the
      median is not moved by one outlier gap;
    * a shrinking run followed by longer inter-event times (a node accelerating after a
      command switch, then slowing down) is reported but not suspected: the sequence
      did not accumulate.

    Examples
    --------
    >>> k = np.arange(1, 30)
    >>> res = detect_accumulation(1.0 - 0.5**k, t_final=1.0)
    >>> res.suspected, round(res.projected_limit, 6)
    (True, 1.0)
    """
    t, tau, min_tau, early = inter_event_prologue(event_times, node, t0, time_resolution)
    if early is not None:
        return early
    shrink = tau[1:] < tau[:-1]
    # Longest shrinking run anywhere (for the report) and the run at the tail.
    best = (1, 0)
    run = 1
    for k, sflag in enumerate(shrink, start=1):
        run = run + 1 if sflag else 1
        if run > best[0]:
            best = (run, k)
    tail = 1
    while tail < tau.size and shrink[tau.size - 1 - tail]:
        tail += 1

    def _fit(length: int, end: int) -> tuple[float, float]:
        # median consecutive ratio over the tail of the run (robust to one outlier gap)
        seg = tau[end - length + 1 : end + 1][-max(min_run, 2) :]
        if seg.size < 2:
            return math.nan, math.inf
        r = float(np.median(seg[1:] / seg[:-1]))
        lim = float(t[end] + seg[-1] * r / (1 - r)) if r < 1 else math.inf
        return r, lim

    r_tail, lim_tail = _fit(tail, tau.size - 1)
    if tail >= min_run and r_tail <= max_ratio and t_final <= lim_tail + end_slack * tau[-1]:
        return AccumulationTest(
            node,
            True,
            int(tail),
            float(t[-1]),
            r_tail,
            lim_tail,
            min_tau,
            f"the table ends with {tail} shrinking inter-event times (ratio {r_tail:.3g}) "
            f"projecting an accumulation point at t = {lim_tail:.9g}, where the arc stops "
            f"(t_final = {t_final:.9g})",
        )
    length, end = best
    ratio, limit = _fit(length, end)
    if length >= 2 and end < tau.size - 1:
        reason = (
            f"longest shrinking run {length} (ratio {ratio:.3g}) ended at t = {t[end]:.6g} "
            "and was followed by longer inter-event times (transient, not accumulating)"
        )
    elif length >= 2:
        head = f"table ends with a shrinking run of {length} (ratio {ratio:.3g})"
        if length < min_run:
            reason = f"{head}, shorter than {min_run}: not accumulating"
        elif not ratio <= max_ratio:
            reason = f"{head}, ratio above {max_ratio:g}: not geometric enough, not accumulating"
        else:
            reason = (
                f"{head} whose projected limit {limit:.6g} lies before the end of the arc: "
                "not accumulating"
            )
    else:
        reason = "no run of shrinking inter-event times"
    return AccumulationTest(node, False, int(length), float(t[end]), ratio, limit, min_tau, reason)


def apriori_xi(network: Network, hi: float, delta: float, v: Any, B: float) -> np.ndarray:
    """A-priori ``xi_i >= sup_t |x_i'(t)|`` from the box and the ultimate bound.

    ``u_i = -sum_j a_ij ((1 + k_i) e^_i - e^_j)`` with ``e^ = x_s - c 1 = e - x~``
    (eq. ``control_signal``), ``|e_i| <= v_i B`` (``B = sup_t ||e(t)||_v`` from the
    max-norm certificate) and ``|x~_i| <= delta`` give
    ``xi_i = hi [ (1 + k_i) deg_i (v_i B + delta) + sum_{j in N_i} (v_j B + delta) ]``.

    Returns
    -------
    ndarray, shape (n,)
    """
    v = np.asarray(v, dtype=float)
    k = network.k
    nb = np.bincount(network.src, weights=v[network.dst] * B + delta, minlength=network.n)
    return hi * ((1 + k) * network.degree * (v * B + delta) + nb)


@dataclass(frozen=True)
class ZenoReport(ResultMixin):
    """Inter-event times against Theorem 2's bound, and accumulation evidence.

    Attributes
    ----------
    counts : ndarray of int, shape (n,)
    min_tau : ndarray, shape (n,)
        Minimum inter-event time per node (``inf`` without events).
    percentiles : ndarray, shape (n, 5)
        1, 5, 25, 50, 95th percentiles of the inter-event times.
    xi_measured : ndarray, shape (n,)
        ``max |u_i|`` on the samples (after local refinement of suspicious intervals).
    bound_measured : ndarray, shape (n,)
        ``delta / xi_measured``.
    xi_apriori, bound_apriori : ndarray, shape (n,)
        From :func:`apriori_xi` (``nan`` when unavailable).
    violations : ndarray of int, shape (n,)
        Inter-event times below ``bound_measured`` (must be 0).
    apriori_violations : ndarray of int, shape (n,)
    accumulation : list of AccumulationTest
        Per node; where :attr:`accumulation_excluded`, no test is ``suspected`` and the
        reason of a test the heuristic flagged says so.
    verdict : str
        ``"no Zeno"`` or ``"Zeno suspected"``.
    accumulation_excluded : bool
        Theorem 2's bound holds on the arc and is positive: every node with events has
        every inter-event time ``>= delta / xi_i`` (no violation) with ``delta / xi_i``
        finite and above the time resolution. Then node ``i`` has at most
        ``t_final / (delta / xi_i)`` events, no accumulation point exists on the arc, and
        the gap-ratio heuristic's projection of a limit point at or after ``t_final`` is
        refuted by the same bound (which applies to every later interval while ``sup|u_i|``
        stays bounded: certified when ``zeno.bound_apriori`` holds). The heuristic decides
        only where no such bound holds.
    rate_edges, rate_counts : ndarray
        Event-rate histogram (all nodes), shapes (B+1,) and (B,).
    min_slope : ndarray, shape (n,)
        Smallest ``|x_i'|`` at a crossing per node (``nan`` without slopes).
    worst_events : list of dict
        The worst-conditioned events (time, node, slope, time error per 1e-12 state error).
    taus : list of ndarray
        Per-node inter-event times.
    event_times : list of ndarray
        Per-node event times.
    guard_error : float
        ``max | |x_i(t_k) - x_i(t_(k-1))| - delta |`` over events (from the table's ``x``).
    """

    n: int
    delta: float
    t_final: float
    counts: np.ndarray
    min_tau: np.ndarray
    percentiles: np.ndarray
    xi_measured: np.ndarray
    bound_measured: np.ndarray
    xi_apriori: np.ndarray
    bound_apriori: np.ndarray
    violations: np.ndarray
    apriori_violations: np.ndarray
    refined_intervals: int
    accumulation: list
    verdict: str
    rate_edges: np.ndarray
    rate_counts: np.ndarray
    min_slope: np.ndarray
    worst_events: list
    guard_error: float
    guard_tol: float
    taus: list
    event_times: list
    accumulation_excluded: bool = False

    @property
    def zeno_suspected(self) -> bool:
        return self.verdict != "no Zeno"

    def running_minimum(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """``(event times, running min of inter-event times)`` for node ``i``."""
        return self.event_times[i], np.minimum.accumulate(self.taus[i])

    def checks(self) -> list[ConditionCheck]:
        """``zeno.bound_measured``, ``zeno.bound_apriori`` (when available),
        ``zeno.accumulation`` and ``zeno.guard`` (when the table has ``x``).

        ``zeno.accumulation`` holds where Theorem 2's positive bound holds on the arc
        (:attr:`accumulation_excluded`: accumulation is then impossible, whatever the
        gap-ratio heuristic projects); otherwise it holds unless the heuristic
        (:func:`detect_accumulation`) suspects a node.
        """
        out = []
        nviol = int(np.sum(self.violations))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(self.counts > 0, self.min_tau / self.bound_measured, np.inf)
        worst = int(np.argmin(ratio))
        out.append(
            ConditionCheck.ge(
                "zeno.bound_measured",
                float(ratio[worst]),
                1.0,
                rtol=1e-9,
                evidence=Evidence.MEASURED,
                equation="upper_bound_three",
                detail=(
                    f"min_i min tau_i / (delta / xi_i) (node {worst}); "
                    + (
                        "all inter-event times respect delta/xi_i"
                        if nviol == 0
                        else f"{nviol} inter-event times below delta/xi_i: SIMULATOR BUG OR BROKEN THEOREM"
                    )
                ),
            )
        )
        if np.all(np.isfinite(self.bound_apriori)):
            with np.errstate(divide="ignore", invalid="ignore"):
                ra = np.where(self.counts > 0, self.min_tau / self.bound_apriori, np.inf)
            w2 = int(np.argmin(ra))
            nva = int(np.sum(self.apriori_violations))
            out.append(
                ConditionCheck.ge(
                    "zeno.bound_apriori",
                    float(ra[w2]),
                    1.0,
                    rtol=1e-9,
                    evidence=Evidence.CERTIFIED,
                    equation="zeno_first_bound",
                    detail=f"min tau_i / a-priori bound (node {w2}); {nva} violations; "
                    f"xi_apriori >= xi_measured: "
                    f"{bool(np.all(self.xi_apriori >= self.xi_measured * (1 - 1e-9)))}",
                )
            )
        mt = float(np.min(self.min_tau)) if self.min_tau.size else math.nan
        out.append(
            ConditionCheck(
                "zeno.accumulation",
                not self.zeno_suspected,
                mt,
                0.0,
                mt,
                ">=",
                Evidence.MEASURED,
                "Theorem 2",
                self._verdict_detail(),
            )
        )
        if np.isfinite(self.guard_error):
            out.append(
                ConditionCheck.le(
                    "zeno.guard",
                    self.guard_error,
                    max(1e-6 * self.delta, self.guard_tol),
                    evidence=Evidence.MEASURED,
                    equation="limit_nonzero",
                    detail="max | |x_i(t_k) - x_si(t_k^-)| - delta | over events (eta_i = delta; a sampled engine may overshoot by Ts sup|u|)",
                )
            )
        return out

    def _verdict_detail(self) -> str:
        if self.zeno_suspected:
            return "Zeno suspected: " + "; ".join(
                f"node {a.node}: {a.reason}" for a in self.accumulation if a.suspected
            )
        if self.accumulation_excluded:
            has = self.counts > 0
            flagged = [a.node for a in self.accumulation if a.reason.startswith("excluded")]
            certified = bool(
                np.all(np.isfinite(self.bound_apriori)) and int(np.sum(self.apriori_violations)) == 0
            )
            return (
                "no Zeno: accumulation excluded by Theorem 2's bound: every inter-event time "
                f">= delta/xi_i > 0 (smallest bound {float(np.min(self.bound_measured[has])):.4g} s, "
                "zeno.bound_measured), so each node has finitely many events"
                + (" (bound certified a priori, zeno.bound_apriori)" if certified else "")
                + (
                    f"; the gap-ratio heuristic, which only decides without such a bound, "
                    f"flagged node(s) {', '.join(map(str, flagged))}"
                    if flagged
                    else ""
                )
                + f"; min inter-event time {float(np.min(self.min_tau)):.4g} s"
            )
        return (
            "no Zeno: no accumulating run of inter-event times; min inter-event time "
            f"{float(np.min(self.min_tau)):.4g} s"
        )

    def format_table(self) -> str:
        rows = []
        for i in range(self.n):
            rows.append(
                [
                    i,
                    int(self.counts[i]),
                    float(self.min_tau[i]),
                    float(self.percentiles[i, 1]),
                    float(self.percentiles[i, 3]),
                    float(self.bound_measured[i]),
                    float(self.bound_apriori[i]),
                    int(self.violations[i]),
                    float(self.min_slope[i]),
                ]
            )
        head = [
            "node",
            "events",
            "min tau",
            "p5",
            "median",
            "delta/xi (arc)",
            "delta/xi (a priori)",
            "viol.",
            "min |slope|",
        ]
        return format_rows(head, rows) + f"\nverdict: {self._verdict_detail()}"


def zeno_report(
    times: Any,
    nodes: Any,
    n: int,
    delta: float,
    t_final: float,
    xi_measured: Any,
    *,
    xi_apriori: Any = None,
    slopes: Any = None,
    event_x: Any = None,
    refine: Any = None,
    x0: Any = None,
    guard_tol: float = 0.0,
    rate_bin: float | None = None,
    rtol: float = 1e-9,
    min_run: int = 6,
    max_ratio: float = 0.9,
    time_resolution: float = 1e-12,
) -> ZenoReport:
    """Inter-event statistics, Theorem 2's bound and accumulation evidence.

    Accumulation rule: where Theorem 2's bound holds on the arc and is positive (every
    inter-event time of every node with events is ``>= delta / xi_i``, with
    ``delta / xi_i`` finite and above ``time_resolution max(1, t_final)``), accumulation is
    excluded (:attr:`ZenoReport.accumulation_excluded`) and ``zeno.accumulation`` holds
    whatever the gap-ratio heuristic says; otherwise the heuristic
    (:func:`detect_accumulation`, fitted on the tail of each node's gap sequence) decides.

    Parameters
    ----------
    times, nodes : array_like, shape (E,)
        The event table (``arc.events.time``, ``arc.events.node``).
    n : int
    delta : float
        Broadcast threshold (``eta_i = delta``).
    t_final : float
        Horizon.
    xi_measured : array_like, shape (n,)
        ``sup |x_i'|`` measured on the arc.
    xi_apriori : array_like, shape (n,), optional
    slopes : array_like, shape (E,), optional
        ``x_i'`` at each crossing (``arc.events.slope``).
    event_x : array_like, shape (E,) or (E, n), optional
        ``x`` at each event (broadcast value; for the guard consistency check
        ``|x_i(t_k) - x_i(t_(k-1))| = delta``, eq. ``limit_nonzero``).
    x0 : array_like, shape (n,), optional
        Initial state (the broadcast at ``t = 0``), so the first event is checked too.
    guard_tol : float
        Allowed ``| |x_i(t_k) - x_i(t_(k-1))| - delta |`` beyond rounding (a sampled
        engine overshoots by up to ``Ts sup|u_i|``).
    refine : callable, optional
        ``refine(i, t_a, t_b) -> float``: ``max |u_i|`` on ``[t_a, t_b]`` on a fine grid;
        called for intervals that seem to violate the bound before they are reported.
    rate_bin : float, optional
        Width of the event-rate bins (default ``t_final / 200``).
    min_run, max_ratio, time_resolution
        Of :func:`detect_accumulation`.
    """
    t = np.asarray(times, dtype=float).ravel()
    nd = np.asarray(nodes, dtype=np.int64).ravel()
    if not (delta > 0):
        raise ConfigError(f"`delta` must be > 0 (got {delta!r}).")
    xi = np.array(xi_measured, dtype=float).ravel()
    if xi.shape != (n,):
        raise ConfigError(f"`xi_measured` must have shape ({n},) (got {xi.shape}).")
    taus = inter_event_times(t, nd, n)
    ev_times = [np.sort(t[nd == i]) for i in range(n)]
    counts = np.array([d.size for d in taus])
    min_tau = np.array([float(d.min()) if d.size else math.inf for d in taus])
    pct = np.array([np.percentile(d, [1, 5, 25, 50, 95]) if d.size else [math.nan] * 5 for d in taus])
    refined = 0
    with np.errstate(divide="ignore"):
        bound = delta / xi
    for i in range(n):
        if refine is None or not taus[i].size:
            continue
        bad = np.flatnonzero(taus[i] < bound[i] * (1 - rtol))
        for k in bad:
            t_a = ev_times[i][k - 1] if k > 0 else 0.0
            t_b = ev_times[i][k]
            local = float(refine(i, t_a, t_b))
            refined += 1
            xi[i] = max(xi[i], local)
        if bad.size:
            bound[i] = delta / xi[i]
    violations = np.array([int(np.sum(d < bound[i] * (1 - rtol))) for i, d in enumerate(taus)])
    if xi_apriori is None:
        xa = np.full(n, math.nan)
    else:
        xa = np.asarray(xi_apriori, dtype=float).ravel()
    with np.errstate(divide="ignore", invalid="ignore"):
        bound_a = delta / xa
    aviol = np.array(
        [
            int(np.sum(d < bound_a[i] * (1 - rtol))) if np.isfinite(bound_a[i]) else 0
            for i, d in enumerate(taus)
        ]
    )
    acc = [
        detect_accumulation(
            ev_times[i], node=i, t_final=t_final, min_run=min_run, max_ratio=max_ratio,
            time_resolution=time_resolution,
        )
        for i in range(n)
    ]
    # Theorem 2 on the arc: a positive bound that every inter-event time respects
    # excludes accumulation; the heuristic above only decides where it does not hold.
    has = counts > 0
    resolution = time_resolution * max(1.0, abs(float(t_final)))
    excluded = bool(
        has.any()
        and np.all(violations[has] == 0)
        and np.all(np.isfinite(bound[has]) & (bound[has] > resolution))
    )
    if excluded:
        acc = [
            dataclasses.replace(
                a,
                suspected=False,
                reason=(
                    f"excluded: every inter-event time >= delta/xi_i = {bound[a.node]:.4g} s > 0 "
                    f"(Theorem 2, zeno.bound_measured); the gap-ratio heuristic alone: {a.reason}"
                ),
            )
            if a.suspected
            else a
            for a in acc
        ]
    suspected = any(a.suspected for a in acc)
    verdict = "Zeno suspected" if suspected else "no Zeno"
    width = rate_bin if rate_bin else t_final / 200.0
    edges = np.arange(0.0, t_final + width, width)
    rc, _ = np.histogram(t, bins=edges)
    min_slope = np.full(n, math.nan)
    worst: list[dict[str, float]] = []
    if slopes is not None:
        s = np.abs(np.asarray(slopes, dtype=float).ravel())
        if s.shape != t.shape:
            raise ConfigError(f"`slopes` must have shape {t.shape} (got {s.shape}).")
        for i in range(n):
            if np.any(nd == i):
                min_slope[i] = float(np.min(s[nd == i]))
        order = np.argsort(s)[:5]
        worst = [
            {
                "time": float(t[k]),
                "node": int(nd[k]),
                "slope": float(s[k]),
                "dt_per_1e-12": float(1e-12 / s[k]) if s[k] > 0 else math.inf,
            }
            for k in order
        ]
    guard = math.nan
    if event_x is not None:
        ex = np.asarray(event_x, dtype=float)
        if ex.ndim == 2:
            ex = ex[np.arange(t.size), nd]
        ex = ex.ravel()
        if ex.shape == t.shape:
            errs = []
            for i in range(n):
                sel = np.flatnonzero(nd == i)
                sel = sel[np.argsort(t[sel], kind="stable")]
                vals = ex[sel]
                if x0 is not None:
                    vals = np.concatenate([[float(np.asarray(x0, dtype=float)[i])], vals])
                if vals.size > 1:
                    errs.append(np.abs(np.abs(np.diff(vals)) - delta))
            guard = float(np.max(np.concatenate(errs))) if errs else math.nan
    return ZenoReport(
        n=n,
        delta=float(delta),
        t_final=float(t_final),
        counts=counts,
        min_tau=min_tau,
        percentiles=pct,
        xi_measured=xi,
        bound_measured=bound,
        xi_apriori=xa,
        bound_apriori=bound_a,
        violations=violations,
        apriori_violations=aviol,
        refined_intervals=refined,
        accumulation=acc,
        verdict=verdict,
        rate_edges=edges,
        rate_counts=rc,
        min_slope=min_slope,
        worst_events=worst,
        guard_error=guard,
        guard_tol=float(guard_tol),
        taus=taus,
        event_times=ev_times,
        accumulation_excluded=excluded,
    )
