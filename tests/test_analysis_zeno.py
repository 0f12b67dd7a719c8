"""Zeno evidence (Theorem 2): inter-event bound, accumulation detection, conditioning.

References: the proof's bound t_(d+1) - t_d >= delta / xi_i (eqs. zeno_first_bound to
upper_bound_three), checked on synthetic tables and on random SETC and PETC arcs of
the continuous engine; a geometric sequence t_k = 1 - 2^-k as the Zeno example.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

import hybrid_oc as hoc
from analysis.zeno import apriori_xi, detect_accumulation, inter_event_times, zeno_report
from hybrid_oc.network import Network
from hybrid_oc.testing import petc_laws, scenarios, setc_laws


def test_inter_event_times_first_from_zero():
    d = inter_event_times([0.5, 1.0, 2.0, 2.5], [0, 1, 0, 0], 3)
    assert [x.tolist() for x in d] == [[0.5, 1.5, 0.5], [1.0], []]


def test_accumulation_flagged():
    """Synthetic Zeno table: node 1 fires at 1 - 2^-k, the arc stalls at t = 1."""
    k = np.arange(1, 40)
    t1 = 1.0 - 0.5**k
    t0 = np.linspace(0.1, 0.9, 5)
    times = np.r_[t0, t1]
    nodes = np.r_[np.zeros(5, int), np.ones(k.size, int)]
    order = np.argsort(times)
    rep = zeno_report(times[order], nodes[order], 2, 0.05, 1.0, np.array([1.0, 1.0]))
    assert rep.zeno_suspected and rep.verdict == "Zeno suspected"
    acc = rep.accumulation[1]
    assert acc.suspected and acc.projected_limit == pytest.approx(1.0, abs=1e-9)
    assert acc.ratio == pytest.approx(0.5)
    assert not rep.accumulation[0].suspected
    c = {x.name: x for x in rep.checks()}
    assert c["zeno.accumulation"].holds is False
    assert "node 1" in c["zeno.accumulation"].detail
    # The bound delta / xi = 0.05 is violated by the shrinking times too.
    assert rep.violations[1] > 0 and c["zeno.bound_measured"].holds is False
    assert "SIMULATOR BUG OR BROKEN THEOREM" in c["zeno.bound_measured"].detail


def test_zero_length_interval_flagged():
    res = detect_accumulation([0.5, 0.5 + 1e-15, 0.9], t_final=1.0)
    assert res.suspected and "resolution" in res.reason


def test_transient_acceleration_not_flagged():
    """Shrinking inter-event times after a command switch that then grow again."""
    tau = np.r_[np.geomspace(0.5, 0.02, 12), np.geomspace(0.02, 2.0, 12)]
    t = np.cumsum(tau)
    res = detect_accumulation(t, t_final=t[-1] + 5.0)
    assert not res.suspected and res.run_length >= 12
    assert "not accumulating" in res.reason
    # Ends shrinking but the arc continues well beyond the projected limit: not Zeno.
    t2 = np.cumsum(np.geomspace(0.5, 0.02, 12))
    assert not detect_accumulation(t2, t_final=t2[-1] + 10.0).suspected


def test_bound_violation_reported_and_refinement():
    """A table with a 0.01 s interval and xi = 1 (bound 0.05): violation, unless the
    refined local sup of |u| shows the measured xi was too small."""
    times, nodes = np.array([0.2, 0.21, 0.5]), np.array([0, 0, 0])
    rep = zeno_report(times, nodes, 1, 0.05, 1.0, [1.0])
    assert rep.violations[0] == 1 and rep.checks()[0].holds is False
    rep2 = zeno_report(times, nodes, 1, 0.05, 1.0, [1.0], refine=lambda i, a, b: 6.0)
    assert rep2.violations[0] == 0 and rep2.refined_intervals == 1
    assert rep2.xi_measured[0] == 6.0


def test_rate_and_slopes():
    times = np.linspace(0.05, 9.95, 100)
    nodes = np.arange(100) % 2
    slopes = np.where(nodes == 0, 0.5, -1e-6)
    rep = zeno_report(times, nodes, 2, 0.01, 10.0, [1.0, 1.0], slopes=slopes, rate_bin=1.0)
    assert rep.rate_counts.sum() == 100 and rep.rate_counts.size == 10
    assert rep.min_slope.tolist() == [0.5, 1e-6]
    assert rep.worst_events[0]["node"] == 1
    assert rep.worst_events[0]["dt_per_1e-12"] == pytest.approx(1e-6)
    assert "verdict" in rep.format_table()


def test_apriori_xi_formula():
    net = Network(3, [(0, 1), (1, 2)], leaders=[0])
    v, B, hi, d = np.array([0.5, 0.8, 1.0]), 2.0, 3.0, 0.1
    xi = apriori_xi(net, hi, d, v, B)
    # node 0 (leader, neighbour 1): hi [(1+1) 1 (0.5 B + d) + (0.8 B + d)]
    assert xi[0] == pytest.approx(hi * (2 * (0.5 * B + d) + (0.8 * B + d)))
    # node 1 (follower, neighbours 0, 2): hi [2 (0.8 B + d) + (0.5 B + d) + (1.0 B + d)]
    assert xi[1] == pytest.approx(hi * (2 * (0.8 * B + d) + (0.5 * B + d) + (1.0 * B + d)))


# --------------------------------------------------------------------------- real arcs
def _measured_xi(arc) -> np.ndarray:
    t = np.union1d(np.linspace(0, arc.t_final, 4001), arc.jump_times)
    left = arc.jump_times - 1e-9
    t = np.union1d(t, left[left > 0])
    return np.abs(arc.u(t)).max(axis=0)


def _check_arc(arc):
    xi = _measured_xi(arc)

    def refine(i, a, b):
        g = np.linspace(a, max(a, b - 1e-12), 1025)
        return float(np.max(np.abs(arc.u(g)[:, i])))

    ev = arc.events
    rep = zeno_report(
        ev.time,
        ev.node,
        arc.network.n,
        arc.delta,
        arc.t_final,
        xi,
        slopes=ev.slope,
        event_x=ev.x,
        x0=arc.x0,
        refine=refine,
    )
    assert int(rep.violations.sum()) == 0, rep.format_table()
    assert not rep.zeno_suspected, rep.format_table()
    if len(ev.time) > 0:
        assert rep.guard_error < 1e-6 * arc.delta
    return rep


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios(2, 5, horizon=1.5, laws=setc_laws()))
def test_interevent_bound_random_setc_arcs(sc):
    _check_arc(hoc.simulate(sc))


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios(2, 5, horizon=1.5, laws=petc_laws()))
def test_interevent_bound_random_petc_arcs(sc):
    _check_arc(hoc.simulate(sc))


def test_interevent_bound_example1_petc():
    arc = hoc.simulate("ex1-petc-0.2-3", horizon=4.0)
    rep = _check_arc(arc)
    assert np.all(rep.min_tau[rep.counts > 0] >= rep.bound_measured[rep.counts > 0])
