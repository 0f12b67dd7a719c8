"""The exact arcs' compiled evaluation of ``u`` from the node records
(hybrid_oc/closedform/log_kernels.py) against ``control_signal`` of the evaluated weights,
and the metrics from it against the pass every other arc takes (``closed_forms=False``)."""

from __future__ import annotations

import numpy as np
import pytest

import hybrid_oc
from hybrid_oc.automaton import HybridAutomaton
from hybrid_oc.closedform.log_kernels import rate_groups
from hybrid_oc.engines.exact import ExactOptions, simulate_exact
from hybrid_oc.errors import ConfigError
from hybrid_oc.expoly import Basis
from hybrid_oc.metrics import arc_metrics, metric_times
from tests.test_exact_kernels import CASES


def _arcs():
    for name in ("ex1-setc-a1", "ex1-petc-0.3-18", "ex2-petc-0.3-18"):
        yield name, hybrid_oc.simulate(name, engine="exact", horizon=10.0)
    for name in ("tree-petc-max", "tree-petc-mirror", "ws-petc-distinct-rates", "ws-petc-constant-command"):
        net, command, law = CASES[name]()
        aut = HybridAutomaton(net, command, law, 0.05)
        x0 = np.random.default_rng(11).uniform(-1, 1, net.n)
        yield name, simulate_exact(aut, x0, 3.0)


ARCS = dict(_arcs())


def _abs_u(ev, t):
    """``|u_i(t_k)|`` per time from ``control_stats`` (one time per call), shape (K, n)."""
    return np.array([ev.control_stats(np.array([tk]), np.zeros(0), np.zeros(0))[1] for tk in t])


def _abs_u_both_sides(ev, t):
    """``max(|u_i(t_k)|, |u_i(t_k^-)|)`` per time from ``control_stats``, shape (K, n)."""
    return np.array([ev.control_stats(np.array([tk]), np.zeros(0), np.array([tk]))[2] for tk in t])


@pytest.mark.parametrize("name", sorted(ARCS))
def test_u_from_the_records_is_control_signal_of_the_weights(name):
    arc = ARCS[name]
    ev = arc.trajectory.evaluator()
    t = np.sort(np.random.default_rng(0).uniform(0.0, float(arc.t_final), 150))
    u = arc.u(t)
    scale = max(1.0, float(np.max(np.abs(u))))
    np.testing.assert_allclose(_abs_u(ev, t), np.abs(u), rtol=0, atol=1e-13 * scale)
    jt = np.unique(arc.jump_times)[:150]
    both = np.maximum(np.abs(arc.u(jt)), np.abs(arc.u_left(jt)))
    np.testing.assert_allclose(_abs_u_both_sides(ev, jt), both, rtol=0, atol=1e-13 * scale)
    # the left limits matter: the value alone misses some of them
    assert np.any(_abs_u(ev, jt) < both - 1e-9 * scale)


@pytest.mark.parametrize("name", sorted(ARCS))
def test_metrics_from_the_records_equal_the_generic_pass(name):
    arc = ARCS[name]
    m, g = arc_metrics(arc), arc_metrics(arc, closed_forms=False)
    # rmse and the counts come from the same grid pass either way; the records change
    # how u is evaluated: effort and the peaks
    assert m.effort == pytest.approx(g.effort, rel=1e-12)
    assert m.peak_u == pytest.approx(g.peak_u, rel=1e-13)
    assert m.peak_u_dense == pytest.approx(g.peak_u_dense, rel=1e-13)


def _same_instant_times(arc):
    _, time, _, offsets = arc.trajectory.node_log.arrays()
    n = arc.network.n
    return np.unique([time[r] for i in range(n) for r in range(offsets[i] + 1, offsets[i + 1]) if time[r] == time[r - 1]])


def test_kinks():
    """Remark 4 kinks re-anchor a node between jumps (a record where u is continuous)."""
    from tests.test_exact_engine import OFFSETS

    sc = hybrid_oc.get_scenario("ex1-petc-0.2-3")
    arc = simulate_exact(sc.automaton(), sc.x0 + OFFSETS[: sc.x0.size], 10.5)
    assert arc.stats["kinks"] > 0
    m, g = arc_metrics(arc), arc_metrics(arc, closed_forms=False)
    assert m.effort == pytest.approx(g.effort, rel=1e-12)
    assert m.peak_u_dense == pytest.approx(g.peak_u_dense, rel=1e-13)
    kt = arc.trajectory.ops[arc.trajectory.ops[:, 1] == 1, 0]
    np.testing.assert_allclose(_abs_u(arc.trajectory.evaluator(), kt), np.abs(arc.u(kt)), rtol=0, atol=1e-12)


def test_same_instant_records():
    """A cascade of the relative rule re-anchors a node several times at one instant: the
    left limit there is the record before them all, the value the last of them."""
    arc = hybrid_oc.simulate("ex1-petc-0.3-18", engine="exact", horizon=5.0, trigger="relative")
    at = np.intersect1d(_same_instant_times(arc), np.unique(arc.jump_times))
    assert at.size >= 1  # the accumulation instant of the Zeno run
    ev = arc.trajectory.evaluator()
    scale = max(1.0, float(np.max(np.abs(arc.u(at)))))
    np.testing.assert_allclose(_abs_u(ev, at), np.abs(arc.u(at)), rtol=0, atol=1e-12 * scale)
    both = np.maximum(np.abs(arc.u(at)), np.abs(arc.u_left(at)))
    np.testing.assert_allclose(_abs_u_both_sides(ev, at), both, rtol=0, atol=1e-12 * scale)
    m, g = arc_metrics(arc), arc_metrics(arc, closed_forms=False)
    assert m.effort == pytest.approx(g.effort, rel=1e-11)
    assert m.peak_u_dense == pytest.approx(g.peak_u_dense, rel=1e-12)


def test_control_stats_refuses_bad_times():
    ev = ARCS["ex1-setc-a1"].trajectory.evaluator()
    t = np.array([0.0, 2.0, 1.0])
    ok = np.sort(t)
    with pytest.raises(ConfigError, match="`tg` must be a sorted"):
        ev.control_stats(t, ok, ok)
    with pytest.raises(ConfigError, match="`tf` must be a sorted"):
        ev.control_stats(ok, t, ok)
    with pytest.raises(ConfigError, match="`t_left` must be a sorted"):
        ev.control_stats(ok, ok, t)
    with pytest.raises(ConfigError, match="`t_left` must lie in the arc's time span"):
        ev.control_stats(ok, ok, np.array([1e6]))


def _brute(tg, tf, t_left, offsets, rtime, rows, basis):
    """Every value evaluated (``Basis.values``), for the kernel's sums and peaks."""
    n = offsets.size - 1
    sq, pk, pa = np.zeros(n), np.zeros(n), np.zeros(n)
    for i in range(n):
        lo, hi = offsets[i], offsets[i + 1]
        t_i, r_i = rtime[lo:hi], rows[lo:hi, 1:]

        def val(t, left=False, t_i=t_i, r_i=r_i):
            k = np.maximum(np.searchsorted(t_i, t, side="left" if left else "right") - 1, 0)
            return np.einsum("kb,kb->k", r_i[k], basis.values(t - t_i[k]))

        g = val(tg)
        sq[i], pk[i] = np.sum(g**2), np.max(np.abs(g))
        own = t_left[np.isin(t_left, t_i)]
        pa[i] = max(pk[i], np.max(np.abs(val(tf)), initial=0.0), np.max(np.abs(val(own, True)), initial=0.0))
    return sq, pk, pa


def test_kernel_against_every_value_evaluated():
    """Random records (several at one instant too): the bounds skip intervals without
    changing the peaks."""
    from hybrid_oc.closedform.log_kernels import log_square_peak, rate_groups

    rng = np.random.default_rng(5)
    b = Basis([(0.0, 0), (4.0, 0), (4.0, 1), (4.0, 2), (500.0, 0), (500.0, 1), (504.0, 0)])
    rates, hcol = rate_groups(b)
    n, T = 7, 3.0
    times, rows, offsets = [], [], [0]
    for _ in range(n):
        k = rng.integers(1, 40)
        tt = np.concatenate([[0.0], np.sort(rng.uniform(0, T, k))])
        tt[5:7] = tt[5] if tt.size > 7 else tt[5:7]  # two records at one instant
        times.append(tt)
        rows.append(np.column_stack([np.zeros(tt.size), rng.normal(0, 1, (tt.size, b.nb)) * 10.0 ** rng.integers(-3, 2, (tt.size, b.nb))]))
        offsets.append(offsets[-1] + tt.size)
    rtime, rows, offsets = np.concatenate(times), np.concatenate(rows), np.array(offsets)
    tg = np.linspace(0, T, 301)
    tf = np.sort(np.setdiff1d(np.linspace(0, T, 1201), tg))
    t_left = np.unique(np.concatenate([rng.choice(rtime, 30), rng.uniform(0, T, 10)]))
    tf = np.union1d(tf, t_left)
    out = np.empty(n), np.empty(n), np.empty(n)
    log_square_peak(tg, tf, t_left, offsets, rtime, rows, 1, rates, hcol, *out)
    ref = _brute(tg, tf, t_left, offsets, rtime, rows, b)
    for got, want in zip(out, ref, strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=0)


def test_blown_up_records_give_a_note_not_a_number():
    from hybrid_oc.closedform.log_kernels import log_square_peak, rate_groups

    b = Basis([(0.0, 0), (4.0, 0), (4.0, 1)])
    rates, hcol = rate_groups(b)
    offsets = np.array([0, 1, 2, 3, 3])
    rtime = np.zeros(3)
    rows = np.array([[0.0, 1.0, 2.0, 3.0], [0.0, np.nan, 0.0, 0.0], [0.0, 1e200, 0.0, 0.0]])
    t = np.linspace(0.0, 1.0, 11)
    sq, peak, peak_all = np.empty(4), np.empty(4), np.empty(4)
    log_square_peak(t, t + 0.05, np.zeros(0), offsets, rtime, rows, 1, rates, hcol, sq, peak, peak_all)
    assert np.isfinite(sq[0]) and np.isfinite(peak[0])
    assert np.isnan(sq[1]) and np.isnan(peak[1]) and np.isnan(peak_all[1])
    assert sq[2] == np.inf and peak[2] == 1e200  # an overflowing square is inf, not NaN
    assert np.isnan(sq[3]) and np.isnan(peak_all[3])  # no records


def test_metric_times_is_the_union_of_the_grids_and_the_jumps():
    for T, Ts in ((5.0, 1e-3), (4.99937, 7e-3), (2.0004, 0.0125)):
        jt = np.array([0.5, 1.0, 1.0, 1.0 + 1e-12, T])
        tk, times, on_grid, at_jump = metric_times(T, Ts, jt)
        fine = np.linspace(0.0, T, 4 * tk.size + 1)
        ref = np.union1d(np.union1d(tk, fine), jt)
        np.testing.assert_array_equal(times, ref)
        np.testing.assert_array_equal(on_grid, np.isin(ref, tk))
        np.testing.assert_array_equal(at_jump, np.isin(ref, jt))


def test_an_arc_without_trajectory_gets_a_note():
    arc = hybrid_oc.simulate("ex1-setc-a1", engine="continuous", horizon=2.0, store=False)
    m = arc.metrics()
    assert np.isnan(m.rmse) and np.isfinite(m.rmse_exact) and m.events > 0 and "store=False" in m.note


def test_replayed_arc_takes_the_generic_pass():
    net, command, law = CASES["tree-petc-max"]()
    aut = HybridAutomaton(net, command, law, 0.05)
    x0 = np.random.default_rng(3).uniform(-1, 1, net.n)
    logs = simulate_exact(aut, x0, 2.0)
    replay = simulate_exact(aut, x0, 2.0, options=ExactOptions(history=False))
    assert replay.trajectory.evaluator().control_stats(np.zeros(1), np.zeros(0), np.zeros(0)) is None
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
    metrics_vs_simulation.main(
        ["--reps", "1", "--configs", "ex1-setc-a1,ex2-petc-0.3-18", "--ws-n", "300", "--ws-T", "1", "--out", str(out)]
    )
    first = out.read_text().split("The same configurations")[0]
    rows = [line for line in first.splitlines() if line.startswith("| ex")]
    assert len(rows) == 2
    assert all(line.rstrip().endswith("| True |") for line in rows), rows
    assert "n = 300" in out.read_text()


def _single_values(tg, offsets, rtime, rows, rates, hcol):
    """|f| at each time alone (grid values are never skipped), per item: shape (K, items)."""
    from hybrid_oc.closedform.log_kernels import log_square_peak

    n = offsets.size - 1
    out = []
    for t in tg:
        sq, pk, pa = np.empty(n), np.empty(n), np.empty(n)
        log_square_peak(np.array([t]), np.zeros(0), np.zeros(0), offsets, rtime, rows, 1, rates, hcol, sq, pk, pa)
        out.append(pk)
    return np.array(out)


def test_the_block_skip_allows_for_rounding_under_cancellation():
    """f = C (1 - e^{-1e-12 s}) with C = 1e12: the computed values step by an ulp of C
    (1.2e-4) although f moves by 1e-7 over the block; a peak inside such a step must not
    let the block be skipped."""
    from hybrid_oc.closedform.log_kernels import log_square_peak, rate_groups

    b = Basis([(0.0, 0), (1e-12, 0)])
    rates, hcol = rate_groups(b)
    rtime, offsets = np.array([0.0, 1.0]), np.array([0, 2])
    rows = np.array([[0.0, 0.0, 0.0], [0.0, 1e12, -1e12]])

    def f(t):
        return _single_values([t], offsets, rtime, rows, rates, hcol)[0, 0]

    lo, hi = 2.0, 2.001
    v0 = f(lo)
    while hi - lo > 1e-12:  # the instant where the computed value steps
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) == v0 else (lo, mid)
    rows[0, 1] = 0.5 * (f(lo) + f(hi))  # the grid peak, inside the step
    tf = np.linspace(lo - 5e-8, lo + 5e-8, 16)
    tg = np.array([0.0, 0.5])
    sq, pk, pa = np.empty(1), np.empty(1), np.empty(1)
    log_square_peak(tg, tf, np.zeros(0), offsets, rtime, rows, 1, rates, hcol, sq, pk, pa)
    want = max(pk[0], float(np.max(_single_values(tf, offsets, rtime, rows, rates, hcol))))
    assert pa[0] == want and want > pk[0]


def test_nothing_is_skipped_once_the_peak_is_not_finite():
    """An inf peak from the grid, then a NaN value (inf * 0) elsewhere: NaN comes out."""
    from hybrid_oc.closedform.log_kernels import log_square_peak, rate_groups

    b = Basis([(0.0, 0), (0.0, 1)])
    rates, hcol = rate_groups(b)
    rtime, offsets = np.array([0.0, 1.0]), np.array([0, 2])
    rows = np.array([[0.0, 1e308, 1e308], [0.0, 0.0, np.inf]])
    sq, pk, pa = np.empty(1), np.empty(1), np.empty(1)
    log_square_peak(np.array([0.0, 0.9]), np.array([1.0, 1.5]), np.zeros(0), offsets, rtime, rows, 1, rates, hcol, sq, pk, pa)
    assert pk[0] == np.inf and np.isnan(pa[0])


def test_times_before_the_first_instant_take_the_first_record():
    """A first group of two records at 0.5: before it the first record (7), at it the last
    (1), and its left limit the first (7), so the three agree."""
    from hybrid_oc.closedform.log_kernels import log_square_peak, rate_groups

    b = Basis([(0.0, 0)])
    rates, hcol = rate_groups(b)
    rtime, offsets = np.array([0.5, 0.5, 1.0]), np.array([0, 3])
    rows = np.array([[0.0, 7.0], [0.0, 1.0], [0.0, 2.0]])
    sq, pk, pa = np.empty(1), np.empty(1), np.empty(1)
    log_square_peak(np.array([0.0, 0.6]), np.array([0.1]), np.zeros(0), offsets, rtime, rows, 1, rates, hcol, sq, pk, pa)
    assert sq[0] == 49.0 + 1.0 and pk[0] == 7.0 and pa[0] == 7.0
    log_square_peak(np.array([0.6]), np.zeros(0), np.array([0.5]), offsets, rtime, rows, 1, rates, hcol, sq, pk, pa)
    assert pk[0] == 1.0 and pa[0] == 7.0
