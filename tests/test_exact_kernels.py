"""Compiled kernels of the exact engine against the pure-Python path, bit for bit.

``ExactOptions(compiled=True)`` (the default) runs the event loop, the crossing search,
the jump map and the re-anchorings in numba kernels (``hybrid_oc.closedform.kernels``,
``hybrid_oc.discrete_kernels``); ``compiled=False`` runs the pure-Python reference. The
kernels repeat the reference's operations in the same order (and numpy's own summation
orders, BLAS's fused multiply-add chains and numpy's vector ``exp``/``pow`` where the
reference calls numpy), so the two give *identical* event tables, not merely close ones.
Only the effort integral is summed in another order (relative 1e-12 here).

The first test to run compiles the kernels (about 30 s on a loaded 2-core machine); numba
caches them on disk, later runs load them in about a second.
"""

from __future__ import annotations

import itertools
import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hybrid_oc
from hybrid_oc.automaton import HybridAutomaton
from hybrid_oc.closedform import kernels as K
from hybrid_oc.closedform.machine import ClosedFormMachine
from hybrid_oc.command import Constant, FilteredSquareWave
from hybrid_oc.coupling import OrchestratedCoupling, StaticCoupling
from hybrid_oc.discrete import apply_broadcasts_in_place, initial_discrete_state
from hybrid_oc.discrete_kernels import apply_broadcasts_compiled
from hybrid_oc.engines.exact import ExactOptions, simulate_exact
from hybrid_oc.errors import ConfigError
from hybrid_oc.expoly import Basis
from hybrid_oc.network import Network

PETC = OrchestratedCoupling(a_min=0.3, a_max=6.0, eps=0.08)


def _run_both(aut, x0, horizon, **opts):
    arcs = [simulate_exact(aut, x0, horizon, options=ExactOptions(compiled=c, **opts)) for c in (True, False)]
    assert arcs[0].stats["compiled"] == 1 and arcs[1].stats["compiled"] == 0
    return arcs


def _assert_identical(compiled, python):
    """Same event table bit for bit, same termination, same counters, anchor logs and
    integrals."""
    a, b = compiled.events, python.events
    assert len(a) == len(b)
    for field in ("time", "node", "jump", "slope", "x"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    assert compiled.termination == python.termination and compiled.message == python.message
    assert compiled.t_final == python.t_final
    np.testing.assert_array_equal(compiled.trajectory.ops, python.trajectory.ops)
    for name in ("node_log", "edge_log"):  # the anchor logs, record for record
        la, lb = getattr(compiled.trajectory, name), getattr(python.trajectory, name)
        assert (la is None) == (lb is None), name
        if la is not None:
            for xa, xb in zip(la.arrays(), lb.arrays(), strict=True):
                np.testing.assert_array_equal(xa, xb, err_msg=name)
    skip = {"compiled", "wall_time", "loop_cpu_s", "queue_compactions"}  # different thresholds
    for key, value in python.stats.items():
        if key not in skip and isinstance(value, int):
            assert compiled.stats[key] == value, key
    if python.integrals:
        np.testing.assert_array_equal(compiled.integrals["sq_err"], python.integrals["sq_err"])
        assert compiled.integrals["effort"] == pytest.approx(
            python.integrals["effort"], rel=1e-12, abs=1e-300
        )


def _ws(n, k, p, seed, leaders=(0,)):
    g = nx.connected_watts_strogatz_graph(n, k, p, seed=seed)
    return Network(n, list(g.edges()), leaders=leaders)


def _tree(n, seed, leaders=(0,)):
    """A random tree (many degree-1 followers: Remark 4 max or mirror weights)."""
    g = nx.random_labeled_tree(n, seed=seed)
    return Network(n, list(g.edges()), leaders=leaders)


# --------------------------------------------------------------------------- the jump map
@pytest.mark.parametrize("seed", range(4))
def test_jump_map_kernel_matches_reference(seed):
    rng = np.random.default_rng(seed)
    laws = [PETC, OrchestratedCoupling(exclusion=False), StaticCoupling(2.0)]
    for trial in range(40):
        n = int(rng.integers(5, 40))
        net = _ws(n, 2 + 2 * int(rng.integers(0, 2)), 0.3, int(rng.integers(1 << 30)))
        law = laws[trial % 3]
        delta = 0.05
        x0 = rng.uniform(-1, 1, n)
        if trial % 2:  # on the delta lattice: differences tie with the thresholds
            x0 = np.round(x0 / delta) * delta
        ref = initial_discrete_state(net, law, delta, x0).thaw()
        ker = initial_discrete_state(net, law, delta, x0).thaw()
        for _ in range(25):
            nodes = np.sort(rng.choice(n, size=int(rng.integers(1, 4)), replace=False))
            values = ref.xs[nodes] + rng.choice([-delta, delta], nodes.size)
            apply_broadcasts_in_place(net, law, delta, ref, nodes, values)
            apply_broadcasts_compiled(net, law, delta, ker, nodes, values)
            for f in ("xs", "phi", "excluded", "recording", "active", "low"):
                np.testing.assert_array_equal(getattr(ker, f), getattr(ref, f), err_msg=f)


# --------------------------------------------------------------------------- numpy's orders
def test_sums_in_numpy_order():
    rng = np.random.default_rng(0)
    for n in [*range(1, 140), 200, 257, 1000, 4099]:
        a = rng.standard_normal(n) * np.exp(rng.uniform(-30, 30, n))
        assert K.pairwise(a, 0, n) == a.sum()
        for cols in (1, 4, 12):
            X = rng.standard_normal((n, cols)) * np.exp(rng.uniform(-30, 30, (n, cols)))
            got = K.row_sums_probe(X, np.array([0]), np.array([n]))
            np.testing.assert_array_equal(got[0], np.add.reduceat(X, np.array([0]), axis=0)[0])


@pytest.mark.parametrize(
    "law",
    [PETC, OrchestratedCoupling(zeta1=400.0, zeta2=500.0, psi=300.0), StaticCoupling(3.0)],
    ids=["petc", "petc-distinct-rates", "setc"],
)
def test_filter_coefficients_in_blas_order(law):
    """The kernels' coefficient sums equal FilterClosedForm.coefficients (BLAS) exactly."""
    cf = law.filter_closed_form()
    nbw = cf.basis.nb
    imap = np.array(cf.input_map.reshape(5, 3, 3, nbw), order="C")
    rng = np.random.default_rng(1)
    for E in (1, 2, 7, 97, 1000, 50_000):
        inp = np.column_stack([rng.uniform(0.1, 20.0, (E, 3)), rng.uniform(0.1, 1.0, (E, 2))])
        modes = rng.integers(0, 3, E)
        ref = cf.coefficients(inp, modes)
        fma = np.array_equal(K.coefficient_probe(inp, modes, imap, True), ref)
        plain = np.array_equal(K.coefficient_probe(inp, modes, imap, False), ref)
        assert fma or plain, E


def test_vector_math_as_numpy():
    """Edge states call numpy's own vector exp/pow (where numpy uses them) or libm."""
    b = Basis([(0.0, 0), (500.0, 0), (500.0, 1), (500.0, 2)])
    rng = np.random.default_rng(2)
    s = np.concatenate([rng.exponential(0.004, 20000), rng.uniform(0.0, 3.0, 2000), [0.0]])
    fe, fp = K.vector_math_addresses()
    lam, pw = np.ascontiguousarray(b.lam), np.ascontiguousarray(b.pw)
    ref = b.values(s)
    ok = np.array_equal(K.basis_values_probe(s, lam, pw, False, 0, 0), ref)
    if fe:
        ok = ok or np.array_equal(K.basis_values_probe(s, lam, pw, True, fe, fp), ref)
    assert ok


# --------------------------------------------------------------------------- engine, both paths
CASES = {
    "ws-petc": lambda: (_ws(60, 4, 0.1, 0), FilteredSquareWave(period=4.0), PETC),
    "ws-petc-no-exclusion": lambda: (
        _ws(40, 4, 0.2, 1),
        FilteredSquareWave(period=4.0),
        OrchestratedCoupling(a_min=0.3, a_max=6.0, eps=0.08, exclusion=False),
    ),
    "tree-petc-max": lambda: (_tree(30, 2), FilteredSquareWave(period=4.0), PETC),
    # a hub whose 40 leaves all read its row (Remark 4 max): decided once per re-anchoring
    "star-petc-max": lambda: (
        Network(41, [(0, j) for j in range(1, 41)], leaders=(1,)),
        FilteredSquareWave(period=4.0),
        PETC,
    ),
    # a scale-free tree: hubs whose leaves read their rows, overtaking searches memoised
    "ba-tree-petc-max": lambda: (
        Network(60, list(nx.barabasi_albert_graph(60, 1, seed=0).edges()), leaders=(0,)),
        FilteredSquareWave(period=4.0),
        PETC,
    ),
    "tree-petc-mirror": lambda: (
        _tree(30, 3),
        FilteredSquareWave(period=4.0),
        OrchestratedCoupling(a_min=0.3, a_max=6.0, eps=0.08, remark4="mirror"),
    ),
    "tree-petc-two-leaders": lambda: (_tree(25, 4, leaders=(0, 1, 7)), FilteredSquareWave(period=4.0), PETC),
    "ws-petc-distinct-rates": lambda: (
        _ws(30, 4, 0.2, 5),
        FilteredSquareWave(period=4.0),
        OrchestratedCoupling(a_min=0.3, a_max=6.0, eps=0.08, zeta1=400.0, zeta2=500.0, psi=300.0),
    ),
    # close rates: a confluent basis of 26 terms, more than one 8-lane vector call per edge
    "ws-petc-close-rates": lambda: (
        _ws(30, 4, 0.2, 8),
        FilteredSquareWave(period=4.0),
        OrchestratedCoupling(a_min=0.3, a_max=6.0, eps=0.08, zeta1=500.0, zeta2=501.0, psi=499.0),
    ),
    "ws-setc": lambda: (
        _ws(50, 4, 0.2, 6, leaders=(0, 9)),
        FilteredSquareWave(period=4.0),
        StaticCoupling(2.0),
    ),
    "ws-petc-constant-command": lambda: (_ws(30, 4, 0.2, 7), Constant(0.4), PETC),
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("lattice", [False, True], ids=["off-lattice", "lattice"])
def test_compiled_equals_python_event_for_event(case, lattice):
    net, command, law = CASES[case]()
    aut = HybridAutomaton(net, command, law, 0.05)
    rng = np.random.default_rng(11)
    x0 = rng.uniform(-1.0, 1.0, net.n)
    if lattice:  # ties with the thresholds, decided identically by both paths
        x0 = np.round(x0 / 0.05) * 0.05
    compiled, python = _run_both(aut, x0, 4.5)
    assert len(compiled.events) > 50
    _assert_identical(compiled, python)


def test_paper_configurations_identical():
    for name in [*hybrid_oc.TABLE1, *hybrid_oc.TABLE2]:
        sc = hybrid_oc.get_scenario(name)
        compiled, python = _run_both(sc.automaton(), sc.x0, 20.0)
        _assert_identical(compiled, python)
        if name.startswith("ex1-petc"):
            assert compiled.stats["kinks"] > 0 or compiled.stats["kink_searches"] > 0


def test_history_and_replay_evaluate_identically():
    """An arc of the compiled engine evaluates the same from its anchor logs, by a
    compiled replay and by a pure-Python replay: the two replays bit for bit, the logs
    bit for bit in ``x`` and to rounding in the edge states (the edge log keeps a filter's
    closed form from its last change; a replay re-anchors it at every jump nearby, as the
    engine does)."""
    net, command, law = CASES["tree-petc-max"]()
    aut = HybridAutomaton(net, command, law, 0.05)
    x0 = np.random.default_rng(3).uniform(-1, 1, net.n)
    with_logs = simulate_exact(aut, x0, 3.0)
    replayed = simulate_exact(aut, x0, 3.0, options=ExactOptions(history=False))
    python = simulate_exact(aut, x0, 3.0, options=ExactOptions(history=False, compiled=False))
    t = np.linspace(0.0, 3.0, 777)
    y_log = with_logs.trajectory.evaluate(t)
    y_rep = replayed.trajectory.evaluate(t)
    np.testing.assert_array_equal(python.trajectory.evaluate(t), y_rep)
    np.testing.assert_array_equal(y_rep[:, : net.n], y_log[:, : net.n])
    np.testing.assert_allclose(y_rep[:, net.n :], y_log[:, net.n :], rtol=1e-14, atol=1e-15)


def test_budget_zeno_and_progress_as_python():
    net, command, law = CASES["ws-petc"]()
    aut = HybridAutomaton(net, command, law, 0.05)
    x0 = np.random.default_rng(5).uniform(-1, 1, net.n)
    compiled, python = _run_both(aut, x0, 4.0, max_events=333)
    assert compiled.termination.name == "EVENT_BUDGET_EXHAUSTED"
    _assert_identical(compiled, python)
    compiled, python = _run_both(aut, x0, 4.0, zeno_jumps=3, zeno_window=0.05)
    assert compiled.termination.name == "ZENO_SUSPECTED"
    _assert_identical(compiled, python)
    # the projected budget (checked after every 256th jump by both loops)
    compiled, python = _run_both(aut, x0, 4000.0, max_events=20_000)
    assert compiled.termination.name == "EVENT_BUDGET_EXHAUSTED" and "project" in compiled.message
    _assert_identical(compiled, python)
    seen: list[tuple[float, int]] = []
    arc = simulate_exact(aut, x0, 4.0, progress=lambda t, k: seen.append((t, k)))
    assert seen and seen[-1][1] <= len(arc.events)
    assert all(a[0] <= b[0] and a[1] <= b[1] for a, b in itertools.pairwise(seen))

    class Stop(Exception):
        pass

    def stop(t, k):
        if k > 100:
            raise Stop

    with pytest.raises(Stop):
        simulate_exact(aut, x0, 4.0, progress=stop)


class _AnchorDependentInputs(OrchestratedCoupling):
    """A law whose filter inputs depend on the anchor state: not tabulable per edge."""

    def filter_inputs(self, anchor, low):
        inp = super().filter_inputs(anchor, low)
        inp[:, 4] = inp[:, 4] + 0.0 * anchor[:, 0] ** 2 + 1e-3 * (anchor[:, 0] > 0.5)
        return inp


def test_law_the_kernels_cannot_tabulate_runs_on_python_path():
    net, command, _ = CASES["ws-petc"]()
    aut = HybridAutomaton(net, command, _AnchorDependentInputs(a_min=0.3, a_max=6.0, eps=0.08), 0.05)
    arc = simulate_exact(aut, np.random.default_rng(0).uniform(-1, 1, net.n), 1.0)
    assert arc.stats["compiled"] == 0 and len(arc.events) > 0


def test_profile_and_options():
    net, command, law = CASES["ws-petc"]()
    aut = HybridAutomaton(net, command, law, 0.05)
    x0 = np.random.default_rng(0).uniform(-1, 1, net.n)
    for compiled in (True, False):
        arc = simulate_exact(aut, x0, 1.0, options=ExactOptions(profile=True, compiled=compiled))
        phases = {k for k in arc.stats if k.startswith("phase_")}
        assert {"phase_prediction_s", "phase_queue_s", "phase_jump_map_s", "phase_update_s"} <= phases
        assert all(arc.stats[k] >= 0 for k in phases)
    with pytest.raises(ConfigError):
        ExactOptions(compiled="yes")
    with pytest.raises(ConfigError):
        ExactOptions(profile=1)
    # the machine of an arc evaluated from its logs never builds the kernels' state
    mach = ClosedFormMachine(aut, x0, 1.0, ExactOptions(), predict=False)
    assert mach.kstate is None


def test_queue_compactions_keep_the_pop_order(monkeypatch):
    """Compacting the queue never changes the pop order: the kernels compacting every few
    pushes (a threshold of n + 8 instead of 1.25 n + 4096) against the Python queue
    (8 n + 4096, never reached here) give the same tables."""
    import hybrid_oc.closedform.machine as machine

    monkeypatch.setattr(machine, "queue_compaction_at", lambda n: n + 8)
    net = _ws(300, 4, 0.1, 3)
    aut = HybridAutomaton(
        net, FilteredSquareWave(), OrchestratedCoupling(a_min=0.3, a_max=18.0, eps=0.08), 0.05
    )
    x0 = np.random.default_rng(3).uniform(-1.0, 1.0, 300)
    compiled, python = _run_both(aut, x0, 3.0, history=False)
    assert compiled.stats["queue_compactions"] > 100
    assert python.stats["queue_compactions"] == 0
    _assert_identical(compiled, python)


@pytest.mark.slow
def test_benchmark_network_identical_slow():
    """The benchmark configuration (Watts-Strogatz n = 1000, PETC [0.3, 18]): identical."""
    net = _ws(1000, 4, 0.1, 0)
    aut = HybridAutomaton(
        net, FilteredSquareWave(), OrchestratedCoupling(a_min=0.3, a_max=18.0, eps=0.08), 0.05
    )
    x0 = np.random.default_rng(0).uniform(-1.0, 1.0, 1000)
    compiled, python = _run_both(aut, x0, 20.0)
    assert len(compiled.events) == 30971
    _assert_identical(compiled, python)


@pytest.mark.slow
def test_scale_free_tree_identical_slow():
    """Barabasi-Albert tree, n = 2000 (hubs of degree ~100 with Remark 4 max leaves): 612
    distinct overtaking searches, some of them sharing a slot of the kernels' memo."""
    net = Network(2000, list(nx.barabasi_albert_graph(2000, 1, seed=0).edges()), leaders=(0,))
    aut = HybridAutomaton(net, FilteredSquareWave(period=4.0), PETC, 0.05)
    x0 = np.random.default_rng(11).uniform(-1.0, 1.0, 2000)
    compiled, python = _run_both(aut, x0, 1.0)
    assert len(compiled.events) == 23121
    _assert_identical(compiled, python)


def test_search_parks_only_with_progress_in_absolute_time():
    """With a budget of one step a node 3.5e-18 short of delta, 0.019 s after its anchor,
    took monotone steps of 1.5e-18 s: below half an ulp of the absolute time, so its check
    entry came back at the same time forever (both loops hung). A search is now parked
    only once its time has moved."""
    g = nx.connected_watts_strogatz_graph(80, 4, 0.3, seed=0)
    aut = HybridAutomaton(
        Network(80, list(g.edges()), leaders=(0, 11)),
        FilteredSquareWave(period=1.0),
        OrchestratedCoupling(a_min=0.3, a_max=6.0, eps=0.08),
        0.02,
    )
    x0 = np.random.default_rng(0).uniform(-0.3, 0.3, 80)
    compiled, python = _run_both(aut, x0, 0.1, budget=1)
    _assert_identical(compiled, python)
    assert compiled.termination.name == "T_REACHED_END"
    default = simulate_exact(aut, x0, 0.1)
    assert len(compiled.events) == len(default.events)


def test_max_iterations_stops_a_search_on_both_paths():
    """``ExactOptions.max_iterations`` bounds the search steps of a node between two of its
    re-anchorings: a tiny bound ends the run with SOLVER_FAILED, identically on both loops."""
    net, command, law = CASES["ws-petc"]()
    aut = HybridAutomaton(net, command, law, 0.05)
    x0 = np.random.default_rng(11).uniform(-1.0, 1.0, net.n)
    full = simulate_exact(aut, x0, 4.5)
    assert full.termination.name == "T_REACHED_END"
    for bound in (2, 10):  # in the first searches (an arc at t = 0), and mid-run
        compiled, python = _run_both(aut, x0, 4.5, max_iterations=bound)
        assert compiled.termination.name == "SOLVER_FAILED"
        assert "crossing search of node" in compiled.message
        _assert_identical(compiled, python)
        assert len(compiled.events) < len(full.events)
    assert len(compiled.events) > 0


def test_node_closed_forms_evaluate_as_the_python_loop_where_pow_is_not_a_product():
    """``pow(s, 2.0)`` of the C library is not always the correctly rounded ``s * s``
    (about 1 argument in 1,200 here). The kernels' compiler turns ``s ** 2`` into
    ``s * s``, so the Python loop's ``s ** 2`` made the two loops' rates differ by an ulp
    at such points, and in a run of 146,797 events one crossing search took one more
    step. Both now multiply (:func:`hybrid_oc.expoly.int_power`); a leader's closed form
    with ``s^2 e^(-4 s)`` command terms, evaluated at such points, agrees bit for bit."""
    import math

    net = Network(4, [(0, 1), (1, 2), (2, 3), (3, 0)], leaders=(0,))
    aut = HybridAutomaton(net, FilteredSquareWave(period=0.3), PETC, 0.05)
    x0 = np.array([0.1, -0.2, 0.3, 0.05])
    machines = []
    for compiled in (True, False):
        m = ClosedFormMachine(aut, x0, 10.0, ExactOptions(compiled=compiled), predict=True)
        m.recompute(np.arange(4), 0.0)
        m.recompute(np.arange(4), 0.2)  # the command filter's s^2 terms are present now
        machines.append(m)
    mc, mp = machines
    assert mc.compiled and not mp.compiled
    assert any(p == 2 and lam > 0 and c != 0 for lam, p, c, _ in mp.terms[0][1])
    s_all = np.random.default_rng(0).uniform(0.0, 1.0, 400_000).tolist()
    points = [0.2 + s for s in s_all if math.pow((0.2 + s) - 0.2, 2.0) != ((0.2 + s) - 0.2) * ((0.2 + s) - 0.2)]
    assert len(points) > 100
    x, u = np.empty(1), np.empty(1)
    for t in points:
        mc._k.k_eval_nodes(mc.kstate, np.array([0]), t, x, u)
        e, rate = mp.error_and_rate(0, t - 0.2)
        assert u[0] == rate
        assert x[0] == e + mp.xs_built[0]


def test_evaluation_at_the_anchor_has_the_general_bits():
    """The prediction's first evaluation, right after a re-anchoring (``s = 0``), skips
    the exponentials and powers: the same bits as the general loop, signed zeros too."""
    rng = np.random.default_rng(4)
    net = _ws(12, 4, 0.3, 2, leaders=(0, 5))
    aut = HybridAutomaton(net, FilteredSquareWave(period=0.3), PETC, 0.05)
    m = ClosedFormMachine(aut, rng.uniform(-1, 1, 12), 10.0, ExactOptions(), predict=True)
    m.recompute(np.arange(12), 0.0)
    m.recompute(np.arange(12), 0.2)
    u_coef, e0 = m.karrays["u_coef"], m.karrays["e0"]
    seen = 0
    for trial in range(40):
        if trial:  # coefficients of every sign, signed zeros among them
            u_coef[:] = rng.choice([-0.0, 0.0, 1.0, -1.0], u_coef.shape) * rng.uniform(0, 50, u_coef.shape)
            e0[:] = rng.choice([-0.0, 0.0, 0.01, -0.02], e0.shape)
        for i in range(12):
            e1, v1, e2, v2 = K.anchor_eval_probe(m.kstate, i)
            assert np.float64(e1).tobytes() == np.float64(e2).tobytes(), (trial, i)
            assert np.float64(v1).tobytes() == np.float64(v2).tobytes(), (trial, i)
            seen += math.copysign(1.0, e1) < 0 and e1 == 0
    assert seen > 0  # some negative zeros were compared


def test_make_state_sets_every_kernel_field_in_order():
    """``make_state`` assigns the fields one by one; a field of KERNEL_FIELDS it missed
    stays unset and the kernels read garbage (a segmentation fault, not an error)."""
    import inspect
    import re

    src = inspect.getsource(K.make_state.py_func)
    pairs = re.findall(r"^\s+st\.(\w+) = unowned\(arrays\[(\d+)\]\)", src, re.M)
    names = [name for name, _ in K.KERNEL_FIELDS]
    assert [name for name, _ in pairs] == names
    assert [int(i) for _, i in pairs] == list(range(len(names)))


def test_overtake_memo_compares_whole_keys_and_evicts():
    """The kernels' memo of the overtaking search (direct-mapped): a hit needs every word
    of the key equal, a new key evicts the slot's old one, and keys that differ only in
    signs or exponents spread over the slots (the slot bits see every key bit)."""
    keys, vals, full = np.zeros((1, 3), np.int64), np.zeros(1), np.zeros(1, bool)
    a = np.array([4.2, -2100.0, 0.1])
    b = np.array([4.2, 2100.0, 0.1])  # only a sign differs
    assert K.memo_probe(keys, vals, full, a, 1.0) == (0, False, 1.0)
    assert K.memo_probe(keys, vals, full, a, 99.0) == (0, True, 1.0)
    assert K.memo_probe(keys, vals, full, b, 2.0) == (0, False, 2.0)
    assert K.memo_probe(keys, vals, full, a, 3.0) == (0, False, 3.0)  # a was evicted
    keys, vals, full = np.zeros((K.OT_SLOTS, 5), np.int64), np.zeros(K.OT_SLOTS), np.zeros(K.OT_SLOTS, bool)
    d = np.array([4.2, -4.2, -2100.0, -525000.0])
    variants = [d, -d, 2 * d, d / 1024, np.nextafter(d, np.inf)]
    slots = {K.memo_probe(keys, vals, full, np.append(v, h), 0.0)[0] for v in variants for h in (0.1, 0.4)}
    assert len(slots) == 10


def test_a_one_slot_overtake_memo_gives_the_same_events(monkeypatch):
    """With one slot in the kernels' memo and one entry in the Python loop's, every new
    difference evicts the last: ex1-petc-0.2-3 (14 kinks, 273 searches) is unchanged."""
    from hybrid_oc.closedform import edges

    sc = hybrid_oc.get_scenario("ex1-petc-0.2-3")
    default = simulate_exact(sc.automaton(), sc.x0, 40.0)
    assert default.stats["kinks"] > 0
    monkeypatch.setattr(K, "OT_SLOTS", 1)
    monkeypatch.setattr(edges, "OVERTAKE_MEMO_CAP", 1)
    compiled, python = _run_both(sc.automaton(), sc.x0, 40.0)
    _assert_identical(compiled, python)
    np.testing.assert_array_equal(compiled.events.time, default.events.time)


# --------------------------------------------------------------------------- random networks
def _random_network(kind, n, seed, n_leaders):
    if kind == "ws":
        g = nx.connected_watts_strogatz_graph(n, 4, 0.3, seed=seed)
    elif kind == "tree":
        g = nx.random_labeled_tree(n, seed=seed)
    elif kind == "ba":
        g = nx.barabasi_albert_graph(n, 1, seed=seed)
    else:  # star
        g = nx.star_graph(n - 1)
    leaders = tuple(np.random.default_rng(seed).choice(n, n_leaders, replace=False).tolist())
    return Network(n, list(g.edges()), leaders=tuple(sorted(leaders)))


@settings(max_examples=25, deadline=None)
@given(
    kind=st.sampled_from(["ws", "tree", "ba", "star"]),
    n=st.integers(5, 24),
    seed=st.integers(0, 10_000),
    n_leaders=st.integers(1, 3),
    law=st.sampled_from(["petc", "petc-mirror", "petc-distinct", "petc-close", "petc-no-exclusion", "setc"]),
    a_max=st.sampled_from([3.0, 6.0, 18.0]),
    delta=st.sampled_from([0.02, 0.05, 0.1]),
    lattice=st.booleans(),
)
def test_compiled_equals_python_on_random_networks(kind, n, seed, n_leaders, law, a_max, delta, lattice):
    """Property: on any small network (Watts-Strogatz, trees, scale-free trees, stars;
    Remark 4 max or mirror leaves; one to three leaders), any law of the kernels (equal,
    distinct and close filter rates, no exclusion, static) and x0 on or off the delta
    lattice, the compiled loop's run equals the Python loop's bit for bit."""
    laws = {
        "petc": OrchestratedCoupling(a_min=0.3, a_max=a_max, eps=1.6 * delta),
        "petc-mirror": OrchestratedCoupling(a_min=0.3, a_max=a_max, eps=1.6 * delta, remark4="mirror"),
        "petc-distinct": OrchestratedCoupling(a_min=0.3, a_max=a_max, eps=1.6 * delta, zeta1=400.0, zeta2=500.0, psi=300.0),
        "petc-close": OrchestratedCoupling(a_min=0.3, a_max=a_max, eps=1.6 * delta, zeta1=500.0, zeta2=501.0, psi=499.0),
        "petc-no-exclusion": OrchestratedCoupling(a_min=0.3, a_max=a_max, eps=1.6 * delta, exclusion=False),
        "setc": StaticCoupling(a_max / 3.0),
    }
    net = _random_network(kind, n, seed, min(n_leaders, n))
    aut = HybridAutomaton(net, FilteredSquareWave(period=1.0), laws[law], delta)
    x0 = np.random.default_rng(seed).uniform(-0.5, 0.5, n)
    if lattice:
        x0 = np.round(x0 / delta) * delta
    compiled, python = _run_both(aut, x0, 1.2)
    _assert_identical(compiled, python)
