"""The sampled engine's compiled kernel against its Python loop and the stored tables.

Bit-identity, not closeness: event tables, trajectories and integrals are compared with
``==``. The compiled jump map is run against :func:`hybrid_oc.discrete.apply_broadcasts_in_place`
on random graphs and broadcast sequences, and the vectorised command values the kernel
uses against the scalar calls of the Python loop.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hybrid_oc as hoc
from hybrid_oc.automaton import HybridAutomaton
from hybrid_oc.command import CallableCommand, Constant, FilteredSquareWave, Sinusoid, SmoothStep
from hybrid_oc.coupling import OrchestratedCoupling, StaticCoupling
from hybrid_oc.discrete import apply_broadcasts_in_place, initial_discrete_state
from hybrid_oc.discrete_kernels import apply_broadcasts_compiled
from hybrid_oc.engines.sampled import SampledOptions, compiled_support, simulate_sampled
from hybrid_oc.errors import ConfigError
from hybrid_oc.testing import couplings, networks, random_network

CONFIGS = [*hoc.TABLE1, *hoc.TABLE2]
FIELDS = ("time", "node", "jump", "slope", "x")
DISC = ("xs", "phi", "excluded", "recording", "active", "low")


def _stored():
    return np.load(Path(__file__).parent / "data" / "regression_events.npz")


def assert_same_arc(a, b) -> None:
    """Event table, trajectory, integrals, termination: equal bit for bit."""
    assert len(a.events) == len(b.events)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a.events, f), getattr(b.events, f), err_msg=f)
    assert a.termination == b.termination and a.message == b.message and a.t_final == b.t_final
    np.testing.assert_array_equal(a.trajectory.t, b.trajectory.t)
    np.testing.assert_array_equal(a.trajectory.y, b.trajectory.y)
    np.testing.assert_array_equal(a.integrals["sq_err"], b.integrals["sq_err"])
    assert a.integrals["effort"] == b.integrals["effort"] or (
        np.isnan(a.integrals["effort"]) and np.isnan(b.integrals["effort"])
    )


def _both(aut, x0, T, **opts):
    fast = simulate_sampled(aut, x0, T, options=SampledOptions(compiled=True, **opts))
    ref = simulate_sampled(aut, x0, T, options=SampledOptions(compiled=False, **opts))
    assert fast.stats["compiled"] and not ref.stats["compiled"]
    return fast, ref


# --------------------------------------------------------------------------- stored tables
@pytest.mark.parametrize("name", CONFIGS)
def test_event_tables_bit_identical_to_stored(name):
    """The default (compiled) run reproduces tests/data/regression_events.npz with ==."""
    stored = _stored()
    arc = hoc.simulate(name, engine="sampled")
    assert arc.stats["compiled"]
    key = f"{name}|sampled"
    for f in ("time", "node", "jump", "x"):
        np.testing.assert_array_equal(getattr(arc.events, f), stored[f"{key}|{f}"], err_msg=f)


@pytest.mark.slow
@pytest.mark.parametrize("name", CONFIGS)
def test_paper_configs_compiled_equals_python(name):
    """40 s runs: both loops, every field and the metrics integrals, bit for bit."""
    fast = hoc.simulate(name, engine="sampled", compiled=True)
    ref = hoc.simulate(name, engine="sampled", compiled=False)
    assert_same_arc(fast, ref)
    assert fast.metrics().to_dict() == ref.metrics().to_dict()


def test_paper_config_short_horizon_compiled_equals_python():
    fast = hoc.simulate("ex2-petc-0.3-18", engine="sampled", horizon=2.0, compiled=True)
    ref = hoc.simulate("ex2-petc-0.3-18", engine="sampled", horizon=2.0, compiled=False)
    assert_same_arc(fast, ref)
    assert fast.metrics().to_dict() == ref.metrics().to_dict()


# --------------------------------------------------------------------------- random runs
def _commands():
    return st.one_of(
        st.builds(
            FilteredSquareWave,
            period=st.floats(0.3, 3.0),
            tau=st.floats(0.02, 0.3),
            amplitude=st.floats(0.2, 2.0),
        ),
        st.builds(
            Sinusoid,
            amplitude=st.floats(0.1, 2.0),
            period=st.floats(0.2, 5.0),
            phase=st.floats(-3.0, 3.0),
            offset=st.floats(-1.0, 1.0),
        ),
        st.builds(
            SmoothStep,
            start_level=st.floats(-1.0, 1.0),
            end_level=st.floats(-1.0, 1.0),
            t_start=st.floats(0.0, 0.5),
            duration=st.floats(0.05, 1.0),
        ),
        st.builds(Constant, level=st.floats(-1.0, 1.0)),
    )


@st.composite
def _runs(draw, max_n=7):
    net = draw(networks(2, max_n, max_leaders=3))
    law = draw(couplings())
    cmd = draw(_commands())
    delta = draw(st.floats(0.01, 0.1))
    lattice = draw(st.booleans())  # x0 on the delta lattice: threshold ties (docs/readings.md)
    if lattice:
        x0 = np.array(draw(st.lists(st.integers(-20, 20), min_size=net.n, max_size=net.n))) * delta
    else:
        x0 = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=net.n, max_size=net.n)))
    Ts = draw(st.sampled_from([1e-3, 5e-4, 2e-3, 2.0**-10]))
    return HybridAutomaton(net, cmd, law, delta), x0, Ts


@settings(max_examples=25)
@given(_runs())
def test_random_runs_compiled_equals_python(run):
    aut, x0, Ts = run
    fast, ref = _both(aut, x0, 0.5, Ts=Ts)
    assert_same_arc(fast, ref)


@settings(max_examples=10)
@given(_runs(max_n=5), st.integers(1, 40))
def test_event_budget_compiled_equals_python(run, budget):
    aut, x0, Ts = run
    fast, ref = _both(aut, x0, 0.5, Ts=Ts, max_events=budget)
    assert_same_arc(fast, ref)


def test_unstable_euler_compiled_equals_python():
    """Ts = 5 ms is beyond Euler's stability limit of the filters: STATE_NOT_FINITE in both."""
    sc = hoc.get_scenario("ex1-petc-0.2-3")
    fast, ref = _both(sc.automaton(), sc.x0, 2.0, Ts=5e-3)
    assert fast.termination == hoc.TerminationCause.STATE_NOT_FINITE
    assert_same_arc(fast, ref)


def test_large_network_compiled_equals_python():
    """n >= 16: BLAS ddot's blocked path for |u|^2, many rows per jump."""
    rng = np.random.default_rng(7)
    for n, law in ((40, OrchestratedCoupling(a_min=0.3, a_max=18.0, eps=0.08)), (33, StaticCoupling(2.0))):
        net = random_network(rng, n, extra_edges=n, n_leaders=2)
        aut = HybridAutomaton(net, FilteredSquareWave(period=2.0), law, 0.05)
        fast, ref = _both(aut, rng.uniform(-1, 1, n), 0.3)
        assert len(fast.events) > 50
        assert_same_arc(fast, ref)


def test_jumps_of_more_nodes_than_the_small_set_compiled_equals_python():
    """Jumps with more than SMALL_SET simultaneous broadcasters: the jump map's marked-set
    path, with stamps kept across the jumps of one kernel call."""
    from hybrid_oc.discrete_kernels import SMALL_SET

    rng = np.random.default_rng(11)
    n = 150
    net = random_network(rng, n, extra_edges=n, n_leaders=3)
    aut = HybridAutomaton(net, FilteredSquareWave(period=2.0), OrchestratedCoupling(a_min=0.3, a_max=18.0, eps=0.08), 0.05)
    fast, ref = _both(aut, rng.uniform(-2, 2, n), 0.2)
    _, per_jump = np.unique(fast.events.jump, return_counts=True)
    assert per_jump.max() > SMALL_SET and (per_jump > SMALL_SET).sum() >= 2
    assert_same_arc(fast, ref)


def test_event_buffer_growth():
    """More events than the kernel's first buffers (4096) hold: they grow mid-run (the
    table itself is checked against the stored one above)."""
    arc = hoc.simulate("ex2-setc-a7", engine="sampled")
    assert len(arc.events) > 4096 and arc.stats["compiled"]


def test_progress_calls_are_the_same():
    calls = {True: [], False: []}
    for compiled in (True, False):
        hoc.simulate("ex1-petc-0.3-18", engine="sampled", horizon=3.5, compiled=compiled,
                     progress=lambda t, e, c=compiled: calls[c].append((t, e)))  # fmt: skip
    assert calls[True] == calls[False] and len(calls[True]) == 4


# --------------------------------------------------------------------------- choice of loop
def test_user_callable_command_runs_the_python_loop():
    base = hoc.get_scenario("ex1-setc-a1")
    cmd = CallableCommand(np.sin, np.cos, value_bound=1.0, derivative_bound=1.0)
    aut = HybridAutomaton(base.network, cmd, base.coupling, base.delta)
    assert compiled_support(aut) is not None
    arc = simulate_sampled(aut, base.x0, 0.5)
    assert not arc.stats["compiled"] and len(arc.events) > 0
    with pytest.raises(ConfigError, match="compiled"):
        simulate_sampled(aut, base.x0, 0.5, options=SampledOptions(compiled=True))


def test_subclassed_law_runs_the_python_loop():
    class MyLaw(OrchestratedCoupling):
        pass

    base = hoc.get_scenario("ex1-petc-0.2-3")
    aut = HybridAutomaton(base.network, base.command, MyLaw(), base.delta)
    assert "law" in compiled_support(aut)
    assert not simulate_sampled(aut, base.x0, 0.2).stats["compiled"]


@pytest.mark.parametrize("bad", ["yes", 1, 0.0])
def test_compiled_option_is_validated(bad):
    with pytest.raises(ConfigError, match="compiled"):
        SampledOptions(compiled=bad)


# --------------------------------------------------------------------------- jump map
@st.composite
def _jump_sequences(draw):
    net = draw(networks(2, 9, max_leaders=3))
    law = draw(couplings())
    delta = draw(st.floats(0.01, 0.1))
    steps = draw(st.integers(1, 25))
    seed = draw(st.integers(0, 2**32 - 1))
    return net, law, delta, steps, seed


@settings(max_examples=60)
@given(_jump_sequences())
def test_compiled_jump_map_equals_discrete(case):
    """Random graphs, laws (exclusion on and off) and broadcast sequences, values on and
    off the delta lattice (ties at the thresholds)."""
    net, law, delta, steps, seed = case
    rng = np.random.default_rng(seed)
    x0 = rng.integers(-4, 5, net.n) * delta
    ref = initial_discrete_state(net, law, delta, x0).thaw()
    fast = initial_discrete_state(net, law, delta, x0).thaw()
    for _ in range(steps):
        k = int(rng.integers(1, net.n + 1))
        nodes = np.sort(rng.choice(net.n, size=k, replace=False))
        step = rng.integers(-2, 3, k) * delta if rng.random() < 0.6 else rng.normal(0, 2 * delta, k)
        values = ref.xs[nodes] + step
        apply_broadcasts_in_place(net, law, delta, ref, nodes, values)
        apply_broadcasts_compiled(net, law, delta, fast, nodes, values)
        for f in DISC:
            np.testing.assert_array_equal(getattr(fast, f), getattr(ref, f), err_msg=f)


# --------------------------------------------------------------------------- command values
def _grid_commands():
    """The paper's commands and the robustness study's (period, tau) grid (reports/reproduce.py)."""
    cmds = {repr(hoc.get_scenario(name).command): hoc.get_scenario(name).command for name in CONFIGS}
    for period in (10.0, 20.0, 40.0):
        for tau in (0.1, 0.25, 0.5):
            cmds.setdefault(repr(FilteredSquareWave(period, tau)), FilteredSquareWave(period, tau))
    return list(cmds.values())


@pytest.mark.parametrize("stride", [pytest.param(1, marks=pytest.mark.slow), 37])
def test_vectorised_command_values_equal_scalar_calls_on_the_study_grids(stride):
    """c(t_k) on the 40 s, 1 ms grid (every ``stride``-th sample in the default run)."""
    tk = (np.arange(40001) * 1e-3)[:-1]
    for cmd in _grid_commands():
        vec = cmd.value(tk)
        sca = np.array([cmd.value(float(t)) for t in tk[::stride]])
        assert np.array_equal(vec[::stride], sca), cmd


@settings(max_examples=30)
@given(_commands().filter(lambda c: not isinstance(c, SmoothStep)),
       st.lists(st.floats(0.0, 100.0), min_size=1, max_size=50))  # fmt: skip
def test_vectorised_command_values_equal_scalar_calls(cmd, times):
    """The kernel takes c(t_k) from the vectorised closed form only for these commands."""
    t = np.array(times)
    assert np.array_equal(cmd.value(t), np.array([cmd.value(float(v)) for v in t]))


# --------------------------------------------------------------------------- tie reading
def test_tie_reading_violate_compiled_equals_python_and_differs_on_ties():
    """An exact tie |xs_m - xs_j| = delta at t = 0 records under "violate", not under
    "hold" (the jump map's rows, as the initial state, read it); a tie on eps makes the
    nodes active under "violate" only, and the runs then differ from the first sample on.
    Both loops agree bit for bit under either reading."""
    net = hoc.Network(3, [(0, 1), (1, 2)], leaders=[0])
    law = OrchestratedCoupling(a_min=0.3, a_max=18.0, eps=0.08)
    aut = HybridAutomaton(net, FilteredSquareWave(period=2.0), law, 0.05)
    x0 = np.array([0.0, 0.05, 0.1])  # neighbour differences exactly delta
    _, hold = aut.initial_state(x0)
    _, viol = aut.initial_state(x0, rtol=-hoc.discrete.THRESHOLD_RTOL)
    assert not hold.recording.any() and viol.recording.all()
    x0 = np.array([0.0, 0.08, 0.16])  # neighbour differences exactly eps
    _, hold = aut.initial_state(x0)
    _, viol = aut.initial_state(x0, rtol=-hoc.discrete.THRESHOLD_RTOL)
    assert not hold.active.any() and viol.active.all()
    arcs = {}
    for reading in ("hold", "violate"):
        fast = simulate_sampled(aut, x0, 1.0, options=SampledOptions(tie_reading=reading, compiled=True))
        ref = simulate_sampled(aut, x0, 1.0, options=SampledOptions(tie_reading=reading, compiled=False))
        assert_same_arc(fast, ref)
        assert fast.options["tie_reading"] == reading
        arcs[reading] = fast
    # over the first sample: idle (hold) the weights fall towards a_min, active
    # (violate) they rise towards gamma a_max
    assert np.max(arcs["hold"].weights(0.01)) < 1.0 and np.min(arcs["violate"].weights(0.01)) > 10.0
    assert arcs["hold"].events.time[0] != arcs["violate"].events.time[0]


@pytest.mark.parametrize("bad", ["maybe", None, 1])
def test_tie_reading_is_validated(bad):
    with pytest.raises(ConfigError, match="tie_reading"):
        SampledOptions(tie_reading=bad)
