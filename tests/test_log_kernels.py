"""The exact arcs' compiled evaluation of ``u`` from the node records
(hybrid_oc/closedform/log_kernels.py) against ``control_signal`` of the evaluated weights,
and the metrics from it against the generic pass."""

from __future__ import annotations

import numpy as np
import pytest

import hybrid_oc
from hybrid_oc.automaton import HybridAutomaton
from hybrid_oc.closedform.log_kernels import rate_groups
from hybrid_oc.engines.exact import ExactOptions, simulate_exact
from hybrid_oc.expoly import Basis
from hybrid_oc.metrics import _metric_times, _reduce_chunks, arc_metrics, grid
from tests.test_exact_kernels import CASES


def _generic(arc, Ts=1e-3):
    """Effort, peak and dense peak by ``control_signal`` of the evaluated weights."""
    T = float(arc.t_final)
    tk = grid(T, Ts)
    fine = np.linspace(0.0, T, 4 * tk.size + 1)
    times, g, j = _metric_times(tk, fine, np.asarray(arc.jump_times, float))
    sq, effort, peak, dense = _reduce_chunks(arc, arc.trajectory.evaluator(), times, g, j, 4096)
    return sq, effort / tk.size, peak, dense


def _arcs():
    for name in ("ex1-setc-a1", "ex1-petc-0.3-18", "ex2-petc-0.3-18"):
        yield name, hybrid_oc.simulate(name, engine="exact", horizon=10.0)
    for name in ("tree-petc-max", "tree-petc-mirror", "ws-petc-distinct-rates", "ws-petc-constant-command"):
        net, command, law = CASES[name]()
        aut = HybridAutomaton(net, command, law, 0.05)
        x0 = np.random.default_rng(11).uniform(-1, 1, net.n)
        yield name, simulate_exact(aut, x0, 3.0)


ARCS = dict(_arcs())


@pytest.mark.parametrize("name", sorted(ARCS))
def test_u_from_the_records_is_control_signal_of_the_weights(name):
    arc = ARCS[name]
    ev = arc.trajectory.evaluator()
    t = np.linspace(0.0, float(arc.t_final), 5001)
    u = arc.u(t)
    scale = max(1.0, float(np.max(np.abs(u))))
    np.testing.assert_allclose(ev.controls(t), u, rtol=0, atol=1e-13 * scale)
    jt = np.unique(arc.jump_times)
    np.testing.assert_allclose(ev.controls(jt), arc.u(jt), rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(ev.controls(jt, side="left"), arc.u_left(jt), rtol=0, atol=1e-13 * scale)
    # the left limit differs from the value at a jump for the broadcasting node
    assert np.any(ev.controls(jt, side="left") != ev.controls(jt))


@pytest.mark.parametrize("name", sorted(ARCS))
def test_metrics_from_the_records_equal_the_generic_pass(name):
    arc = ARCS[name]
    m = arc_metrics(arc)
    sq, effort, peak, dense = _generic(arc)
    assert m.effort == pytest.approx(effort, rel=1e-12)
    assert m.peak_u == pytest.approx(peak, rel=1e-13)
    assert m.peak_u_dense == pytest.approx(dense, rel=1e-13)
    assert m.rmse == pytest.approx(float(np.mean(np.sqrt(sq / grid(arc.t_final, 1e-3).size))), rel=1e-14)


def test_replayed_arc_takes_the_generic_pass():
    net, command, law = CASES["tree-petc-max"]()
    aut = HybridAutomaton(net, command, law, 0.05)
    x0 = np.random.default_rng(3).uniform(-1, 1, net.n)
    logs = simulate_exact(aut, x0, 2.0)
    replay = simulate_exact(aut, x0, 2.0, options=ExactOptions(history=False))
    assert replay.trajectory.evaluator().control_stats(np.zeros(1), np.ones(1, bool), np.zeros(0)) is None
    a, b = logs.metrics(), replay.metrics()
    assert a.events == b.events
    assert a.rmse == pytest.approx(b.rmse, rel=1e-14)
    assert a.effort == pytest.approx(b.effort, rel=1e-12)
    assert a.peak_u_dense == pytest.approx(b.peak_u_dense, rel=1e-13)


def test_saved_arc_gives_the_same_metrics(tmp_path):
    arc = ARCS["ex1-petc-0.3-18"]
    arc.save(tmp_path / "arc")
    back = hybrid_oc.HybridArc.load(tmp_path / "arc")
    assert back.metrics().to_dict() == arc.metrics().to_dict()


def test_rate_groups_tabulate_every_term_once():
    b = Basis([(0.0, 0), (4.0, 0), (4.0, 1), (4.0, 2), (500.0, 0), (500.0, 1), (504.0, 0)])
    rates, hcol = rate_groups(b)
    assert rates.tolist() == [0.0, 4.0, 500.0, 504.0]
    assert sorted(hcol[hcol >= 0].tolist()) == list(range(b.nb))
    for q, (lam, p) in enumerate(b.keys):
        assert hcol[rates.tolist().index(lam), p] == q
    assert hcol.shape == (4, 3) and hcol[0, 1] == hcol[2, 2] == hcol[3, 1] == -1


def test_metrics_benchmark_runs_and_both_passes_agree(tmp_path):
    from benchmarks import metrics_vs_simulation

    out = tmp_path / "m.md"
    metrics_vs_simulation.main(["--reps", "1", "--out", str(out)])
    first = out.read_text().split("The same configurations")[0]
    rows = [line for line in first.splitlines() if line.startswith("| ex")]
    assert len(rows) == len(hybrid_oc.TABLE1) + len(hybrid_oc.TABLE2)
    assert all(line.rstrip().endswith("| True |") for line in rows), rows
