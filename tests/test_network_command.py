"""Network validation and CSR layout; commands in closed form against their ODE."""

import networkx as nx
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hybrid_oc as hoc
from hybrid_oc import ConfigError, Network
from hybrid_oc.closed_loop import closed_loop_sparse


def test_csr_layout_and_reverse_edges():
    net = Network(6, [(0, 1), (1, 2), (1, 3), (2, 4), (3, 4), (4, 5)], leaders=[0])
    assert net.m == 12
    e = np.arange(net.m)
    assert np.array_equal(net.rev[net.rev], e)
    assert np.array_equal(net.src[net.rev], net.dst)
    assert np.all(np.diff(net.src) >= 0)
    for i in range(net.n):
        assert np.all(net.src[net.indptr[i] : net.indptr[i + 1]] == i)
    assert net.degree.tolist() == [1, 3, 2, 2, 3, 1]


def test_closed_loop_matrix_is_L_plus_KD():
    net = Network(3, [(0, 1), (1, 2)], leaders=[0])
    w = np.array([2.0, 3.0, 5.0, 7.0])  # a01, a10, a12, a21
    F = closed_loop_sparse(net, w).toarray()
    L = net.laplacian(w).toarray()
    assert np.allclose(L @ np.ones(3), 0)
    assert np.allclose(F, L + np.diag([2.0, 0, 0]))
    assert F[1, 0] == -3.0 and F[1, 2] == -5.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n": 4, "edges": [(0, 1), (2, 3)], "leaders": [0]}, "connected"),
        ({"n": 3, "edges": [(0, 1), (1, 2)], "leaders": []}, "leader"),
        ({"n": 3, "edges": [(0, 0), (1, 2)], "leaders": [0]}, "self-loop"),
        ({"n": 3, "edges": [(0, 1), (1, 5)], "leaders": [0]}, "out of range"),
        ({"n": 3, "edges": [(0, 1), (1, 2)], "leaders": [3]}, "out of range"),
        ({"n": 3, "edges": [(0, 1), (1, 0), (1, 2)], "leaders": [0]}, "repeats"),
        ({"n": 1, "edges": [(0, 1)], "leaders": [0]}, "at least 2"),
    ],
)
def test_network_errors_name_the_argument(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        Network(**kwargs)


def test_non_finite_initial_state_is_rejected():
    aut = hoc.get_scenario("ex1-setc-a1").automaton()
    with pytest.raises(ConfigError, match=r"x0\[2\]"):
        aut.initial_state([0.0, 0.1, np.nan, 0.0])
    with pytest.raises(ConfigError, match="shape"):
        aut.initial_state([0.0, 0.1])


def test_from_networkx_relabels_and_keeps_leaders():
    g = nx.Graph([("b", "c"), ("a", "b")])
    net = Network.from_networkx(g, leaders=["a"])
    assert net.leaders == (0,)
    assert net.edges.tolist() == [[0, 1], [1, 2]]
    with pytest.raises(ConfigError, match="leaders"):
        Network.from_networkx(g, leaders=["z"])


def test_filtered_square_wave_matches_three_lag_ode():
    """Closed form vs the cascaded-lag ODE integrated by DOP853 (rtol 1e-12): 1e-9."""
    cmd = hoc.FilteredSquareWave(period=20.0, tau=0.25)

    def rhs(t, y):
        s = 1.0 if (t % 20.0) < 10.0 else -1.0
        return [(s - y[0]) / 0.25, (y[0] - y[1]) / 0.25, (y[1] - y[2]) / 0.25]

    ts = np.array([0.5, 9.99, 10.1, 10.7, 15.0, 20.3, 33.0])
    sol_y = []
    y = [1.0, 1.0, 1.0]
    t_prev = 0.0
    # integrate piecewise between switching times for accuracy
    knots = [10.0, 20.0, 30.0, 40.0]
    grid = np.sort(np.concatenate([ts, knots]))
    out = {}
    for tk in grid:
        r = solve_ivp(rhs, (t_prev, tk), y, method="DOP853", rtol=1e-12, atol=1e-14)
        y = r.y[:, -1]
        t_prev = tk
        out[tk] = (y[2], (y[1] - y[2]) / 0.25)
    sol_y = np.array([out[t][0] for t in ts])
    sol_dy = np.array([out[t][1] for t in ts])
    assert np.allclose(cmd.value(ts), sol_y, atol=1e-9)
    assert np.allclose(cmd.derivative(ts), sol_dy, atol=1e-8)
    assert np.all(np.abs(cmd.derivative(np.linspace(0, 40, 20001))) <= cmd.derivative_bound())


def test_command_derivatives_by_finite_differences():
    h = 1e-6
    t = np.linspace(0.3, 19.7, 37)
    for cmd in (
        hoc.FilteredSquareWave(period=8.0, tau=0.1),
        hoc.Sinusoid(amplitude=0.7, period=3.0, phase=0.2),
        hoc.SmoothStep(start_level=-1, end_level=2, t_start=1.0, duration=3.0),
    ):
        fd = (cmd.value(t + h) - cmd.value(t - h)) / (2 * h)
        assert np.allclose(cmd.derivative(t), fd, atol=1e-6), cmd
        grid = np.linspace(0, 20, 4001)
        assert np.max(np.abs(cmd.derivative(grid))) <= cmd.derivative_bound() + 1e-12
        assert np.max(np.abs(cmd.value(grid))) <= cmd.value_bound() + 1e-12


def test_switching_times():
    cmd = hoc.FilteredSquareWave(period=20.0)
    assert cmd.switching_times(0.0, 40.0).tolist() == [10.0, 20.0, 30.0]
    assert cmd.switching_times(10.0, 25.0).tolist() == [20.0]


def test_bad_commands_are_rejected():
    with pytest.raises(ConfigError, match="tau"):
        hoc.FilteredSquareWave(tau=0.0)
    with pytest.raises(ConfigError, match="period"):
        hoc.Sinusoid(period=float("inf"))
    with pytest.raises(ConfigError, match="not finite"):
        hoc.CallableCommand(lambda t: np.full_like(t, np.inf), lambda t: t, value_bound=1, derivative_bound=1)
    cmd = hoc.CallableCommand(
        lambda t: np.where(t > 1, np.nan, 0.0), lambda t: 0 * t, value_bound=1, derivative_bound=0
    )
    with pytest.raises(ConfigError, match="not finite at t"):
        cmd.value(np.array([0.5, 2.0]))


# --------------------------------------------------------------------------- switch index
def test_half_period_index_at_switch_times_whose_quotient_rounds_down():
    """t = k * half computed as a product can divide back to k - 1 ulp: the index is still k."""
    from hybrid_oc.command import half_period_index

    half = 1.6567790584819266 / 2
    t = 3 * half
    assert t / half < 3  # the case: floor alone gives 2
    assert half_period_index(t, half) == 3
    assert half_period_index(np.array([t, t - 1e-12, 0.0, -1.0]), half).tolist() == [3, 2, 0, 0]
    rng = np.random.default_rng(3)
    for h in rng.uniform(0.01, 10.0, 200):
        ks = np.arange(0, 60)
        ts = ks * h
        assert half_period_index(ts, h).tolist() == ks.tolist()
        assert [half_period_index(float(x), h) for x in ts] == ks.tolist()


def test_command_takes_the_new_level_from_its_own_switch_on():
    from hybrid_oc.command import FilteredSquareWave

    cmd = FilteredSquareWave(period=1.6567790584819266, tau=0.13729848763327712)
    for t in cmd.switching_times(0.0, 30.0).tolist():
        s, _, _, t_end = cmd.local_expansion(t)
        assert t_end > t
        k = round(t / cmd.half)
        assert s == cmd.level(np.array([k]))[0]
        # continuity across the switch (a C^2 command)
        assert abs(float(cmd.value(t)) - float(cmd.value(np.nextafter(t, 0)))) < 1e-9


def test_exact_engine_follows_a_command_switch_whose_quotient_rounds_down():
    """The exact engine (compiled and Python loops) against the continuous engine across
    such a switch: the leaders take the new level."""
    from hybrid_oc.automaton import HybridAutomaton
    from hybrid_oc.command import FilteredSquareWave
    from hybrid_oc.coupling import OrchestratedCoupling
    from hybrid_oc.engines.continuous import simulate_continuous
    from hybrid_oc.engines.exact import ExactOptions, simulate_exact

    net = Network(4, [(0, 1), (1, 2), (2, 3), (0, 3)], leaders=[0])
    aut = HybridAutomaton(net, FilteredSquareWave(period=1.6567790584819266, tau=0.13729848763327712),
                          OrchestratedCoupling(a_min=0.3, a_max=18.0, eps=0.08), 0.05)  # fmt: skip
    x0 = np.array([0.31, -0.47, 0.83, -0.12])
    T = 3.0
    ref = simulate_continuous(aut, x0, T)
    for compiled in (True, False):
        arc = simulate_exact(aut, x0, T, options=ExactOptions(compiled=compiled))
        assert len(arc.events) == len(ref.events) > 20
        assert np.array_equal(arc.events.node, ref.events.node)
        assert np.max(np.abs(arc.events.time - ref.events.time)) < 1e-8
        np.testing.assert_allclose(arc.x(np.array([T])), ref.x(np.array([T])), atol=1e-8)


@pytest.mark.parametrize(
    "kw", [{}, {"period": 2.0, "tau": 0.2}, {"period": 1.0, "tau": 3.0}, {"period": 0.01, "tau": 5.0, "amplitude": 2.5}]
)
def test_square_wave_filter_states_are_the_recursion_bit_for_bit(kw):
    """The table of filter states at the half-period starts (filled by period once the
    states repeat) equals the plain recursion from rest at +amplitude, bit for bit, also
    when it is extended in pieces."""
    import math

    cmd = hoc.FilteredSquareWave(**kw)
    K = 3000
    r = cmd.half / cmd.tau
    e = math.exp(-r)
    ref = np.empty((K + 1, 3))
    ref[0] = cmd.amplitude
    for k in range(K):
        s = cmd.amplitude if k % 2 == 0 else -cmd.amplitude
        z = ref[k] - s
        ref[k + 1] = np.array([z[0] * e, (z[1] + z[0] * r) * e, (z[2] + z[1] * r + z[0] * r * r / 2) * e]) + s
    np.testing.assert_array_equal(cmd._states_at(np.arange(K + 1)), ref)
    pieces = hoc.FilteredSquareWave(**kw)
    for upto in (3, 40, 41, 700, K):
        pieces._states_at(np.arange(upto + 1))
    np.testing.assert_array_equal(pieces._states_at(np.arange(K + 1)), ref)
