"""Regression tests for the review of analysis/ and hybrid_oc.testing.

1. ``OrchestratedCoupling.weight_box`` counts ``a_min`` at both ends (idle weights settle
   at ``a_min``, which may lie above ``gamma_high a_max``);
2. the Zeno accumulation check: excluded where Theorem 2's (or a rule's) positive
   inter-event bound holds; otherwise a gap-ratio heuristic robust to one outlier gap;
3. ``hybrid_oc.testing``: ``check_laplacian_rows`` can fail, NaN fails the guard and box
   checks, ``check_invariants`` checks that every event was due;
4. ``check_trigger_invariant``: the sampled engine's allowance, and the dynamic rule
   without ``eta(t)`` (skipped with a reason, not a crash);
5. ``verify`` fails ``run.complete`` on an arc stopped before its horizon;
6. docs/numerics.md names the real closed-loop functions.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

import hybrid_oc as hoc
from analysis.triggers import accumulation_report, tail_accumulation
from analysis.verify import verify_arc
from analysis.zeno import detect_accumulation, zeno_report
from hybrid_oc.result import EventTable
from hybrid_oc.testing import (
    check_event_times_increase,
    check_guard_invariant,
    check_invariants,
    check_laplacian_rows,
    check_trigger_invariant,
    check_weight_box,
    triggers,
)
from hybrid_oc.trigger import ConstantThreshold, DynamicTrigger, RelativeThreshold

ROOT = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------- helpers
def _chain_scenario(trigger=None, horizon: float = 2.0) -> hoc.Scenario:
    net = hoc.Network(4, [(0, 1), (1, 2), (2, 3)], leaders=[0])
    return hoc.Scenario(
        name="chain",
        network=net,
        x0=np.array([0.31, -0.27, 0.52, -0.63]),
        command=hoc.FilteredSquareWave(period=2.0, tau=0.2),
        coupling=hoc.OrchestratedCoupling(a_min=0.3, a_max=3.0, eps=0.08),
        delta=0.05,
        horizon=horizon,
        **({} if trigger is None else {"trigger": trigger}),
    )


@pytest.fixture(scope="module")
def chain_arcs() -> dict[str, hoc.HybridArc]:
    sc = _chain_scenario()
    return {eng: hoc.simulate(sc, engine=eng) for eng in ("exact", "continuous", "sampled")}


def _tampered(arc, column: str, row: int, shift: float):
    cols = {c: np.array(getattr(arc.events, c), copy=True) for c in ("time", "node", "jump", "slope", "x")}
    cols[column][row] += shift
    return dataclasses.replace(arc, events=EventTable(**cols))


class _Proxy:
    """An arc with some methods replaced (everything else delegated)."""

    def __init__(self, arc, **override):
        self._arc = arc
        self.__dict__.update(override)

    def __getattr__(self, name):
        return getattr(self._arc, name)


# --------------------------------------------------------------------------- 1. weight box
BOX_LAW = dict(a_min=1.0, a_max=2.0, eps=0.08, gamma_low=0.2, gamma_high=0.4, a0=0.5)


def test_weight_box_counts_a_min_when_above_the_active_range():
    # gamma_high a_max = 0.8 < a_min = 1: idle weights settle at a_min, outside (0.4, 0.8)
    law = hoc.OrchestratedCoupling(**BOX_LAW)
    assert law.weight_box() == (0.4, 1.0)
    # lower end: min(a0, a_min, gamma_low a_max) in every arrangement
    assert hoc.OrchestratedCoupling(a_min=0.1, a_max=2.0, gamma_low=0.3, a0=0.5).weight_box() == (0.1, 2.0)
    assert hoc.OrchestratedCoupling(a_min=1.5, a_max=2.0, gamma_low=0.3, gamma_high=0.5, a0=2.5).weight_box() == (
        0.6,
        2.5,
    )


@pytest.mark.parametrize("seed", range(20))
def test_weight_box_is_the_hull_of_initial_value_and_filter_targets(seed):
    rng = np.random.default_rng(seed)
    a_min, a_max = sorted(rng.uniform(0.05, 5.0, 2))
    gl, gh = sorted(rng.uniform(0.05, 1.5, 2))
    a0 = rng.uniform(0.05, 5.0)
    law = hoc.OrchestratedCoupling(a_min=a_min, a_max=a_max, gamma_low=gl, gamma_high=gh, a0=a0)
    points = [a0, a_min, gl * a_max, gh * a_max]  # initial value, idle target, active range
    assert law.weight_box() == (min(points), max(points))


@pytest.mark.parametrize("engine", ["exact", "continuous", "sampled"])
def test_weight_box_holds_on_arcs_with_idle_target_above_active_range(engine):
    net = hoc.Network(3, [(0, 1), (1, 2)], leaders=[0])
    sc = hoc.Scenario(
        name="box",
        network=net,
        x0=np.array([0.93, 1.0, 1.04]),
        command=hoc.FilteredSquareWave(period=4.0, tau=0.2),
        coupling=hoc.OrchestratedCoupling(**BOX_LAW),
        delta=0.05,
        horizon=1.0,
    )
    arc = hoc.simulate(sc, engine=engine)
    rep = check_weight_box(arc)
    assert rep["max"] > 0.8 + 0.1  # the weights do leave the old box (0.4, 0.8)
    assert rep["max"] <= rep["hi"] == 1.0
    if engine == "exact":
        v = verify_arc(arc, box_random=50)
        for name in ("weights.in_box", "gao.i", "box.directed.L_cert", "box.symmetric.L_cert"):
            assert v.check(name).holds, v.check(name).detail
        assert (v.meta["lo"], v.meta["hi"]) == (0.4, 1.0)


# --------------------------------------------------------------------------- 2. Zeno
def test_zeno_static_arc_with_positive_bound_is_not_suspected():
    """The reviewer's static SETC arc: every inter-event time respects delta/xi_i > 0."""
    net = hoc.Network(4, [(0, 1), (0, 2), (1, 3), (2, 3)], leaders=[1, 3])
    sc = hoc.Scenario(
        name="z",
        network=net,
        x0=np.array([0.57685741, -0.39361034, -0.09300422, -0.73191661]),
        command=hoc.FilteredSquareWave(period=2.155783351104624, tau=0.23759116815751313),
        coupling=hoc.StaticCoupling(2.5977440227486364),
        delta=0.044241866847330474,
        horizon=2.0,
    )
    arc = hoc.simulate(sc, engine="exact")
    rep = verify_arc(arc, box_random=50)
    assert rep.check("zeno.bound_measured").holds
    acc = rep.check("zeno.accumulation")
    assert acc.holds, acc.detail
    assert rep.zeno.accumulation_excluded and "excluded" in acc.detail
    assert rep.failed == [], [c.name for c in rep.failed]
    # the tail-fitted heuristic alone does not flag it either (ratio ~0.95)
    for i in range(net.n):
        assert not detect_accumulation(arc.events.for_node(i), node=i, t_final=arc.t_final).suspected


def test_zeno_report_excludes_accumulation_only_where_the_bound_holds():
    k = np.arange(1, 13)
    times = 1.0 - 0.5**k  # geometric tail ending where the arc stops
    nodes = np.zeros(k.size, int)
    # xi = 100: bound delta/xi = 5e-4 > every inter-event time? min tau = 2.4e-4 -> violated
    rep = zeno_report(times, nodes, 1, 0.05, 1.0, [100.0])
    assert rep.violations[0] > 0 and rep.zeno_suspected and not rep.accumulation_excluded
    # xi = 1000: bound 5e-5 <= every inter-event time: accumulation excluded
    rep = zeno_report(times, nodes, 1, 0.05, 1.0, [1000.0])
    c = {x.name: x for x in rep.checks()}
    assert c["zeno.bound_measured"].holds and rep.accumulation_excluded
    assert c["zeno.accumulation"].holds, c["zeno.accumulation"].detail
    assert "excluded" in c["zeno.accumulation"].detail and "heuristic" in c["zeno.accumulation"].detail
    assert not rep.accumulation[0].suspected and rep.accumulation[0].reason.startswith("excluded")
    # an unbounded speed gives no positive bound: the heuristic decides
    rep = zeno_report(times, nodes, 1, 0.05, 1.0, [np.inf])
    assert rep.zeno_suspected and not rep.accumulation_excluded


def _outlier_then_slow(ratio: float = 0.97, n: int = 8) -> np.ndarray:
    tau = np.r_[1.0, 0.05 * ratio ** np.arange(n)]
    return np.cumsum(tau)


def test_detect_accumulation_is_robust_to_one_outlier_gap():
    # one long gap, then gaps shrinking by 3% each: not an accumulation
    t = _outlier_then_slow()
    res = detect_accumulation(t, t_final=t[-1] + 0.01)
    assert not res.suspected, res.reason
    assert res.ratio == pytest.approx(0.97)
    assert "not geometric enough" in res.reason
    # a true geometric tail with one outlier gap inside is still flagged
    tau = 0.5 ** np.arange(1, 30)
    tau[-4] *= 0.6
    t2 = np.cumsum(tau)
    res2 = detect_accumulation(t2, t_final=t2[-1])
    assert res2.suspected and res2.ratio == pytest.approx(0.5)


def test_tail_accumulation_is_robust_to_one_outlier_gap():
    tau = np.r_[0.3, 0.3, 1.0, 0.05 * 0.97 ** np.arange(5)]
    t = np.cumsum(tau)
    res = tail_accumulation(t, t_final=t[-1], horizon=t[-1] + 1.0)
    assert not res.suspected, res.reason
    assert res.ratio == pytest.approx(0.97)


def test_accumulation_report_excluded_by_a_proven_lower_bound():
    k = np.arange(1, 21)
    times = 1.0 - 0.5**k
    nodes = np.zeros(k.size, int)
    assert accumulation_report(times, nodes, 1, t_final=1.0, horizon=2.0).suspected
    tau_min = float(np.min(np.diff(np.r_[0.0, times])))
    rep = accumulation_report(times, nodes, 1, t_final=1.0, horizon=2.0, lower_bound=0.5 * tau_min)
    assert not rep.suspected and rep.check().holds
    assert "excluded" in rep.reason and rep.per_node[0].reason.startswith("excluded")
    # a bound at the time resolution proves nothing
    assert accumulation_report(times, nodes, 1, t_final=1.0, horizon=2.0, lower_bound=1e-15).suspected


# --------------------------------------------------------------------------- 3. testing.py
def test_check_laplacian_rows_passes_on_real_arcs(chain_arcs):
    for arc in chain_arcs.values():
        rep = check_laplacian_rows(arc)
        assert rep["max_F_error"] <= 1e-12 and rep["min_weight"] > 0


@pytest.mark.parametrize(
    "garbage, match",
    [
        (lambda w: -3.0 * w, "negative weight"),
        (lambda w: np.random.default_rng(0).uniform(-100, 100, w.shape), "negative weight"),
        (lambda w: w * np.nan, "not finite"),
        (lambda w: np.where(np.arange(w.shape[-1]) == 0, 1.5 * w, w), "mirror"),
    ],
    ids=["negative", "random", "nan", "asymmetric"],
)
def test_check_laplacian_rows_fails_on_invalid_weights(chain_arcs, garbage, match):
    arc = chain_arcs["exact"]
    # edge 0 is 0 -> 1 from the leader 0: Remark 3 makes it equal to a_10
    assert arc.network.src[0] == 0 and arc.network.is_leader[0]
    bad = _Proxy(arc, weights=lambda t: garbage(np.asarray(arc.weights(t))))
    with pytest.raises(AssertionError, match=match):
        check_laplacian_rows(bad)


def test_check_laplacian_rows_checks_the_library_F(chain_arcs, monkeypatch):
    """It compares hybrid_oc.closed_loop's F with D - A + K D built from the edge list."""
    import hybrid_oc.closed_loop as cl

    arc = chain_arcs["exact"]
    good = cl.closed_loop_dense
    monkeypatch.setattr(cl, "closed_loop_dense", lambda net, w: good(net, w) + np.diag(np.r_[1e-6, np.zeros(net.n - 1)]))
    with pytest.raises(AssertionError, match=r"F - \(D - A \+ K D\)"):
        check_laplacian_rows(arc)


def test_check_laplacian_rows_large_network_uses_sparse_F():
    from hybrid_oc.testing import random_network

    net = random_network(np.random.default_rng(3), 250, extra_edges=40, n_leaders=2)

    class Arc:
        network, t_final, law = net, 1.0, hoc.StaticCoupling(2.0)

        @staticmethod
        def weights(t):
            return np.full((np.size(t), net.m), 2.0)

    assert check_laplacian_rows(Arc(), n_points=5)["max_F_error"] <= 1e-12
    bad = Arc()
    bad.weights = lambda t: np.where(np.arange(net.m) == 7, -1.0, 2.0) * np.ones((np.size(t), 1))
    with pytest.raises(AssertionError, match="negative weight"):
        check_laplacian_rows(bad, n_points=5)


def test_nan_fails_guard_and_box_checks(chain_arcs):
    arc = chain_arcs["exact"]

    def x_nan(t):
        x = np.array(arc.x(t), dtype=float, copy=True)
        x[..., 2] = np.nan
        return x

    def w_nan(t):
        w = np.array(arc.weights(t), dtype=float, copy=True)
        w[..., 1] = np.nan
        return w

    with pytest.raises(AssertionError, match="not finite"):
        check_guard_invariant(_Proxy(arc, x=x_nan))
    with pytest.raises(AssertionError, match="not finite"):
        check_weight_box(_Proxy(arc, weights=w_nan))


@pytest.mark.parametrize("engine", ["exact", "continuous", "sampled"])
def test_weight_box_check_catches_a_weight_outside_the_box(chain_arcs, engine):
    arc = chain_arcs[engine]
    lo, hi = arc.law.weight_box()
    check_weight_box(arc)
    for value, side in ((hi * 1.1, "above"), (lo * 0.9, "below")):

        def w_out(t, value=value):
            w = np.array(arc.weights(t), dtype=float, copy=True)
            w[w.shape[0] // 2, 2] = value  # one sample of one edge
            return w

        with pytest.raises(AssertionError, match="leave the box"):
            check_weight_box(_Proxy(arc, weights=w_out))
        # within the tolerance it passes
        edge = hi + 0.5e-9 if side == "above" else lo - 0.5e-9
        check_weight_box(_Proxy(arc, weights=lambda t, edge=edge: np.where(
            np.arange(arc.network.m) == 2, edge, np.asarray(arc.weights(t), float))))  # fmt: skip


@pytest.mark.parametrize("engine", ["exact", "continuous", "sampled"])
def test_guard_check_catches_a_state_beyond_its_threshold(chain_arcs, engine):
    arc = chain_arcs[engine]
    rep = check_guard_invariant(arc)
    extra = rep["bound"] - rep["max_gap"]  # the room left; 3 x that moves one node past the bound
    assert extra > 0

    def x_out(t):
        x = np.array(arc.x(t), dtype=float, copy=True)
        x[x.shape[0] // 3, 1] += 3 * extra + arc.delta
        return x

    with pytest.raises(AssertionError, match="node 1"):
        check_guard_invariant(_Proxy(arc, x=x_out))


def _swapped(arc, a: int, b: int):
    cols = {c: np.array(getattr(arc.events, c), copy=True) for c in ("time", "node", "jump", "slope", "x")}
    for v in cols.values():
        v[[a, b]] = v[[b, a]]
    return dataclasses.replace(arc, events=EventTable(**cols))


def test_event_order_check_catches_a_disordered_table_and_a_double_fire(chain_arcs):
    arc = chain_arcs["exact"]
    check_event_times_increase(arc)
    with pytest.raises(AssertionError, match="not time-ordered at row 10"):
        check_event_times_increase(_swapped(arc, 10, 11))
    ev = arc.events
    k = int(np.flatnonzero(ev.node[1:] != ev.node[:-1])[5]) + 1  # an event of another node than the one before
    j = int(np.flatnonzero(ev.node[: k] == ev.node[k])[-1])  # the same node's previous event
    twice = _tampered(arc, "time", k, float(ev.time[j] - ev.time[k]))  # node fires again at t_j
    ordered = dataclasses.replace(twice, events=EventTable(**{
        c: np.array(getattr(twice.events, c))[np.argsort(twice.events.time, kind="stable")]
        for c in ("time", "node", "jump", "slope", "x")}))  # fmt: skip
    with pytest.raises(AssertionError, match=f"node {int(ev.node[k])} fires twice"):
        check_event_times_increase(ordered)
    with pytest.raises(AssertionError, match="outside"):
        check_event_times_increase(_tampered(arc, "time", len(ev) - 1, 2 * arc.t_final))


@pytest.mark.parametrize("engine", ["exact", "continuous", "sampled"])
def test_check_invariants_passes_on_correct_arcs(chain_arcs, engine):
    rep = check_invariants(chain_arcs[engine])
    assert {"guard", "weights", "events", "laplacian", "trigger"} <= set(rep)
    assert rep["trigger"]["skipped"] is None


@pytest.mark.parametrize("row", [10, 20, 30])
def test_check_invariants_catches_an_event_moved_earlier(chain_arcs, row):
    arc = chain_arcs["exact"]
    with pytest.raises(AssertionError, match="too early"):
        check_invariants(_tampered(arc, "time", row, -1e-3))


@pytest.mark.parametrize("row", [10, 20, 30])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_check_invariants_catches_a_shifted_broadcast(chain_arcs, row, sign):
    arc = chain_arcs["exact"]
    with pytest.raises(AssertionError):
        check_invariants(_tampered(arc, "x", row, sign * 0.5 * arc.delta))


# --------------------------------------------------------------------------- 4. trigger invariant
@pytest.mark.parametrize("engine", ["continuous", "sampled"])
def test_trigger_invariant_relative_rule_on_correct_arcs(engine):
    rule = RelativeThreshold(0.2, floor=0.01)
    arc = hoc.simulate(_chain_scenario(rule), engine=engine)
    rep = check_trigger_invariant(arc, rule)
    assert rep["max_guard"] <= 1e-9 and rep["skipped"] is None
    if engine == "sampled":
        # the raw guard overshoots (a threshold lowered at a sample fires one sample
        # late); the allowance covers exactly that
        assert rep["max_guard_raw"] > arc.options["Ts"] * 3.0
        assert rep["allowance"] > 0
    # the default rule is the arc's own
    assert check_trigger_invariant(arc)["max_guard"] == rep["max_guard"]
    check_invariants(arc)


def test_trigger_invariant_sampled_still_catches_tampering():
    rule = RelativeThreshold(0.2, floor=0.01)
    arc = hoc.simulate(_chain_scenario(rule), engine="sampled")
    Ts = arc.options["Ts"]
    hits = 0
    for row in (10, 20, 30):
        try:
            check_trigger_invariant(_tampered(arc, "time", row, -5 * Ts), rule)
        except AssertionError:
            hits += 1
        with pytest.raises(AssertionError):
            check_trigger_invariant(_tampered(arc, "x", row, 0.05), rule)
    assert hits == 3


@pytest.mark.parametrize("engine", ["continuous", "sampled"])
def test_trigger_invariant_dynamic_rule_without_eta_skips_with_reason(engine):
    rule = DynamicTrigger(ConstantThreshold(0.05), theta=1.0, beta=1.0, delta_eta=0.5, eta0=1e-3)
    arc = hoc.simulate(_chain_scenario(rule), engine=engine)
    rep = check_trigger_invariant(arc, rule)
    assert rep["skipped"] and "eta" in rep["skipped"] and "dynamic" in rep["skipped"]
    # the event checks ran, from the events' internal column
    assert np.isfinite(rep["min_guard_at_events"]) and rep["min_eta"] >= 0
    inv = check_invariants(arc)
    assert inv["trigger"]["skipped"] == rep["skipped"]
    # without the internal column nothing can be checked: skipped, no crash
    ev = arc.events
    bare = dataclasses.replace(arc, events=EventTable(ev.time, ev.node, ev.jump, ev.slope, ev.x))
    rep2 = check_trigger_invariant(bare, rule)
    assert rep2["skipped"] and "not checked" in rep2["skipped"]


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(triggers())
def test_default_triggers_strategy_does_not_crash_the_checks(rule):
    arc = hoc.simulate(_chain_scenario(rule, horizon=0.5), engine="continuous")
    rep = check_trigger_invariant(arc, rule)
    assert (rep["skipped"] is None) == (rule.n_internal == 0)
    check_invariants(arc)


# --------------------------------------------------------------------------- 5. verify
def test_verify_fails_on_a_truncated_arc(tmp_path, capsys):
    from hybrid_oc.cli import main

    arc = hoc.simulate("ex1-setc-a1", engine="exact", horizon=5.0, max_events=10)
    assert arc.termination.value == "event_budget_exhausted" and arc.t_final < 1.0
    rep = verify_arc(arc, box_random=50)
    c = rep.check("run.complete")
    assert c.holds is False and "event_budget_exhausted" in c.detail
    assert f"{arc.t_final:.10g}" in c.detail
    assert rep.meta["termination"] == "event_budget_exhausted" and rep.meta["horizon"] == 5.0
    path = arc.save(tmp_path / "arc.npz")
    assert main(["verify", str(path), "--out", str(tmp_path / "v")]) == 3
    assert "run.complete" in capsys.readouterr().err
    doc = json.loads((tmp_path / "v" / "verify.json").read_text())
    assert doc["meta"]["termination"] == "event_budget_exhausted"
    assert doc["summary"]["complete"] is False
    assert any(ch["name"] == "run.complete" and ch["holds"] is False for ch in doc["checks"])


def test_verify_run_complete_holds_on_a_full_arc():
    arc = hoc.simulate("ex1-setc-a1", engine="exact", horizon=1.0)
    rep = verify_arc(arc, box_random=50)
    assert rep.check("run.complete").holds and rep.meta["termination"] == "t_reached_end"


# --------------------------------------------------------------------------- 6. docs
def test_numerics_doc_names_real_closed_loop_functions():
    import hybrid_oc.closed_loop as cl

    text = (ROOT / "docs" / "numerics.md").read_text()
    assert "closed_loop_matrix" not in text
    line = next(ln for ln in text.splitlines() if "re-exported by" in ln and "hybrid_oc.closed_loop" in ln)
    idx = text.splitlines().index(line)
    cited = re.findall(r"`(closed_loop_\w+)", "\n".join(text.splitlines()[idx : idx + 2]))
    assert cited and all(hasattr(cl, name) for name in cited)
