"""Runaway runs stop promptly with a cause and a result file, under every engine."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

import hybrid_oc as hoc
from hybrid_oc.cli import main


@pytest.mark.parametrize("engine", ["continuous", "sampled", "exact"])
def test_tiny_delta_ends_with_a_cause_and_result_json(engine, tmp_path):
    """`hybrid-oc run example1 --delta 1e-9` would need ~1e11 events: it must stop early."""
    hoc.simulate("ex1-setc-a1", engine=engine, horizon=0.5)  # compile the kernels first (cold numba cache)
    t0 = time.perf_counter()
    rc = main(["run", "example1", "--delta", "1e-9", "--engine", engine, "--no-plot", "--quiet",
               "--out", str(tmp_path)])  # fmt: skip
    wall = time.perf_counter() - t0
    doc = json.loads((tmp_path / "result.json").read_text())
    assert wall < 60
    if engine == "sampled":  # at most one event per node and sample: the run is bounded
        assert rc == 0 and doc["termination"]["cause"] == "t_reached_end"
    else:
        assert rc == 3 and doc["termination"]["cause"] == "event_budget_exhausted"
        assert "project" in doc["termination"]["message"]



@pytest.mark.parametrize("engine", ["continuous", "sampled"])
def test_max_wall_stops_a_long_run(engine):
    t0 = time.perf_counter()
    arc = hoc.simulate("ex1-setc-a1", engine=engine, horizon=2e4, max_wall=0.5, max_events=10**8)
    assert arc.termination is hoc.TerminationCause.WALL_TIME_EXCEEDED
    assert time.perf_counter() - t0 < 30
    assert 0 < arc.t_final < arc.horizon


def test_max_events_stops_with_its_cause():
    arc = hoc.simulate("ex1-petc-0.3-18", engine="continuous", max_events=50)
    assert arc.termination is hoc.TerminationCause.EVENT_BUDGET_EXHAUSTED and len(arc.events) >= 50


def test_projection_stops_only_beyond_its_margin():
    """A projection up to PROJECTION_MARGIN times the budget runs on (to the budget
    itself), beyond it stops, at the mean rate and at the rate of the second half of the
    elapsed time; it is trusted from 1000 events and 10 per node on."""
    from hybrid_oc.engines._budget import PROJECTION_MARGIN, budget_exceeded, projected_events

    kw = {"max_events": 10_000, "zeno_jumps": 200, "zeno_window": 1e-9, "horizon": 100.0}
    # 2,000 events by t = 2 s project 100,000 by the horizon: 10 x the budget, not more
    assert projected_events(2.0, 2000, 100.0) == PROJECTION_MARGIN * kw["max_events"]
    assert budget_exceeded(2.0, 2000, [], **kw) is None
    cause, message = budget_exceeded(1.9, 2000, [], **kw)
    assert cause is hoc.TerminationCause.EVENT_BUDGET_EXHAUSTED and "project" in message
    assert budget_exceeded(0.001, 999, [], **kw) is None  # too few events to project
    assert budget_exceeded(0.001, 1999, [], nodes=200, **kw) is None  # under 10 per node
    assert budget_exceeded(0.001, 2000, [], nodes=200, **kw)[0] is hoc.TerminationCause.EVENT_BUDGET_EXHAUSTED
    assert budget_exceeded(50.0, 10_000, [], **kw)[0] is hoc.TerminationCause.EVENT_BUDGET_EXHAUSTED
    # the same mean rate, but every event in the first half: the recent rate is 0
    early = [0.5 * k / 1999 for k in range(2000)]
    assert budget_exceeded(1.0, 2000, [], event_times=early, **kw) is None
    steady = [1.0 * k / 1999 for k in range(2000)]  # a steady rate: stopped
    for times in (steady, np.array(steady)):
        stop = budget_exceeded(1.0, 2000, [], event_times=times, **kw)
        assert stop[0] is hoc.TerminationCause.EVENT_BUDGET_EXHAUSTED
    # events, not jumps: one jump of 1,900 events early, then 100 jumps of one event each
    wave = [0.1] * 1900 + [0.5 + 0.005 * k for k in range(100)]
    assert budget_exceeded(1.0, 2000, [], event_times=wave, **kw) is None


@pytest.mark.parametrize("compiled", [True, pytest.param(False, marks=pytest.mark.slow)])
def test_large_network_transient_is_not_projected_to_a_stop(compiled):
    """A Watts-Strogatz network of 2,000 nodes fires a wave of events in its first
    milliseconds, 40-80 times the run's mean rate: projected from there, even with the
    margin, a budget five times the run's count would stop it. It must run to the
    horizon, on both loops (the projection waits for 10 events per node)."""
    import networkx as nx

    from hybrid_oc.automaton import HybridAutomaton
    from hybrid_oc.command import FilteredSquareWave
    from hybrid_oc.coupling import OrchestratedCoupling
    from hybrid_oc.engines.exact import ExactOptions, simulate_exact
    from hybrid_oc.network import Network

    n, T = 2000, 4.0
    g = nx.connected_watts_strogatz_graph(n, 4, 0.1, seed=0)
    law = OrchestratedCoupling(a_min=0.3, a_max=18.0, eps=0.08)
    aut = HybridAutomaton(Network(n, list(g.edges()), leaders=(0,)), FilteredSquareWave(), law, 0.05)
    x0 = np.random.default_rng(0).uniform(-1.0, 1.0, n)
    opts = {"history": False, "compiled": compiled}
    full = simulate_exact(aut, x0, T, options=ExactOptions(max_events=10**8, **opts))
    budget = 5 * len(full.events)
    t = full.events.time
    assert 4096 * T / t[4095] > 10 * budget  # the wave: its mean rate projects 10 budgets
    arc = simulate_exact(aut, x0, T, options=ExactOptions(max_events=budget, **opts))
    assert arc.termination is hoc.TerminationCause.T_REACHED_END, arc.message
    assert len(arc.events) == len(full.events)


@pytest.mark.parametrize("compiled", [True, False])
def test_synchronous_wave_is_not_projected_to_a_stop(compiled):
    """A start-up wave of a few large simultaneous jumps (a ring of 1,000 nodes with
    alternating x0: the first jump has 999 nodes): the recent rate counts events, so a
    budget above the run's 12,417 events lets it reach the horizon."""
    import networkx as nx

    from hybrid_oc.automaton import HybridAutomaton
    from hybrid_oc.command import FilteredSquareWave
    from hybrid_oc.coupling import OrchestratedCoupling
    from hybrid_oc.engines.exact import ExactOptions, simulate_exact
    from hybrid_oc.network import Network

    n = 1000
    g = nx.circulant_graph(n, [1, 2])
    law = OrchestratedCoupling(a_min=0.3, a_max=18.0, eps=0.08)
    aut = HybridAutomaton(Network(n, list(g.edges()), leaders=(0,)), FilteredSquareWave(), law, 0.05)
    x0 = np.where(np.arange(n) % 2 == 0, 0.5, -0.5)
    arc = simulate_exact(aut, x0, 20.0, options=ExactOptions(max_events=15_000, history=False, compiled=compiled))
    assert arc.termination is hoc.TerminationCause.T_REACHED_END, arc.message
    assert len(arc.events) == 12_417
    assert np.sum(arc.events.jump == arc.events.jump[0]) > 900  # the first jump is the wave


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
def test_rare_broadcasts_still_reach_the_progress_callback(compiled):
    """Hours of command switches between two broadcasts: both exact loops still call the
    progress callback every STEPS_PER_BATCH steps, so a wall-time limit or a signal can
    stop them (they used to wait for the next 256th jump)."""
    from hybrid_oc.closedform.kernels_status import STEPS_PER_BATCH
    from hybrid_oc.engines._budget import StopRun
    from hybrid_oc.result import TerminationCause

    calls = []
    arc = hoc.simulate("ex1-setc-a1", engine="exact", delta=1e4, horizon=1e5, compiled=compiled,
                       progress=lambda t, n: calls.append((t, n)))  # fmt: skip
    steps = arc.stats["switches"] + len(arc.jump_times)
    assert len(arc.events) < 256 and steps > 2 * STEPS_PER_BATCH
    assert len(calls) >= steps // STEPS_PER_BATCH
    assert calls[0][0] < 0.5 * arc.t_final  # well before the end

    def stop(t, n):
        raise StopRun(TerminationCause.INTERRUPTED, f"stopped at t = {t}")

    cut = hoc.simulate("ex1-setc-a1", engine="exact", delta=1e4, horizon=1e5, compiled=compiled, progress=stop)
    assert cut.termination is TerminationCause.INTERRUPTED and cut.t_final < 0.5 * 1e5
    np.testing.assert_array_equal(cut.events.time, arc.events.time[: len(cut.events)])


def test_max_wall_stops_an_exact_run_of_rare_broadcasts(tmp_path):
    hoc.simulate("ex1-setc-a1", engine="exact", horizon=0.5)  # the kernels loaded
    t0 = time.perf_counter()
    rc = main(["run", "ex1-setc-a1", "--delta", "1000", "--engine", "exact", "--horizon", "1e7", "--Ts", "1", "--max-wall", "0.5",
               "--no-plot", "--quiet", "--out", str(tmp_path)])  # fmt: skip
    wall = time.perf_counter() - t0
    doc = json.loads((tmp_path / "result.json").read_text())
    assert rc == 3 and doc["termination"]["cause"] == "wall_time_exceeded"
    assert doc["t_final"] < 1e7 and wall < 30  # the whole run of 10^6 switches took 90 s before
