"""Public test helpers: hypothesis strategies and invariant checks for hybrid arcs.

Use them in your own pytest property tests (hypothesis is the optional extra
``pip install hybrid-oc[testing]``; the invariant checks need only numpy)::

    from hypothesis import given, settings
    from hybrid_oc.testing import scenarios, check_invariants
    import hybrid_oc as hoc

    @settings(max_examples=10, deadline=None)
    @given(scenarios(max_n=6, horizon=2.0))
    def test_my_property(sc):
        arc = hoc.simulate(sc)
        check_invariants(arc)

Each ``check_*`` raises :class:`AssertionError` with the offending time, node or edge
and returns a small dict of measured margins when the invariant holds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hybrid_oc.command import FilteredSquareWave
from hybrid_oc.coupling import OrchestratedCoupling, StaticCoupling
from hybrid_oc.network import Network
from hybrid_oc.scenarios import Scenario
from hybrid_oc.trigger import (
    ConstantThreshold,
    DynamicTrigger,
    ExponentialThreshold,
    RelativeThreshold,
    TriggerRule,
    broadcasts_in_force,
    disagreement,
    trigger_from_dict,
)

__all__ = [
    "check_event_times_increase",
    "check_guard_invariant",
    "check_invariants",
    "check_laplacian_rows",
    "check_trigger_invariant",
    "check_weight_box",
    "couplings",
    "networks",
    "petc_laws",
    "random_network",
    "scenarios",
    "setc_laws",
    "static_triggers",
    "triggers",
]


# --------------------------------------------------------------------------- builders
def random_network(rng: np.random.Generator, n: int, *, extra_edges: int = 0, n_leaders: int = 1) -> Network:
    """A random connected graph: a random spanning tree plus ``extra_edges`` chords."""
    perm = rng.permutation(n)
    edges = {tuple(sorted((int(perm[i]), int(perm[rng.integers(0, i)])))) for i in range(1, n)}
    tries = 0
    while len(edges) < n - 1 + extra_edges and tries < 10 * (extra_edges + 1):
        i, j = rng.choice(n, size=2, replace=False)
        edges.add(tuple(sorted((int(i), int(j)))))
        tries += 1
    leaders = tuple(int(v) for v in rng.choice(n, size=min(n_leaders, n), replace=False))
    return Network(n, sorted(edges), leaders)


# --------------------------------------------------------------------------- strategies
def _st():
    try:
        from hypothesis import strategies as st
    except ImportError as exc:  # pragma: no cover
        raise ImportError(
            "hybrid_oc.testing strategies need hypothesis: pip install hybrid-oc[testing]"
        ) from exc
    return st


def networks(min_n: int = 2, max_n: int = 8, max_leaders: int = 2):
    """Strategy of connected :class:`Network` objects with 1..max_leaders leaders."""
    st = _st()

    @st.composite
    def build(draw):
        n = draw(st.integers(min_n, max_n))
        seed = draw(st.integers(0, 2**32 - 1))
        extra = draw(st.integers(0, max(0, n * (n - 1) // 2 - (n - 1))).map(lambda k: min(k, n)))
        leaders = draw(st.integers(1, min(max_leaders, n)))
        return random_network(np.random.default_rng(seed), n, extra_edges=extra, n_leaders=leaders)

    return build()


def setc_laws(a_range: tuple[float, float] = (0.3, 6.0)):
    """Strategy of :class:`StaticCoupling` laws."""
    st = _st()
    return st.floats(*a_range).map(StaticCoupling)


def petc_laws(*, remark4: Any = None, exclusion: Any = None):
    """Strategy of :class:`OrchestratedCoupling` laws (paper-like parameter ranges)."""
    st = _st()
    return st.builds(
        OrchestratedCoupling,
        a_min=st.floats(0.2, 1.0),
        a_max=st.floats(2.0, 20.0),
        eps=st.floats(0.06, 0.12),
        gamma_low=st.floats(0.2, 0.4),
        remark4=st.sampled_from(["max", "mirror"]) if remark4 is None else st.just(remark4),
        exclusion=st.booleans() if exclusion is None else st.just(exclusion),
    )


def couplings():
    """Strategy of SETC or PETC laws."""
    st = _st()
    return st.one_of(setc_laws(), petc_laws())


def static_triggers(*, kinds: Any = None, floor: Any = None):
    """Strategy of static broadcast rules with valid parameters (paper-like ranges).

    Parameters
    ----------
    kinds : sequence of str, optional
        Among ``"constant"``, ``"exponential"``, ``"relative"`` (default: all three).
    floor : bool, optional
        Relative rule: ``True`` draws a positive floor (Zeno excluded), ``False`` none,
        ``None`` either.
    """
    st = _st()
    kinds = ("constant", "exponential", "relative") if kinds is None else tuple(kinds)
    options = []
    if "constant" in kinds:
        options.append(st.floats(0.03, 0.1).map(ConstantThreshold))
    if "exponential" in kinds:

        @st.composite
        def exponential(draw):
            c0 = draw(st.one_of(st.just(0.0), st.floats(0.005, 0.08)))
            c1 = draw(st.one_of(st.just(0.0), st.floats(0.005, 0.2)))
            if c0 + c1 < 0.005:
                c1 = 0.05
            return ExponentialThreshold(c0, c1, draw(st.floats(0.1, 2.0)))

        options.append(exponential())
    if "relative" in kinds:
        if floor is None:
            fl = st.one_of(st.just(0.0), st.floats(0.005, 0.05))
        elif floor:
            fl = st.floats(0.005, 0.05)
        else:
            fl = st.just(0.0)
        options.append(st.builds(RelativeThreshold, sigma=st.floats(0.05, 0.45), floor=fl))
    if not options:
        raise ValueError(f"`kinds` must name at least one static rule (got {kinds!r}).")
    return st.one_of(*options)


def triggers(*, kinds: Any = None, floor: Any = None, eta0_positive: bool = False):
    """Strategy of broadcast rules (:mod:`hybrid_oc.trigger`) with valid parameters.

    Parameters
    ----------
    kinds : sequence of str, optional
        Among ``"constant"``, ``"exponential"``, ``"relative"``, ``"dynamic"`` (default:
        all). The dynamic rule's base is drawn from the static kinds requested (all
        three if none is).
    floor : bool, optional
        As in :func:`static_triggers` (also for a dynamic rule's relative base).
    eta0_positive : bool
        Dynamic rule: draw ``eta0 > 0`` (Yi et al.'s Zeno exclusion).
    """
    st = _st()
    kinds = ("constant", "exponential", "relative", "dynamic") if kinds is None else tuple(kinds)
    static = tuple(k for k in kinds if k != "dynamic")
    options = [static_triggers(kinds=static, floor=floor)] if static else []
    if "dynamic" in kinds:
        options.append(
            st.builds(
                DynamicTrigger,
                base=static_triggers(kinds=static or None, floor=floor),
                theta=st.floats(0.1, 10.0),
                beta=st.floats(0.1, 5.0),
                delta_eta=st.floats(0.0, 1.0),
                eta0=st.floats(1e-4, 1e-2)
                if eta0_positive
                else st.one_of(st.just(0.0), st.floats(1e-4, 1e-2)),
            )
        )
    return st.one_of(*options)


def scenarios(
    min_n: int = 2,
    max_n: int = 6,
    *,
    horizon: float = 2.0,
    delta: tuple[float, float] = (0.03, 0.1),
    laws=None,
    engine: str = "continuous",
    engine_options: dict | None = None,
):
    """Strategy of complete :class:`Scenario` objects (canonical command, short horizon).

    The command period is drawn so that at least one switch happens within ``horizon``.
    """
    st = _st()

    @st.composite
    def build(draw):
        net = draw(networks(min_n, max_n))
        x0 = draw(st.lists(st.floats(-1.0, 1.0), min_size=net.n, max_size=net.n).map(np.asarray))
        period = draw(st.floats(0.6 * horizon, 1.6 * horizon))
        tau = draw(st.floats(0.05, 0.3))
        law = draw(couplings() if laws is None else laws)
        d = draw(st.floats(*delta))
        return Scenario(
            name="hypothesis",
            network=net,
            x0=x0,
            command=FilteredSquareWave(period=period, tau=tau),
            coupling=law,
            delta=d,
            horizon=horizon,
            engine=engine,
            engine_options=dict(engine_options or {}),
        )

    return build()


# --------------------------------------------------------------------------- invariants
def _dense_grid(arc: Any, n_points: int) -> np.ndarray:
    return np.union1d(np.linspace(0.0, arc.t_final, n_points), arc.jump_times)


def _first_non_finite(values: np.ndarray, t: np.ndarray) -> tuple[float, int] | None:
    """``(time, column)`` of the first non-finite entry of ``values`` (K, n), else ``None``."""
    bad = ~np.isfinite(values)
    if not bad.any():
        return None
    k, j = np.unravel_index(int(np.argmax(bad)), bad.shape)
    return float(t[k]), int(j)


def _rule_of(arc: Any) -> TriggerRule | None:
    """The broadcast rule the arc was simulated with (``arc.automaton.trigger``), if known."""
    return getattr(getattr(arc, "automaton", None), "trigger", None)


def _paper_rule(arc: Any) -> bool:
    """Whether the arc runs the paper's ``|x_i - xs_i| >= delta`` (unknown: assumed)."""
    aut = getattr(arc, "automaton", None)
    return True if aut is None else bool(getattr(aut, "constant_trigger", True))


def check_guard_invariant(arc: Any, *, n_points: int = 4000, tol: float = 1e-7) -> dict[str, float]:
    """``|x_i(t) - xs_i(t)| <= delta + tol`` on a dense grid (``outer_event_rule``).

    For the sampled engine the bound is ``delta + Ts max|u|`` (guards are only sampled).
    A non-finite state fails (a NaN compares false with every bound).
    """
    t = _dense_grid(arc, n_points)
    gap = np.abs(np.asarray(arc.x(t), dtype=float) - np.asarray(arc.xs(t), dtype=float))
    where = _first_non_finite(gap, t)
    if where is not None:
        raise AssertionError(f"|x_i - xs_i| is not finite at t = {where[0]!r}, node {where[1]}")
    bound = arc.delta + tol
    if arc.engine == "sampled":
        u = np.abs(np.asarray(arc.u(t), dtype=float))
        where = _first_non_finite(u, t)
        if where is not None:
            raise AssertionError(f"u_i is not finite at t = {where[0]!r}, node {where[1]}")
        bound += arc.options["Ts"] * float(np.max(u))
    worst = np.unravel_index(np.argmax(gap), gap.shape)
    if gap[worst] > bound:
        raise AssertionError(
            f"|x_i - xs_i| = {gap[worst]:.3e} > delta + tol = {bound:.3e} at t = {float(t[worst[0]])!r}, "
            f"node {worst[1]}"
        )
    return {"max_gap": float(gap[worst]), "bound": bound}


def check_weight_box(arc: Any, *, n_points: int = 4000, tol: float = 1e-9) -> dict[str, float]:
    """Every weight finite and in the law's box ``arc.law.weight_box()``.

    For the orchestrated law ``[min(a0, a_min, gamma_low a_max), max(a0, a_min,
    gamma_high a_max)]`` (:meth:`hybrid_oc.coupling.OrchestratedCoupling.weight_box`).
    """
    lo, hi = arc.law.weight_box()
    t = _dense_grid(arc, n_points)
    w = np.asarray(arc.weights(t), dtype=float)
    where = _first_non_finite(w, t)
    if where is not None:
        raise AssertionError(f"weight a_e is not finite at t = {where[0]!r}, edge {where[1]}")
    wmin, wmax = float(w.min()), float(w.max())
    if wmin < lo - tol or wmax > hi + tol:
        raise AssertionError(f"weights leave the box [{lo}, {hi}]: observed [{wmin}, {wmax}]")
    return {"min": wmin, "max": wmax, "lo": lo, "hi": hi}


def check_event_times_increase(arc: Any) -> dict[str, float]:
    """Event times are finite and in ``[0, t_final]``; per-node event times strictly
    increase; the table is time-ordered."""
    ev = arc.events
    if not np.all(np.isfinite(ev.time)):
        k = int(np.flatnonzero(~np.isfinite(ev.time))[0])
        raise AssertionError(f"event {k} has a time that is not finite: {ev.time[k]!r}")
    if ev.time.size and (ev.time[0] < 0 or ev.time[-1] > arc.t_final * (1 + 1e-12)):
        raise AssertionError(f"event times run outside [0, t_final = {arc.t_final!r}]")
    if np.any(np.diff(ev.time) < 0):
        k = int(np.flatnonzero(np.diff(ev.time) < 0)[0])
        raise AssertionError(f"event table not time-ordered at row {k}: {ev.time[k]} > {ev.time[k + 1]}")
    min_gap = np.inf
    for i in range(arc.network.n):
        ti = ev.for_node(i)
        if ti.size > 1:
            d = np.diff(ti)
            if np.any(d <= 0):
                raise AssertionError(f"node {i} fires twice at t = {ti[np.flatnonzero(d <= 0)[0]]!r}")
            min_gap = min(min_gap, float(d.min()))
    return {"min_inter_event": float(min_gap)}


def check_laplacian_rows(arc: Any, *, n_points: int = 200, tol: float = 1e-12) -> dict[str, float]:
    """The arc's weights form a valid weighted graph and ``F(G(t))`` is built from them.

    At ``n_points`` times on ``[0, t_final]``, with ``a = arc.weights(t)``:

    * every directed weight is finite and ``>= 0``;
    * the weights obey the law's algebraic rules (``arc.law.edge_roles``): Remark 3
      and ``remark4="mirror"`` edges equal their reverse edge (``a_ij = a_ji``),
      ``remark4="max"`` edges the largest weight of their neighbour;
    * the closed-loop matrix of :mod:`hybrid_oc.closed_loop` (the one place ``F`` is
      built; ``closed_loop_dense`` for ``n <= 200``, ``closed_loop_sparse`` beyond)
      equals ``L + K D`` with ``L = D - A`` assembled here from the edge list (``A_ij = a_ij``,
      ``D = diag(sum_j a_ij)``), :meth:`Network.laplacian` equals ``D - A``, and its rows
      sum to zero (``L 1 = 0``).

    Comparisons are relative to ``max(1, max_e a_e max_i deg_i)`` with ``tol``.
    """
    from hybrid_oc.closed_loop import closed_loop_dense, closed_loop_sparse

    net = arc.network
    n, src, dst, k = net.n, net.src, net.dst, net.k
    ts = np.linspace(0.0, arc.t_final, n_points)
    W = np.atleast_2d(np.asarray(arc.weights(ts), dtype=float))
    if W.shape != (ts.size, net.m):
        raise AssertionError(f"weights have shape {W.shape}, expected {(ts.size, net.m)}")
    where = _first_non_finite(W, ts)
    if where is not None:
        raise AssertionError(f"weight a_e is not finite at t = {where[0]!r}, edge {where[1]}")
    if W.min() < 0:
        kk, e = np.unravel_index(int(np.argmin(W)), W.shape)
        raise AssertionError(
            f"negative weight a_e = {W[kk, e]:.6g} at t = {float(ts[kk])!r}, edge {e} "
            f"({int(src[e])} -> {int(dst[e])})"
        )
    scale = max(1.0, float(W.max()) * float(np.max(net.degree)))
    law = getattr(arc, "law", None)
    role_err = 0.0
    if law is not None and hasattr(law, "edge_roles"):
        roles = law.edge_roles(net)
        if roles.algebraic:
            diff = np.abs(roles.effective(W) - W)
            kk, e = np.unravel_index(int(np.argmax(diff)), diff.shape)
            role_err = float(diff[kk, e])
            if role_err > tol * scale:
                kind = "mirror (a_ij = a_ji)" if e in set(roles.mirror.tolist()) else "max"
                raise AssertionError(
                    f"edge {e} ({int(src[e])} -> {int(dst[e])}) breaks its algebraic {kind} rule at "
                    f"t = {float(ts[kk])!r}: a_e = {W[kk, e]:.9g}, rule gives {roles.effective(W[kk])[e]:.9g}"
                )
    import scipy.sparse as sps

    def _max_abs(M: Any) -> tuple[float, int]:
        """Largest ``|entry|`` of a dense or sparse matrix and its row."""
        if sps.issparse(M):
            M = sps.coo_matrix(M)
            if M.nnz == 0:
                return 0.0, 0
            j = int(np.argmax(np.abs(M.data)))
            return float(abs(M.data[j])), int(M.row[j])
        i, _ = np.unravel_index(int(np.argmax(np.abs(M))), M.shape)
        return float(np.max(np.abs(M))), int(i)

    dense = n <= 200
    worst_F = worst_L = worst_row = 0.0
    for kk, tk in enumerate(ts):
        w = W[kk]
        # the reference, assembled here from the edge list: A_ij = a_ij, D = diag(row sums)
        A = sps.csr_matrix((w, (src, dst)), shape=(n, n))  # duplicates would be summed
        d = np.asarray(A.sum(axis=1)).ravel()
        L_ref = sps.diags(d) - A
        F_ref = L_ref + sps.diags(k * d)
        if dense:
            F_lib = closed_loop_dense(net, w)
            errF, i = _max_abs(F_lib - F_ref.toarray())
        else:
            errF, i = _max_abs(closed_loop_sparse(net, w) - F_ref)
        L_lib = net.laplacian(w)
        errL, _ = _max_abs(L_lib - L_ref)
        row = float(np.max(np.abs(L_lib @ np.ones(n))))
        worst_F, worst_L, worst_row = max(worst_F, errF), max(worst_L, errL), max(worst_row, row)
        if max(errF, errL, row) > tol * scale:
            raise AssertionError(
                f"at t = {float(tk)!r}: |F - (D - A + K D)| = {errF:.3e} (row {i}), "
                f"|L - (D - A)| = {errL:.3e}, max |L 1| = {row:.3e} (tolerance {tol * scale:.3e})"
            )
    return {
        "max_row_sum": worst_row,
        "max_F_error": worst_F,
        "max_L_error": worst_L,
        "max_role_error": role_err,
        "min_weight": float(W.min()),
    }


def _sample_grid(arc: Any) -> np.ndarray:
    """The sampled engine's sample instants ``t_k = k Ts`` (``k = 0..M``) of an arc."""
    traj = getattr(arc, "trajectory", None)
    if getattr(traj, "kind", None) == "grid":
        return np.asarray(traj.t, dtype=float)
    Ts = float(arc.options["Ts"])
    return np.arange(int(round(arc.t_final / Ts)) + 1) * Ts


def check_trigger_invariant(
    arc: Any, rule: Any = None, *, eta: Any = None, n_points: int = 4000, tol: float = 1e-9
) -> dict[str, Any]:
    """A broadcast rule's own invariant between broadcasts, and its guard at the events.

    With ``e = x - xs``, ``z`` from the broadcasts (:func:`hybrid_oc.trigger.disagreement`)
    and ``eta`` the internal states:

    * on a dense grid and right after every jump: ``guard <= tol`` (static rules:
      ``|e_i| <= threshold_i``; dynamic rule: ``theta (e_i^2 - r_i^2) <= eta_i``), and
      ``eta_i >= -tol``;
    * at every event, just before it: the broadcasting node's ``guard >= -tol`` (its
      condition was due: a crossing, or a threshold lowered by a simultaneous jump).

    **Sampled arcs.** The sampled engine tests the guard only at its samples
    ``t_k = k Ts``, with the broadcasts in force before that sample's jump; a node whose
    threshold is lowered by a neighbour's broadcast at ``t_k`` fires one sample late
    (docs/sampled-scheme.md). Between samples the guard may therefore exceed ``0`` by the
    drift ``|x_i(t) - x_i(t_k)| <= Ts |u_i|`` plus the fall of the threshold since the
    test at ``t_k``. The grid check of a sampled arc evaluates the guard as the engine
    tested it: at the last sample ``t_k <= t``, with the broadcasts before ``t_k``'s jump,
    ``c(t_k)``, ``eta(t_k)`` and ``|e_i|`` reduced by that drift (``|e_i(t_k^+)| >=
    |e_i(t)| - |x_i(t) - x_i(t_k)|``, ``xs`` being constant between samples). The
    allowance used (raw guard minus the checked one) is returned as ``"allowance"``.

    **Dynamic rule.** The invariant between broadcasts needs ``eta(t)`` (``arc.eta`` or the
    ``eta`` argument, a callable ``eta(t) -> (K, n)``). A :class:`~hybrid_oc.result.HybridArc`
    keeps ``eta_i`` only at its events (``events.internal``): then only the event checks
    run, with that column, and ``"skipped"`` in the result says what was not checked; with
    neither, nothing is checked and ``"skipped"`` says why. Static rules never skip
    (``"skipped"`` is ``None``).

    Parameters
    ----------
    arc : HybridArc or compatible
        Needs ``network``, ``t_final``, ``events``, ``x(t)``, ``xs(t, side)``, ``c(t)``;
        ``jump``/``x`` columns of the events for cascades; ``engine``, ``options["Ts"]``
        for a sampled arc.
    rule : TriggerRule or dict, optional
        Default: the arc's own rule (``arc.automaton.trigger``).
    """
    if rule is None:
        rule = _rule_of(arc)
        if rule is None:
            raise ValueError("check_trigger_invariant needs `rule`: the arc does not carry its broadcast rule.")
    rule = trigger_from_dict(rule)
    if not isinstance(rule, TriggerRule):  # pragma: no cover
        raise TypeError(rule)
    net = arc.network
    ev = arc.events
    ev_t = np.asarray(ev.time, dtype=float)
    ev_n = np.asarray(ev.node, dtype=np.int64)
    eta_fn = eta if eta is not None else getattr(arc, "eta", None)
    if eta_fn is not None and not callable(eta_fn):
        raise TypeError(f"`eta` must be a callable eta(t) -> (K, n) (got {type(eta_fn).__name__}).")
    ev_eta = getattr(ev, "internal", None) if rule.n_internal else None
    sampled = getattr(arc, "engine", None) == "sampled"
    result: dict[str, Any] = {
        "max_guard": math.nan,
        "bound": tol,
        "allowance": 0.0,
        "min_eta": math.inf,
        "min_guard_at_events": math.inf,
        "skipped": None,
    }
    between = True
    if rule.n_internal and eta_fn is None:
        between = False
        if ev_eta is None:
            result["skipped"] = (
                f"{rule.label()}: not checked: the dynamic rule's guard needs eta(t), and the arc "
                "keeps no eta (no callable arc.eta, no events.internal column); pass `eta=`"
            )
            return result
        result["skipped"] = (
            f"{rule.label()}: the invariant between broadcasts is not checked: it needs eta(t), "
            "and the arc keeps eta_i only at its events (events.internal); the event checks ran"
        )

    def zabs(xs: np.ndarray, c: Any) -> np.ndarray | None:
        if not rule.uses_disagreement:
            return None
        return np.abs(disagreement(net, xs, np.asarray(c, dtype=float).reshape(-1)))

    if between:
        t = np.union1d(np.linspace(0.0, arc.t_final, n_points), ev_t)
        x = np.atleast_2d(arc.x(t))
        e = x - np.atleast_2d(arc.xs(t, side="right"))
        where = _first_non_finite(e, t)
        if where is not None:
            raise AssertionError(f"{rule.label()}: x_i - xs_i is not finite at t = {where[0]!r}, node {where[1]}")
        et = np.atleast_2d(eta_fn(t)) if rule.n_internal else None
        g_raw = rule.guard(t[:, None], e, zabs(np.atleast_2d(arc.xs(t, side="right")), arc.c(t)), et)
        if sampled:
            grid = _sample_grid(arc)
            kk = np.clip(np.searchsorted(grid, t, side="right") - 1, 0, max(grid.size - 2, 0))
            tk = grid[kk]
            drift = np.abs(x - np.atleast_2d(arc.x(tk)))
            e_chk = np.maximum(np.abs(e) - drift, 0.0)
            et_k = np.atleast_2d(eta_fn(tk)) if rule.n_internal else None
            z_k = zabs(np.atleast_2d(arc.xs(tk, side="left")), arc.c(tk))
            g = rule.guard(tk[:, None], e_chk, z_k, et_k)
            result["allowance"] = float(np.max(g_raw - g)) if g.size else 0.0
        else:
            g = g_raw
        where = _first_non_finite(g, t)
        if where is not None:
            raise AssertionError(f"{rule.label()}: guard is not finite at t = {where[0]!r}, node {where[1]}")
        worst = np.unravel_index(np.argmax(g), g.shape)
        result["max_guard"] = float(g[worst])
        result["max_guard_raw"] = float(np.max(g_raw))
        if g[worst] > tol:
            how = (
                " (as the sampled engine tested it at the preceding sample, drift allowed)"
                if sampled
                else ""
            )
            raise AssertionError(
                f"{rule.label()}: guard = {g[worst]:.3e} > {tol:.3e} between broadcasts{how} at "
                f"t = {float(t[worst[0]])!r}, node {worst[1]}"
            )
        if et is not None and et.size:
            result["min_eta"] = float(np.min(et))
    if ev_t.size:
        order = np.argsort(ev_t, kind="stable")
        te, ne = ev_t[order], ev_n[order]
        rows = np.arange(te.size)
        xs_l = np.atleast_2d(arc.xs(te, side="left"))
        el = np.atleast_2d(arc.x(te)) - xs_l
        where = _first_non_finite(el, te)
        if where is not None:
            raise AssertionError(f"{rule.label()}: x_i - xs_i is not finite at t = {where[0]!r}, node {where[1]}")
        z_row = None
        if rule.uses_disagreement:
            # A node that fired in a cascade at one instant saw the broadcasts of the
            # earlier jumps at that instant.
            xf = broadcasts_in_force(te, ne, np.asarray(ev.jump)[order], np.asarray(ev.x)[order], xs_l)
            z_row = zabs(xf, arc.c(te))[rows, ne]
        eta_row = None
        if rule.n_internal:
            eta_row = (
                np.atleast_2d(eta_fn(te))[rows, ne] if eta_fn is not None else np.asarray(ev_eta, dtype=float)[order]
            )
            if not np.all(np.isfinite(eta_row)):
                raise AssertionError(f"{rule.label()}: eta is not finite at an event")
            result["min_eta"] = min(result["min_eta"], float(np.min(eta_row)))
        gl = rule.guard(te, el[rows, ne], z_row, eta_row)
        k = int(np.argmin(gl))
        due = float(gl[k])
        result["min_guard_at_events"] = due
        if not math.isfinite(due) or due < -max(tol, 1e-9 * max(1.0, float(np.max(np.abs(el))))):
            raise AssertionError(
                f"{rule.label()}: node {int(ne[k])} broadcast at t = {float(te[k])!r} "
                f"with guard {due:.3e} < 0 (too early)"
            )
    if result["min_eta"] < -tol:
        raise AssertionError(f"{rule.label()}: eta = {result['min_eta']:.3e} < 0")
    return result


def check_invariants(arc: Any, **kw: Any) -> dict[str, dict[str, Any]]:
    """Run every check above; returns their measured margins.

    ``kw`` (``n_points``, ``tol``) go to :func:`check_guard_invariant` and
    :func:`check_trigger_invariant`. The guard ``|x_i - xs_i| <= delta`` runs for the
    paper's rule (or an arc that does not say which rule it ran); the arc's own rule
    (``arc.automaton.trigger``) is checked by :func:`check_trigger_invariant`: between
    broadcasts, and at every event that its guard was due (an event moved earlier, or
    ``xs`` after a jump shifted, fails there), with the sampled engine's allowance on a
    sampled arc. For the dynamic rule without ``eta(t)`` only its event checks run (the
    result's ``"skipped"`` says so).
    """
    out: dict[str, dict[str, Any]] = {}
    if _paper_rule(arc):
        out["guard"] = check_guard_invariant(arc, **kw)
    out["weights"] = check_weight_box(arc)
    out["events"] = check_event_times_increase(arc)
    out["laplacian"] = check_laplacian_rows(arc)
    rule = _rule_of(arc)
    if rule is not None:
        out["trigger"] = check_trigger_invariant(arc, rule, **{"tol": 1e-7, **kw})
    return out
