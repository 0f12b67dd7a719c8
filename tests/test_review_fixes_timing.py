"""Event timing as a precise-timing study needs it: no event at or after the horizon, a
certification that says when its reference fell short, and horizons the engines refuse
with a message instead of a hang or a raw MemoryError."""

from __future__ import annotations

import mpmath
import pytest

import hybrid_oc as hoc
from hybrid_oc.command import FilteredSquareWave
from hybrid_oc.engines.precise import simulate_precise
from hybrid_oc.errors import ConfigError
from hybrid_oc.limits import MAX_PRECISE_SWITCHES, MAX_SWITCHES
from hybrid_oc.precise import certify
from hybrid_oc.precise.options import PreciseOptions


def _two_nodes() -> hoc.HybridAutomaton:
    # u_0 = -2 until the first event: node 0 crosses |x - xs| = 0.1 at exactly t = 0.05 s
    net = hoc.Network(2, [(0, 1)], leaders=[0])
    return hoc.HybridAutomaton(net, hoc.Constant(0.0), hoc.StaticCoupling(1.0), delta=0.1)


@pytest.mark.parametrize("T", [0.05, 0.05 - 1e-15, 0.05 - 1e-12])
def test_a_crossing_at_or_after_the_horizon_is_no_event(T):
    aut = _two_nodes()
    for arc in (hoc.simulate_continuous(aut, [1.0, 0.0], T), hoc.simulate_exact(aut, [1.0, 0.0], T)):
        assert len(arc.events) == 0, (arc.engine, arc.events.time)
        assert arc.t_final == T and arc.counts().tolist() == [0, 0]
    later = hoc.simulate_continuous(aut, [1.0, 0.0], 0.06)
    assert later.events.time[0] == pytest.approx(0.05, abs=1e-12)


def test_certification_by_a_short_reference_is_not_complete():
    arc = hoc.simulate("ex1-setc-a1", engine="exact", horizon=3.0)
    full = certify(arc, digits=30)
    assert full.complete and full.covers_run and full.certified_events == len(arc.events)
    short = certify(arc, options=PreciseOptions(digits=30, max_events=10))
    assert short.first_difference is None  # every event of the window agrees ...
    assert not short.covers_run and not short.complete  # ... but the window is not the run
    assert short.t_compared < short.t_double == arc.t_final
    d = short.to_dict()
    assert d["complete"] is False and d["t_compared"] < d["t_double"]
    sc = hoc.get_scenario("ex1-setc-a1")
    ref = simulate_precise(sc.automaton(), sc.x0, 1.0, options=PreciseOptions(digits=30), build_arc=False)
    assert not certify(arc, precise=ref).complete


def test_too_many_switches_are_refused_by_every_engine():
    aut = hoc.get_scenario("ex1-setc-a1").automaton()  # period 20 s: 10 s half periods
    x0 = hoc.get_scenario("ex1-setc-a1").x0
    too_long = 10.0 * (MAX_SWITCHES + 10)
    for fn in (hoc.simulate_continuous, hoc.simulate_exact):
        with pytest.raises(ConfigError, match="switches"):
            fn(aut, x0, too_long)
    with pytest.raises(ConfigError, match="switches"):
        simulate_precise(aut, x0, 10.0 * (MAX_PRECISE_SWITCHES + 10), build_arc=False)
    with pytest.raises(ConfigError, match="horizon"):
        simulate_precise(aut, x0, 1e13, build_arc=False)


def test_expansion_with_kept_starts_equals_the_recursion_from_zero():
    cmd = FilteredSquareWave(period=3.0, tau=0.4, amplitude=1.5)
    with mpmath.workdps(40):
        num, exp = mpmath.mpf, mpmath.exp
        starts: list = []
        for t in [num(x) / 7 for x in (0, 1, 5, 22, 23, 60, 61, 200)]:
            a = cmd.expansion(t, num=num, exp=exp)
            b = cmd.expansion(t, num=num, exp=exp, starts=starts)
            assert a[1] == b[1] and a[0] == b[0]
    assert cmd.expansion(5.0) == cmd.expansion(5.0, starts=[])


def test_a_crossing_whose_existence_is_below_the_state_error_is_grazing():
    # SETC a=1 on a path 0-1, the paper's square wave, delta 0.1: x0 tuned so that
    # |x_0 - xs_0| touches delta tangentially near t = 10.084 s (e'' = -0.32). One ulp
    # of x0 decides whether it crosses (0 or 3 events; an mpmath reference agrees).
    from hybrid_oc.conditioning import assess

    net = hoc.Network(2, [(0, 1)], leaders=[0])
    aut = hoc.HybridAutomaton(net, hoc.FilteredSquareWave(), hoc.StaticCoupling(1.0), delta=0.1)
    arc = hoc.simulate_exact(aut, [0.9950617282344576, 1.0000617282344577], 10.6)
    assert len(arc.events) == 3 and abs(arc.events.slope[0]) < 1e-7
    cond = assess(arc)
    assert not cond.well_posed and cond.first_ill_posed_event == 0
    assert cond.grazing >= 1 and cond.grazing_list[0]["event"] == 0
    # a well-separated crossing with the same curvature stays well posed
    steep = hoc.simulate_exact(aut, [0.9, 1.0000617282344577], 10.6)
    assert len(steep.events) and assess(steep).grazing == 0


def test_a_graze_that_produced_no_event_is_flagged():
    from hybrid_oc.conditioning import assess

    net = hoc.Network(2, [(0, 1)], leaders=[0])
    aut = hoc.HybridAutomaton(net, hoc.FilteredSquareWave(), hoc.StaticCoupling(1.0), delta=0.1)
    arc = hoc.simulate_exact(aut, [0.9950617282344577, 1.0000617282344577], 10.6)  # one ulp above
    assert len(arc.events) == 0
    cond = assess(arc)
    assert not cond.well_posed and cond.first_ill_posed_reason == "grazing"
    (g,) = cond.grazing_list
    assert g["event"] is None and g["node"] == 0 and abs(g["time"] - 10.0842759644) < 1e-3
    assert 0 <= g["gap"] < 1e-13
    # without the scans (near_misses=False) the same arc reads as well posed
    assert assess(arc, near_misses=False).well_posed
