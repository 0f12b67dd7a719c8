"""The near-miss check of :func:`hybrid_oc.conditioning.assess` and the pair evaluation
it runs on (``evaluate_pairs`` of every trajectory kind).

A jump changes the control signal of its broadcasting nodes and of their neighbours
only (``xs_j`` enters ``u_i`` for ``j`` adjacent to ``i``; the weight states are
continuous), so the check evaluates the guards of those neighbours at each jump
instant. The reference below is the dense formulation: every node at every jump
instant, then restricted to those neighbours.
"""

from __future__ import annotations

import numpy as np
import pytest

import hybrid_oc as hoc
from hybrid_oc.conditioning import assess, default_state_error
from hybrid_oc.errors import ConfigError


@pytest.fixture(scope="module")
def setc_a5_continuous():
    # node 3 (then node 2) rests at its threshold for seconds: near misses at the jumps
    # of its neighbours, and at the jumps of the other nodes as well
    return hoc.simulate("ex1-setc-a5", engine="continuous")


def _dense_reference(arc, safety=None):
    """Near misses from the state of every node at every jump instant (numpy only):
    ``[(event index, node, guard)]`` and the same restricted to neighbours of the
    jump's broadcasting nodes."""
    from hybrid_oc.conditioning import DEFAULT_SAFETY

    safety = DEFAULT_SAFETY if safety is None else safety
    ev = arc.events
    t, node, jump = np.asarray(ev.time), np.asarray(ev.node), np.asarray(ev.jump)
    xb = np.asarray(ev.x)
    n = arc.network.n
    err, t_res, _ = default_state_error(arc.engine, dict(arc.options), xb)
    dt = err / np.abs(np.asarray(ev.slope)) + t_res
    adj = np.zeros((n, n), bool)
    adj[arc.network.src, arc.network.dst] = True
    every, neighbours = [], []
    for j in np.unique(jump):
        ks = np.flatnonzero(jump == j)
        tj = float(t[ks[0]])
        if tj > arc.t_final:
            continue
        x = arc.x(np.array([tj]))[0]
        xs = np.asarray(arc.x0, float).copy()
        for k in np.flatnonzero(t < tj):  # broadcasts strictly before the jump
            xs[node[k]] = xb[k]
        for k in np.flatnonzero((t == tj) & (jump < j)):  # earlier jumps at the same instant
            xs[node[k]] = xb[k]
        g = np.abs(x - xs) - arc.delta
        errs = default_state_error(arc.engine, dict(arc.options), x)[0]
        for i in range(n):
            if i in node[ks] or abs(g[i]) > safety * errs[i]:
                continue
            later = np.flatnonzero((node == i) & (np.arange(t.size) > ks[-1]))
            if later.size and t[later[0]] - tj <= safety * (dt[later[0]] + np.max(dt[ks])):
                continue  # it crosses right after: a near tie, not a miss
            every.append((int(ks[0]), i, float(g[i])))
            if adj[node[ks]][:, i].any():
                neighbours.append((int(ks[0]), i, float(g[i])))
    return every, neighbours


def test_near_misses_are_the_dense_check_at_the_broadcasters_neighbours(setc_a5_continuous):
    arc = setc_a5_continuous
    every, neighbours = _dense_reference(arc)
    cond = assess(arc, max_listed=1000)
    got = [(d["events"][0], d["nodes"][0], d["guard"]) for d in cond.near_tie_list if d["kind"] == "near_miss"]
    assert cond.near_tie_kinds["near_miss"] == len(neighbours) == len(got)
    assert [g[:2] for g in got] == [r[:2] for r in neighbours]
    np.testing.assert_allclose([g[2] for g in got], [r[2] for r in neighbours], rtol=0, atol=1e-15)
    # the resting nodes also sit at their threshold at jumps of non-neighbours: those
    # instants are not special for them, and their resting episodes are the no-event
    # grazes of the scan (every episode of the dense check has one)
    assert len(every) > len(neighbours) > 0
    grazes = [g for g in cond.grazing_list if g["event"] is None]
    for k, i, _ in every:
        assert any(g["node"] == i and abs(g["time"] - arc.events.time[k]) < 1.5 for g in grazes)
    assert not cond.well_posed


def test_near_misses_without_a_trajectory_are_skipped_with_a_note():
    arc = hoc.simulate("ex1-setc-a5", engine="continuous", horizon=30.0, store=False)
    cond = assess(arc)
    assert any("near-miss check skipped" in n for n in cond.notes)
    assert cond.near_tie_kinds["near_miss"] == 0


@pytest.mark.parametrize(
    ("engine", "opts"),
    [("exact", {}), ("exact", {"history": False}), ("continuous", {}), ("sampled", {})],
    ids=["exact-logs", "exact-replay", "continuous", "sampled"],
)
def test_evaluate_pairs_is_the_dense_evaluation_bit_for_bit(engine, opts):
    arc = hoc.simulate("ex2-petc-0.3-18", engine=engine, horizon=3.0, **opts)
    tr = arc.trajectory
    rng = np.random.default_rng(7)
    P = 1500
    times = np.sort(np.concatenate([rng.uniform(0.0, 3.0, P - 500), rng.choice(np.asarray(arc.events.time), 500)]))
    for hi in (arc.network.n, tr.size):  # node rows only (the exact logs' own path), all rows
        rows = rng.integers(0, hi, P)
        got = tr.evaluate_pairs(times, rows)
        dense = tr.evaluate(times)[np.arange(P), rows]
        assert np.array_equal(got, dense)


def test_evaluate_pairs_refuses_bad_input():
    tr = hoc.simulate("ex1-setc-a1", engine="exact", horizon=1.0).trajectory
    with pytest.raises(ConfigError, match="sorted"):
        tr.evaluate_pairs([0.5, 0.2], [0, 1])
    with pytest.raises(ConfigError, match="one entry per time"):
        tr.evaluate_pairs([0.2, 0.5], [0])
    with pytest.raises(ConfigError, match="rows"):
        tr.evaluate_pairs([0.2], [tr.size])


def test_a_static_arc_without_trajectory_is_assessed_like_the_stored_one(setc_a5_continuous):
    # the near-tie slopes of a static law use its constant weights; the state scans
    # (near misses, no-event grazes) need the trajectory and say they were skipped
    lean = hoc.simulate("ex1-setc-a5", engine="continuous", store=False)
    a = assess(setc_a5_continuous, near_misses=False)
    b = assess(lean, near_misses=False)
    assert b.to_dict() == a.to_dict()


def test_a_huge_merged_jump_is_classified_in_bounded_memory(monkeypatch):
    """J nodes firing at one instant make J^2 / 2 overlapping pairs: beyond the limit the
    earliest are classified, the rest counted as unclassified, and the verdict is not
    well posed from the first event they involve (a note says so)."""
    from hybrid_oc import conditioning as C

    n = 400
    net = hoc.Network(n, [(i, i + 1) for i in range(n - 1)], leaders=[0])
    x0 = np.array([(i % 7) * 0.1 - 0.3 for i in range(n)])  # a lattice: whole groups fire together
    aut = hoc.HybridAutomaton(net, hoc.FilteredSquareWave(), hoc.OrchestratedCoupling(a_min=0.3, a_max=18.0), 0.05)
    arc = hoc.simulate_exact(aut, x0, 0.05)
    full = assess(arc)
    total = sum(full.near_tie_kinds[k] for k in ("near_tie", "merged", "benign", "cascade"))
    assert total > 5000 and "unclassified" not in full.near_tie_kinds
    monkeypatch.setattr(C, "_PAIR_LIMIT", total // 10)
    cut = assess(arc)
    kinds = cut.near_tie_kinds
    classified = sum(kinds[k] for k in ("near_tie", "merged", "benign", "cascade"))
    assert classified <= total // 10 and classified + kinds["unclassified"] == total
    assert any("unclassified" in note for note in cut.notes)
    assert not cut.well_posed and cut.first_ill_posed_event <= full.first_ill_posed_event
    # what was classified agrees with the full classification, pair for pair
    listed = {tuple(d["events"]) for d in full.near_tie_list}
    assert all(tuple(d["events"]) in listed for d in cut.near_tie_list if d["kind"] in ("merged", "near_tie"))
