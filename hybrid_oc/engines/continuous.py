"""Continuous-time engine: ``solve_ivp``'s Runge-Kutta steppers with exact event location.

Between two broadcasts every target of the flow is constant, so the weight filters
(``gamma -> theta -> a``, eigenvalues ``-zeta1, -zeta2, -psi``, -500 in the paper) have a
closed form (:meth:`hybrid_oc.coupling.CouplingLaw.filter_closed_form`). The engine
therefore integrates only what has none in general: ``x' = u(t)`` and the ``n + 1``
quadratures of the exact metrics. Per flow segment a
:class:`~hybrid_oc.flow.ClosedWeightSegment` holds every edge's anchor state (taken at
the segment start from the previous segment's closed form, under the old targets) and
its closed-form coefficients; the effective weights are evaluated from them pointwise
(:meth:`~hybrid_oc.coupling.EdgeRoles.effective`, Remark 4's ``max`` included), so they
are exact. The integrator state is ``y = [x (n) | int (xs_i - c)^2 (n) | int |u|^2]``;
the stiff filters never reach the stepper, whose steps are set by the tolerance on ``x``
alone (no step bound: the old ``3 / zeta`` bound existed only for the dense output of
the integrated filters). Remark 4's ``max`` of closed forms has kinks, where ``u`` is
continuous but not differentiable; the stepper's error control is left to handle them
(restarting the stepper at the 14 kinks of Example 1 PETC ``[0.2, 3]``, the paper
configuration that has kinks, moved its event times by at most 5.1e-12 s and cost 8%
more steps). Commands enter only through ``c(t)`` on the segment, so every command kind
works (closed-form ones and user callables).

The loop drives an :class:`scipy.integrate.OdeSolver` (``DOP853`` by default, the solver
class that ``solve_ivp`` uses) step by step, because ``solve_ivp``'s own event handling
misses double crossings inside a step, loses the second of two events in one step when
one is terminal, and re-fires events that are zero at ``t0`` (docs/numerics.md). Instead:

* **one vectorised guard**: after each accepted step the dense output of the ``x`` rows
  is sampled at ``n_sub`` interior points plus the step end, and every node's guard
  ``g_i = |x_i - xs_i| - delta`` (``outer_event_rule``) is tested at once. A node whose
  guard crosses zero between two samples is located by ``brentq`` on its own row of the
  dense output (a continuous function with a sign change). A crossing and return between
  two samples is caught by the exact check of the step polynomial (``exact_guard``);
* **simultaneous events**: every node whose root lies within ``tie_tol`` seconds of the
  earliest root, or whose guard at that instant is within ``guard_tol`` of zero, jumps
  in the same jump, in ascending node order;
* **restart** on the post-jump state (the continuous state is unchanged by a jump; the
  right-hand side and the filters' targets are not): the edge states at the jump, from
  the closed form in force before it, anchor the next segment's closed forms; the first
  step is the length of the last accepted step; the node just reset has
  ``g_i = -delta`` and cannot re-trigger;
* **breakpoints**: the command's switching times end a flow segment (``t_bound``);
* **budget**: ``max_events`` and a Zeno test (``zeno_jumps`` jumps within ``zeno_window``
  seconds) end the run with a :class:`~hybrid_oc.result.TerminationCause`.

**Other broadcast rules** (:mod:`hybrid_oc.trigger`: exponential, relative, dynamic, or a
constant threshold other than the automaton's ``delta``; docs/triggers.md). The paper's
constant rule with the automaton's ``delta`` runs the path above unchanged. Any other
rule: node ``i``'s guard is ``rule.guard(t, x_i - xs_i, |z_i(t)|, eta_i(t))`` with ``z``
from ``rule.disagreement(network, xs, c(t))`` (constant between jumps for followers;
leaders see ``c(t)``);

* it is sampled on the step's dense output at ``max(n_sub, 32)`` interior points (the
  exact polynomial check assumes a constant band ``delta`` and is not used, so a crossing
  and return between two of those samples is missed); a node fires where its guard
  reaches 0 with ``e_i != 0`` (a node that has just broadcast cannot fire), located by
  ``brentq`` on that node's scalar guard; crossings within ``tie_tol`` form one jump;
* **cascade**: after a jump, every node whose guard is ``> 0`` strictly (and ``e_i != 0``)
  fires at once in a new jump at the same instant, until none does (the relative rule
  needs it: a neighbour's broadcast moves ``z_i``);
* the dynamic rule's ``eta`` (``n`` states) is integrated with ``x``, appended to the
  integrator state ``[x | quadratures | eta]`` with rates ``rule.internal_rates``, and
  ``rule.reset_internal`` is applied at every jump; the arc stores only the ``x`` rows
  (``arc.x`` etc. as before; ``eta_i(t*)`` of every event is kept in
  ``arc.events.internal``, its trajectory is not);
* accumulation (relative rule without floor): the Zeno test and the event budget, which
  projects the event count to the horizon, end the run.

The arc keeps the step interpolants of ``x`` and each segment's closed-form coefficients
(:class:`~hybrid_oc.trajectories.ClosedWeightTrajectory`), so ``arc.x``, ``arc.weights``,
``arc.theta``, ``arc.gamma`` and ``arc.state`` evaluate what the run computed.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from hybrid_oc.automaton import HybridAutomaton
from hybrid_oc.engines._budget import budget_exceeded, report_progress, wall_exceeded
from hybrid_oc.errors import ConfigError
from hybrid_oc.flow import ClosedWeightLayout, ClosedWeightSegment, guard
from hybrid_oc.interpolant import evaluate_rows, family, row_function
from hybrid_oc.limits import check_horizon, check_switches, check_tie_tol
from hybrid_oc.result import EventLog, HybridArc, TerminationCause
from hybrid_oc.trajectories import ClosedWeightTrajectory
from hybrid_oc.trigger import TriggerRule

__all__ = ["ContinuousOptions", "simulate_continuous"]

#: The ``scipy.integrate`` steppers the engine drives (imported when a run starts:
#: checking options, as every scenario does, needs only the names).
_METHODS = ("DOP853", "RK45", "RK23")


@dataclass(frozen=True)
class ContinuousOptions:
    """Options of the continuous engine (all keyword, validated).

    Parameters
    ----------
    method : {"DOP853", "RK45", "RK23"}
        Runge-Kutta stepper of ``scipy.integrate``.
    rtol, atol : float
        Integrator tolerances on ``x`` and the metric quadratures (the weights are
        closed forms). The defaults (1e-12, 1e-14) keep the event times of the paper's
        examples within 1e-10 s of the exact engine's wherever the event sequence is well
        posed (tests/test_regression_events.py); ``rtol = 1e-10``, ``atol = 1e-12``
        takes 20-30% fewer steps on the PETC examples (a few % on SETC,
        benchmarks/results_continuous.md) and gives up to 2e-9 s on events with slope
        0.01 (1.3e-8 s at slope 0.003, Example 2 PETC).
    max_step : float or None
        Upper bound on a step; ``None`` (default): no bound.
    n_sub : int
        Interior guard samples per step. Rules other than the paper's constant one
        (:mod:`hybrid_oc.trigger`) use ``max(n_sub, 32)`` and no exact polynomial check
        (``exact_guard`` assumes a constant band ``delta``): a crossing and return between
        two of those samples is missed.
    exact_guard : bool
        Check exactly, on the step polynomial, every node whose guard could leave the
        band and return between two samples according to the speed bound (default on;
        off only to show what sampling alone misses).
    tie_tol : float
        Roots within this many seconds of the earliest are one simultaneous jump.
    guard_tol : float
        A node with ``g_i >= -guard_tol`` at a jump instant jumps too.
    root_xtol : float
        Absolute tolerance of ``brentq`` on event times.
    max_events : int
        Event budget; the run stops with ``EVENT_BUDGET_EXHAUSTED`` past it.
    zeno_jumps, zeno_window : int, float
        ``zeno_jumps`` consecutive jumps within ``zeno_window`` seconds stop the run with
        ``ZENO_SUSPECTED``.
    store : bool
        Keep the per-step interpolants (dense evaluation, plots, grid metrics).
    max_wall : float or None
        Wall-time limit in seconds (checked after every jump and every 256 steps); the run
        stops with ``WALL_TIME_EXCEEDED``.
    compiled : bool
        Evaluate the right-hand side with its compiled (numba) twin (default on); off:
        :meth:`hybrid_oc.flow.ClosedWeightSegment.rhs` itself. Both compute the same
        sums in a different order (agreement to round-off, tests/test_continuous_closed_weights.py).
    """

    method: str = "DOP853"
    rtol: float = 1e-12
    atol: float = 1e-14
    max_step: float | None = None
    n_sub: int = 8
    exact_guard: bool = True
    tie_tol: float = 1e-10
    guard_tol: float = 1e-12
    root_xtol: float = 1e-14
    max_events: int = 1_000_000
    zeno_jumps: int = 200
    zeno_window: float = 1e-9
    store: bool = True
    compiled: bool = True
    max_wall: float | None = None

    def __post_init__(self) -> None:
        if self.method not in _METHODS:
            raise ConfigError(f"`method` must be one of {sorted(_METHODS)} (got {self.method!r}).")
        names = ("rtol", "atol", "tie_tol", "root_xtol", "zeno_window")
        optional = tuple(k for k in ("max_step", "max_wall") if getattr(self, k) is not None)
        for name in (*names, *optional):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v > 0):
                raise ConfigError(f"`{name}` must be > 0 and finite (got {v!r}).")
        check_tie_tol(self.tie_tol)
        if self.rtol < 100 * np.finfo(float).eps:
            raise ConfigError(f"`rtol` must be >= {100 * np.finfo(float).eps:.2g} (got {self.rtol!r}).")
        if not isinstance(self.guard_tol, int | float) or not (self.guard_tol >= 0):
            raise ConfigError(f"`guard_tol` must be >= 0 (got {self.guard_tol!r}).")
        if not isinstance(self.compiled, bool | np.bool_):
            raise ConfigError(f"`compiled` must be true or false (got {self.compiled!r}).")
        for name in ("n_sub", "max_events", "zeno_jumps"):
            v = getattr(self, name)
            lo = 0 if name == "n_sub" else 1
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ConfigError(f"`{name}` must be an integer >= {lo} (got {v!r}).")


# Chebyshev nodes on [0, 1] and the inverse Vandermonde matrix that turns 8 samples of a
# step interpolant (degree <= 7 for DOP853, RK45, RK23) into power-basis coefficients.
_CHEB = (1.0 - np.cos(np.pi * (np.arange(8) + 0.5) / 8)) / 2
_VINV = np.linalg.inv(np.vander(_CHEB, 8, increasing=True))
# Values at the same nodes -> Bernstein coefficients on [0, 1]; a polynomial lies in the
# convex hull of its Bernstein coefficients, which gives a cheap rigorous "no crossing".
_BINV = np.linalg.inv(
    np.array([[math.comb(7, k) * x**k * (1 - x) ** (7 - k) for k in range(8)] for x in _CHEB])
)
_POW = np.arange(8)


def _rhs_kernel(s, c, lam_neg, pw, lin, cand, offsets, src, rel, xs, k):  # pragma: no cover - compiled
    """Compiled twin of :meth:`hybrid_oc.flow.ClosedWeightSegment.rhs` (``s = t - t_anchor``,
    ``c = c(t)``; the arrays of :meth:`~hybrid_oc.flow.ClosedWeightSegment.rhs_arrays`)."""
    n = xs.size
    nb = lam_neg.size
    v = np.empty(nb)
    for q in range(nb):
        v[q] = np.exp(lam_neg[q] * s) * s ** pw[q]
    pq = np.empty(2 * n)
    for r in range(2 * n):
        acc = 0.0
        for q in range(nb):
            acc += lin[r, q] * v[q]
        pq[r] = acc
    ng = offsets.size
    nc = cand.shape[0]
    for g in range(ng):
        hi = offsets[g + 1] if g + 1 < ng else nc
        w = -np.inf
        for r in range(offsets[g], hi):
            acc = 0.0
            for q in range(nb):
                acc += cand[r, q] * v[q]
            w = max(w, acc)
        pq[src[g]] += w * rel[g]
        pq[n + src[g]] += w
    dy = np.empty(2 * n + 1)
    uu = 0.0
    for i in range(n):
        e = xs[i] - c
        u = -(pq[i] + k[i] * pq[n + i] * e)
        dy[i] = u
        dy[n + i] = e * e
        uu += u * u
    dy[2 * n] = uu
    return dy


_COMPILED: list = []

#: Guard samples per step (interior points) for rules other than the constant one.
MIN_RULE_SUB = 32


class _RuleGuard:
    """Guard of a general broadcast rule on one flow segment (xs fixed, ``c(t)`` varies).

    ``g_i(t) = rule.guard(t, x_i - xs_i, |z_i(t)|, eta_i(t))`` with ``z`` from
    ``rule.disagreement(network, xs, c(t))`` (constant for followers; leaders see ``c(t)``)
    and ``eta`` the rows ``2n + 1 ..`` of the integrator state (dynamic rule).
    """

    def __init__(self, rule: TriggerRule, net: Any, command: Any, xs: np.ndarray, n: int) -> None:
        self.rule, self.net, self.command, self.xs, self.n = rule, net, command, np.asarray(xs, float), n
        self.n_eta = n * rule.n_internal

    def z_abs(self, t: Any) -> np.ndarray | None:
        if not self.rule.uses_disagreement:
            return None
        t = np.asarray(t, dtype=float)
        c = np.asarray(self.command.value(t), dtype=float)
        xs = np.broadcast_to(self.xs, (*t.shape, self.n))
        return np.abs(self.rule.disagreement(self.net, xs, c))

    def values(self, t: Any, x: np.ndarray, eta: np.ndarray | None) -> np.ndarray:
        """Guards at times ``t`` (shape (K,) or scalar) for ``x`` (K, n) or (n,)."""
        t = np.asarray(t, dtype=float)
        tt = t[..., None] if t.ndim else t
        return np.asarray(self.rule.guard(tt, x - self.xs, self.z_abs(t), eta), dtype=float)

    def rates(self, t: float, y: np.ndarray) -> np.ndarray:
        n = self.n
        eta = y[2 * n + 1 :]
        z = self.z_abs(t)
        return np.asarray(self.rule.internal_rates(t, y[:n] - self.xs, z, eta), dtype=float)


def _rule_rhs(base: Callable, rg: _RuleGuard) -> Callable[[float, np.ndarray], np.ndarray]:
    """``base`` (x and the quadratures) extended with ``eta' = rule.internal_rates``."""

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate([base(t, y), rg.rates(t, y)])

    return rhs


def _rule_brackets(
    dense: Any, n: int, rg: _RuleGuard, sub: np.ndarray
) -> list[tuple[int, float, float, float]]:
    """Brackets ``(node, lo, hi, 1)`` of every node's first guard crossing (``g >= 0``,
    ``e != 0``) among the samples ``sub`` of the step (sampling only, no exact check)."""
    t_old, h = dense.t_old, dense.t - dense.t_old
    ts = t_old + h * sub
    ts[-1] = dense.t
    Y = np.asarray(dense(ts), dtype=float).T  # (K, size)
    X = Y[:, :n]
    eta = Y[:, 2 * n + 1 :] if rg.n_eta else None
    G = rg.values(ts, X, eta)
    hit = (G >= 0) & (X != rg.xs)
    first = np.where(hit.any(axis=0), hit.argmax(axis=0), sub.size)
    return [
        (int(i), float(ts[max(int(first[i]) - 1, 0)]), float(ts[int(first[i])]), 1.0)
        for i in np.flatnonzero(first < sub.size)
    ]


def _compiled_rhs(seg: ClosedWeightSegment) -> Callable[[float, np.ndarray], np.ndarray]:
    """``seg.rhs`` through the compiled kernel (numba, compiled on first use, cached on disk)."""
    if not _COMPILED:
        from numba import njit

        _COMPILED.append(njit(cache=True)(_rhs_kernel))
    kernel = _COMPILED[0]
    lam, pw, lin, cand, offsets, src, rel, xs, k = seg.rhs_arrays()
    lam_neg = -lam
    command, t0 = seg.flow.command, seg.t_anchor

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        return kernel(t - t0, float(command(t)), lam_neg, pw, lin, cand, offsets, src, rel, xs, k)

    return rhs


def _rows_at(dense: Any, n: int, ts: np.ndarray) -> np.ndarray:
    """``x`` rows (first ``n``) of a step interpolant at times ``ts``: shape (len(ts), n)."""
    rows = slice(0, n)
    coef = dense.F[:, rows] if family(dense) == "dop853" else dense.Q[rows]
    return evaluate_rows(family(dense), coef, dense.y_old[rows], dense.t_old, dense.h, ts)


def _crossing_brackets(
    dense: Any,
    n: int,
    seg: ClosedWeightSegment,
    speed: np.ndarray,
    sub: np.ndarray,
    stats: dict,
    exact: bool = True,
) -> list[tuple[int, float, float, float]]:
    """Brackets ``(node, lo, hi, sign)`` of every node's first guard crossing in a step.

    1. The ``x`` rows of the interpolant are sampled at ``sub`` (including both ends);
       a node whose guard ``|x_i - xs_i| - delta`` is ``>= 0`` at a sample has its
       first crossing bracketed by that sample and the one before.
    2. A node whose guard could rise to zero *between* two samples and fall back, by
       the speed bound ``U_i >= |x_i'|`` (``m_a + m_b < U_i (s_b - s_a)`` for the
       margins ``m = -g`` at consecutive samples), is checked exactly: its row of the
       interpolant is a polynomial of degree <= 7, whose extrema (roots of the
       derivative) say whether and where it leaves the band. This is what makes a
       double crossing inside a step impossible to miss (relative to the interpolant).
    """
    t_old, h = dense.t_old, dense.t - dense.t_old
    ts = t_old + h * sub
    ts[-1] = dense.t
    xs, delta = seg.xs, seg.delta
    X = _rows_at(dense, n, ts)
    D = X - xs
    G = seg.guard(X)
    hit = G >= 0
    first = np.where(hit.any(axis=0), hit.argmax(axis=0), sub.size)
    out: list[tuple[int, float, float, float]] = []
    for i in np.flatnonzero(first < sub.size):
        k = int(first[i])
        out.append((int(i), float(ts[max(k - 1, 0)]), float(ts[k]), 1.0 if D[k, i] >= 0 else -1.0))
    if not exact:
        return out
    # Excursions between samples (before each node's first sampled hit).
    pair = -(G[:-1] + G[1:])  # m_a + m_b
    reach = 1.1 * speed * (h * np.diff(sub))[:, None]
    before = np.arange(1, sub.size)[:, None] < first[None, :]
    suspect = np.flatnonzero(((pair < reach) & before).any(axis=0))
    if suspect.size == 0:
        return out
    stats["exact_checks"] = stats.get("exact_checks", 0) + int(suspect.size)
    coef = _VINV @ _rows_at(dense, n, t_old + h * _CHEB)[:, suspect]  # (8, k), increasing powers
    coef[0] -= xs[suspect]
    # Region to certify: up to the sample before the node's first sampled hit (the hit's
    # own bracket is solved by brentq), or the whole step.
    s_end = np.where(first[suspect] < sub.size, sub[np.maximum(first[suspect] - 1, 0)], 1.0)
    # Bernstein hull of p - xs on [0, s_end]: inside (-delta, delta) means no crossing.
    vals = np.einsum("jkq,kq->jq", (_CHEB[:, None] * s_end[None, :])[:, None, :] ** _POW[None, :, None], coef)
    unsafe = np.flatnonzero(np.abs(_BINV @ vals).max(axis=0) >= delta)
    found = {b[0]: b for b in out}
    for q in unsafe:
        i = int(suspect[q])
        c = coef[:, q]
        crit = np.roots((c[1:] * _POW[1:])[::-1])
        crit = np.sort(crit.real[(np.abs(crit.imag) < 1e-9) & (crit.real > 0) & (crit.real < s_end[q])])
        pts = np.concatenate([[0.0], crit, [s_end[q]]])
        vals_q = np.polynomial.polynomial.polyval(pts, c)
        over = np.flatnonzero(np.abs(vals_q) >= delta)
        if over.size == 0 or over[0] == 0:
            continue
        j = int(over[0])
        lo, hi = float(t_old + h * pts[j - 1]), float(t_old + h * pts[j])
        found[i] = (i, lo, hi, 1.0 if vals_q[j] >= 0 else -1.0)
    return sorted(found.values())


def _cascade(aut, disc, closed, layout, anchor, rule, t, y, fired, opts, T, events, jump_times):
    """Jumps at the same instant ``t`` after a jump of a general rule (in place on ``disc``,
    ``y``'s ``eta`` rows and the event lists): reset ``eta`` for the nodes that ``fired``,
    then while some node's guard is ``> 0`` strictly (and ``e_i != 0``: a node that has
    just broadcast cannot fire), those nodes broadcast in a new jump. Returns the budget's
    ``(cause, message)`` or ``None``."""
    n = aut.n
    net = aut.network
    mask = np.zeros(n, dtype=bool)
    mask[fired] = True
    if rule.n_internal:
        y[2 * n + 1 :] = rule.reset_internal(y[2 * n + 1 :], mask)
    x = y[:n]
    while True:
        rg = _RuleGuard(rule, net, aut.command, disc.xs, n)
        eta = y[2 * n + 1 :] if rg.n_eta else None
        g = rg.values(t, x, eta)
        nodes = np.flatnonzero((g > 0) & (x != disc.xs))
        if nodes.size == 0:
            return None
        seg = ClosedWeightSegment.build(
            aut.segment(t, disc), closed, t, anchor, disc.active, disc.low, layout
        )
        u_pre = seg.rhs(t, y[: 2 * n + 1])[:n]
        events.add(t, nodes, len(jump_times) + 1, u_pre, x, y[2 * n + 1 :] if rule.n_internal else None)
        jump_times.append(t)
        aut.jump(disc, nodes, x[nodes])
        if rule.n_internal:
            mask[:] = False
            mask[nodes] = True
            y[2 * n + 1 :] = rule.reset_internal(y[2 * n + 1 :], mask)
        stop = budget_exceeded(
            t,
            len(events),
            jump_times,
            max_events=opts.max_events,
            zeno_jumps=opts.zeno_jumps,
            zeno_window=opts.zeno_window,
            horizon=T,
            nodes=aut.n,
            event_times=events.time,
        )
        if stop is not None:
            return stop


def simulate_continuous(
    automaton: HybridAutomaton,
    x0: Any,
    horizon: float,
    *,
    options: ContinuousOptions | None = None,
    progress: Callable[[float, int], None] | None = None,
) -> HybridArc:
    """Simulate the closed loop on ``[0, horizon]`` with exact event location.

    Parameters
    ----------
    automaton : HybridAutomaton
        The closed loop.
    x0 : array_like, shape (n,)
        Initial node states (``xs(0) = x0``, not an event).
    horizon : float
        End time ``T``.
    options : ContinuousOptions, optional
        Tolerances and budgets.
    progress : callable, optional
        Called as ``progress(t, events_so_far)`` after each jump and segment.

    Returns
    -------
    HybridArc
    """
    opts = options or ContinuousOptions()
    T = check_horizon(horizon)
    if not isinstance(automaton, HybridAutomaton):
        raise ConfigError(f"`automaton` must be a HybridAutomaton (got {type(automaton).__name__}).")
    aut = automaton
    net = aut.network
    n, m = net.n, net.m
    y0, disc0 = aut.initial_state(x0)
    disc = disc0.thaw()
    delta = aut.delta
    law = aut.law
    cmd = aut.command
    closed = law.filter_closed_form()
    layout = ClosedWeightLayout.of(aut.roles)
    _, a0, th0, ga0 = aut.split(y0)
    anchor = np.column_stack([ga0, th0, a0])  # edge states (gamma, theta, a) at the anchor
    y = np.concatenate([y0[:n], np.zeros(n + 1)])  # [x | int (xs - c)^2 | int |u|^2]
    t = 0.0
    check_switches(cmd, T, engine="continuous")
    breakpoints = np.append(cmd.switching_times(0.0, T), T)
    traj = ClosedWeightTrajectory(n, m, closed.basis)
    events = EventLog()
    jump_times: list[float] = []
    stats = {"steps": 0, "rhs_evaluations": 0, "restarts": 0, "root_solves": 0}
    cause, message = TerminationCause.T_REACHED_END, "The horizon was reached."
    import scipy.integrate
    from scipy.optimize import brentq

    solver_cls = getattr(scipy.integrate, opts.method)
    h_prev: float | None = None
    max_step = math.inf if opts.max_step is None else opts.max_step
    c_bound = cmd.value_bound()
    start_wall = _time.perf_counter()
    sub = np.linspace(0.0, 1.0, opts.n_sub + 2)
    # Any rule but the paper's constant threshold with the automaton's delta: guards from
    # hybrid_oc.trigger, sampled densely, cascades at a jump, eta integrated with x.
    general = not aut.constant_trigger
    rule = aut.trigger
    if general:
        sub = np.linspace(0.0, 1.0, max(opts.n_sub, MIN_RULE_SUB) + 2)
        if rule.n_internal:
            y = np.concatenate([y, rule.initial_internal(n)])

    while t < T and cause is TerminationCause.T_REACHED_END:
        t_bound = float(breakpoints[np.searchsorted(breakpoints, t, side="right")])
        first = None if h_prev is None else min(h_prev, t_bound - t)
        seg = ClosedWeightSegment.build(aut.segment(t, disc), closed, t, anchor, disc.active, disc.low, layout)
        if opts.store:
            traj.anchor(t, seg.coef)
        speed = seg.speed_bound(c_bound)
        rhs = _compiled_rhs(seg) if opts.compiled else seg.rhs
        if general:
            rg = _RuleGuard(rule, net, cmd, seg.xs, n)
            if rule.n_internal:
                rhs = _rule_rhs(rhs, rg)
        solver = solver_cls(
            rhs,
            t,
            y,
            t_bound,
            rtol=opts.rtol,
            atol=opts.atol,
            max_step=max_step,
            first_step=first if first and first > 0 else None,
        )
        stats["restarts"] += 1
        reached: tuple[float, np.ndarray] | None = None  # the last step taken whole (t, y)
        mid_step = False  # stopped inside the segment, not at a jump or its end
        while True:
            status = solver.step()
            if solver.status == "failed":
                cause = TerminationCause.SOLVER_FAILED
                message = f"The integrator failed at t = {float(solver.t)!r}: {status}. Loosen `rtol`/`atol`."
                mid_step = True
                break
            stats["steps"] += 1
            t_old, t_new = solver.t_old, solver.t
            if stats["steps"] % 256 == 0:
                over = wall_exceeded(t_new, start_wall, opts.max_wall)
                if over is not None:
                    cause, message = over
                    mid_step = True
                    break
            if not np.all(np.isfinite(solver.y)):
                cause = TerminationCause.STATE_NOT_FINITE
                message = f"The state became non-finite at t = {float(t_new)!r}."
                mid_step = True
                break
            dense = solver.dense_output()
            if general:
                brackets = _rule_brackets(dense, n, rg, sub)
            else:
                brackets = _crossing_brackets(dense, n, seg, speed, sub, stats, opts.exact_guard)
            t_star = math.inf
            if brackets:
                # Only brackets that can hold the earliest root (or tie with it) are solved.
                min_hi = min(b[2] for b in brackets)
                brackets = [b for b in brackets if b[1] <= min_hi + opts.tie_tol]
                crossing = np.array([b[0] for b in brackets], dtype=np.int64)
                roots = np.empty(crossing.size)
                for q, (i, lo, hi, sgn) in enumerate(brackets):
                    fi = row_function(dense, i)
                    xs_i = float(seg.xs[i])

                    if general:

                        def g(tt: float, i=i, dense=dense, rg=rg) -> float:
                            yy = np.asarray(dense(tt), dtype=float)
                            eta_t = yy[2 * n + 1 :] if rg.n_eta else None
                            return float(rg.values(tt, yy[:n], eta_t)[i])
                    else:

                        def g(tt: float, fi=fi, sgn=sgn, xs_i=xs_i) -> float:
                            # the guard's branch that crosses (sgn is the side x_i moves to)
                            return sgn * (fi(tt) - xs_i) - delta

                    if g(lo) >= 0:
                        roots[q] = lo
                    elif g(hi) < 0:  # the two evaluation paths disagree by an ulp at a graze
                        roots[q] = hi
                    else:
                        roots[q] = brentq(g, lo, hi, xtol=opts.root_xtol, rtol=4 * np.finfo(float).eps)
                        stats["root_solves"] += 1
                t_star = float(roots.min())
            if not t_star < T:  # no crossing in this step, or one at the horizon (outside [0, T))
                if opts.store:
                    traj.append(dense, t_new)
                h_prev = t_new - t_old
                if solver.status == "finished":
                    t, y = t_new, solver.y.copy()
                    anchor = seg.edge_states(t)
                    break
                reached = (float(t_new), solver.y)  # the solver replaces its y each step
                continue
            y_star = dense(t_star)
            y_star = np.asarray(y_star, dtype=float)
            if general:
                eta_s = y_star[2 * n + 1 :] if rg.n_eta else None
                gnow = np.where(y_star[:n] != seg.xs, rg.values(t_star, y_star[:n], eta_s), -np.inf)
            else:
                gnow = guard(y_star[:n], seg.xs, delta)
            nodes = set(crossing[roots <= t_star + opts.tie_tol].tolist())
            nodes |= set(np.flatnonzero(gnow >= -opts.guard_tol).tolist())
            nodes_arr = np.array(sorted(nodes), dtype=np.int64)
            # Slope d/dt (x_i - xs_i) = u_i just before the jump (old discrete state).
            u_pre = rhs(t_star, y_star)[:n]
            eta_star = y_star[2 * n + 1 :] if general and rule.n_internal else None  # eta_i(t*), dynamic rule
            events.add(t_star, nodes_arr, len(jump_times) + 1, u_pre, y_star, eta_star)
            jump_times.append(t_star)
            # Edge states at the jump under the old targets: the next segment's anchor.
            anchor = seg.edge_states(t_star)
            aut.jump(disc, nodes_arr, y_star[nodes_arr])  # the next restart builds the new segment
            if opts.store:
                traj.append(dense, t_star)
            h_prev = t_new - t_old  # the accepted step length (not its truncation at t_star)
            t, y = t_star, y_star
            stop = report_progress(progress, t, len(events)) or budget_exceeded(
                t,
                len(events),
                jump_times,
                max_events=opts.max_events,
                zeno_jumps=opts.zeno_jumps,
                zeno_window=opts.zeno_window,
                horizon=T,
                start_wall=start_wall,
                max_wall=opts.max_wall,
                nodes=aut.n,
                event_times=events.time,
            )
            if general and stop is None:
                stop = _cascade(aut, disc, closed, layout, anchor, rule, t, y, nodes_arr, opts, T,
                                events, jump_times)  # fmt: skip
            if stop is not None:
                cause, message = stop
            break
        if mid_step and reached is not None:  # the arc ends where its stored steps end
            t, y = reached[0], reached[1].copy()
        stats["rhs_evaluations"] += solver.nfev
        if cause is TerminationCause.T_REACHED_END:
            stop = report_progress(progress, t, len(events))
            if stop is not None:
                cause, message = stop

    stats["wall_time"] = _time.perf_counter() - start_wall
    return HybridArc(
        automaton=aut,
        x0=np.asarray(x0, dtype=float).copy(),
        horizon=T,
        t_final=float(t),
        events=events.table(),
        trajectory=traj if opts.store else None,
        termination=cause,
        message=message,
        engine="continuous",
        options=asdict(opts),
        stats=stats,
        integrals={"sq_err": y[n : 2 * n].copy(), "effort": float(y[2 * n])},
    )
