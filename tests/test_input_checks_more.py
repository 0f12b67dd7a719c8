"""More input checks: every trajectory kind's arrays in an arc file are checked against
each other and the metadata, numpy scalars are real numbers, and an ``x0`` longer than the
network says so.

Each tampered file keeps every other array and the metadata unchanged (the reviewer's
recipe: ``np.load``, change one array, ``np.savez``), and the load must refuse it with a
:class:`~hybrid_oc.errors.ConfigError` naming the file, the array and the shapes; the
untampered files must load and evaluate bit for bit as the arcs that wrote them.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import scipy.integrate

import hybrid_oc as hoc
from hybrid_oc.errors import ConfigError, ScenarioError
from hybrid_oc.scenarios import scenario_from_dict
from hybrid_oc.trajectories import (
    ClosedWeightTrajectory,
    ExactTrajectory,
    GridTrajectory,
    StepTrajectory,
)


# ----------------------------------------------------------------------------- arcs
def _step_arc(base: hoc.HybridArc, method: str) -> hoc.HybridArc:
    """An arc whose trajectory is a plain :class:`StepTrajectory` of the whole state (no
    engine writes one any more; files of that kind still load): ``method``'s step
    interpolants of ``y' = -y / 2`` from the state at 0, on ``base``'s metadata."""
    size, T = base.automaton.size, base.t_final
    y0 = base.state(0.0)[0]
    solver = getattr(scipy.integrate, method)(lambda t, y: -0.5 * y, 0.0, y0, T, max_step=T / 20)
    traj = StepTrajectory(size)
    while solver.status == "running":
        solver.step()
        traj.append(solver.dense_output(), solver.t)
    assert traj.n_steps > 3
    return dataclasses.replace(base, trajectory=traj, options={**base.options, "method": method})


@pytest.fixture(scope="module")
def arcs(tmp_path_factory):
    """``{label: (arc, path)}`` for every trajectory kind (and both interpolant families)."""
    d = tmp_path_factory.mktemp("kinds")
    cw = hoc.simulate("ex1-petc-0.3-18", engine="continuous", horizon=3.0)
    made = {
        "closed_weights": cw,
        "closed_weights_rk23": hoc.simulate("ex1-setc-a1", engine="continuous", horizon=2.0, method="RK23"),
        "steps_dop853": _step_arc(cw, "DOP853"),
        "steps_rk45": _step_arc(cw, "RK45"),
        "grid": hoc.simulate("ex1-petc-0.3-18", engine="sampled", horizon=2.0),
        "exact": hoc.simulate("ex1-petc-0.3-18", engine="exact", horizon=3.0),
        "exact_setc": hoc.simulate("ex1-setc-a1", engine="exact", horizon=3.0),
        "exact_nolog": hoc.simulate(
            "ex1-petc-0.2-3", engine="exact", horizon=15.0, history=False, compiled=False
        ),
    }
    return {k: (arc, arc.save(d / f"{k}.npz")) for k, arc in made.items()}


KINDS = {
    "closed_weights": ClosedWeightTrajectory,
    "closed_weights_rk23": ClosedWeightTrajectory,
    "steps_dop853": StepTrajectory,
    "steps_rk45": StepTrajectory,
    "grid": GridTrajectory,
    "exact": ExactTrajectory,
    "exact_setc": ExactTrajectory,
    "exact_nolog": ExactTrajectory,
}


def _arrays(path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def _tamper(path, dst, change) -> None:
    """``dst``: the arrays of ``path`` with ``change(arrays)`` applied, metadata untouched."""
    arrs = _arrays(path)
    change(arrs)
    np.savez(dst, **arrs)


@pytest.mark.parametrize("label", list(KINDS))
def test_untampered_files_load_and_evaluate_bit_identically(arcs, label, tmp_path):
    arc, path = arcs[label]
    assert type(arc.trajectory) is KINDS[label]
    if label == "exact_nolog":
        assert not arc.trajectory.has_logs and 1.0 in arc.trajectory.ops[:, 1]  # kinks replayed too
    if label == "exact":
        assert arc.trajectory.has_logs
    t = np.linspace(0.0, arc.t_final, 777)
    for src in (path, _rewritten(path, tmp_path)):  # also through np.savez, as the tampering does
        back = hoc.HybridArc.load(src)
        assert type(back.trajectory) is KINDS[label]
        assert np.array_equal(back.state(t), arc.state(t))
        assert np.array_equal(back.x(t), arc.x(t))
        assert np.array_equal(back.weights(t), arc.weights(t))


def _rewritten(path, tmp_path):
    dst = tmp_path / "same.npz"
    _tamper(path, dst, lambda a: None)
    return dst


def _cut_coef_rows(a):  # the reviewer's case: DOP853's 7 coefficient rows cut to 3
    a["traj_coef"] = a["traj_coef"][:, :3, :]


def _set(key, fn):
    def change(a):
        a[key] = fn(a[key])

    return change


def _open_gap_before_step_1(a):  # step 1 starts halfway into itself: still sorted
    t0 = a["traj_t0"].copy()
    t0[1] = (t0[1] + a["traj_t1"][1]) / 2
    a["traj_t0"] = t0


def _drop_records_of(prefix, item):
    def change(a):
        keep = a[f"{prefix}_item"] != item
        for s in ("item", "time", "rows"):
            a[f"{prefix}_{s}"] = a[f"{prefix}_{s}"][keep]

    return change


def _swap_first_two_times_of_item0(prefix):
    def change(a):
        t = a[f"{prefix}_time"].copy()
        assert a[f"{prefix}_item"][1] == a[f"{prefix}_item"][0] == 0 and t[1] > t[0]
        t[0], t[1] = t[1], t[0]
        a[f"{prefix}_time"] = t

    return change


def _ops_change(fn):
    def change(a):
        ops = a["traj_exact_ops"].copy()
        a["traj_exact_ops"] = fn(ops)

    return change


def _renumber_jump(ops):
    j = np.flatnonzero(ops[:, 1] == 0)
    ops[j[1], 2] = 5
    return ops


def _unsort_ops(ops):
    ops[[0, 1]] = ops[[1, 0]]
    return ops


def _move_first_jump(ops):  # earlier than its events, the log still sorted
    j = int(np.flatnonzero(ops[:, 1] == 0)[0])
    ops[j, 0] = ((ops[j - 1, 0] if j else 0.0) + ops[j, 0]) / 2
    return ops


def _drop_last_jump(ops):
    return np.delete(ops, np.flatnonzero(ops[:, 1] == 0)[-1], axis=0)


def _bad_kind(ops):
    ops[0, 1] = 7
    return ops


def _kink_out_of_range(ops):
    k = np.flatnonzero(ops[:, 1] == 1)[0]
    ops[k, 2] = 4
    return ops


def _nan_at(key, i):
    def fn(v):
        v = v.astype(float).copy()
        v.reshape(-1)[i] = np.nan
        return v

    return _set(key, fn)


TAMPERED = [
    # steps + closed weights (continuous engine, DOP853)
    ("closed_weights", "coef-rows-cut", _cut_coef_rows,
     r"'traj_coef' has shape \(\d+, 3, 4\), expected \(\d+, 7, 4\) \(\d+ steps x 7 coefficient rows of DOP853"),
    ("closed_weights", "coef-one-step-short", _set("traj_coef", lambda v: v[:-1]), r"'traj_coef' has shape"),
    ("closed_weights", "coef-complex", _set("traj_coef", lambda v: v.astype(complex)),
     r"'traj_coef' has dtype complex128"),
    ("closed_weights", "y-rows", _set("traj_y", lambda v: v[:, :3]), r"'traj_y' has shape \(\d+, 3\), expected \(\d+, 4\)"),
    ("closed_weights", "t1-short", _set("traj_t1", lambda v: v[:-1]), r"'traj_t1' has shape"),
    ("closed_weights", "h-2d", _set("traj_h", lambda v: v[:, None]), r"'traj_h' has shape"),
    ("closed_weights", "t0-missing", lambda a: a.pop("traj_t0"), r"array 'traj_t0' is missing"),
    ("closed_weights", "family", _set("traj_family", lambda v: np.asarray("rk")), r"traj_family is 'rk'.*DOP853"),
    ("closed_weights", "family-unknown", _set("traj_family", lambda v: np.asarray("euler")), r"traj_family is 'euler'"),
    ("closed_weights", "steps-gap", _open_gap_before_step_1, r"the steps are not contiguous \(traj_t0\[1\]"),
    ("closed_weights", "t1-nan", _nan_at("traj_t1", 3), r"traj_t1 holds a time that is not finite"),
    ("closed_weights", "h-short", _set("traj_h", lambda v: v * 0.5), r"traj_h\[\d+\] = .* step length"),
    ("closed_weights", "steps-end-early", lambda a: [a.__setitem__(k, a[k][:-1]) for k in
     ("traj_t0", "traj_t1", "traj_h", "traj_y", "traj_coef")], r"traj_t1 must reach t_final"),
    ("closed_weights", "anchor-start", _set("traj_anchor_t", lambda v: np.concatenate([[v[1] / 2], v[1:]])),
     r"traj_anchor_t must start where the steps do, at 0.0"),
    ("closed_weights", "anchor-coef", _set("traj_anchor_coef", lambda v: v[..., :2]), r"traj_anchor_coef"),
    # RK23 stores 3 coefficients per row, Q of shape (rows, 3)
    ("closed_weights_rk23", "coef-count", _set("traj_coef", lambda v: np.concatenate([v, v[..., :1]], axis=2)),
     r"'traj_coef' has shape \(\d+, 4, 4\), expected \(\d+, 4, 3\) .*3 coefficients of RK23"),
    ("closed_weights_rk23", "family", _set("traj_family", lambda v: np.asarray("dop853")), r"traj_family is 'dop853'"),
    # plain steps of the whole state (n + 3 m = 22 rows)
    ("steps_dop853", "coef-rows", _set("traj_coef", lambda v: v[:, :, :4]),
     r"'traj_coef' has shape \(\d+, 7, 4\), expected \(\d+, 7, 22\)"),
    ("steps_dop853", "coef-count", _set("traj_coef", lambda v: v[:, :6]), r"'traj_coef' has shape \(\d+, 6, 22\)"),
    ("steps_dop853", "y-rows", _set("traj_y", lambda v: v[:, :4]), r"'traj_y' has shape \(\d+, 4\), expected \(\d+, 22\)"),
    ("steps_rk45", "coef-count", _set("traj_coef", lambda v: v[..., :3]),
     r"'traj_coef' has shape \(\d+, 22, 3\), expected \(\d+, 22, 4\) .*RK45"),
    ("steps_rk45", "coef-transposed", _set("traj_coef", lambda v: np.swapaxes(v, 1, 2)), r"'traj_coef' has shape"),
    # sampled grid
    ("grid", "y-samples", _set("traj_grid_y", lambda v: v[:-1]), r"'traj_grid_y' has shape \(2000, 22\), expected \(2001, 22\)"),
    ("grid", "y-rows", _set("traj_grid_y", lambda v: v[:, :4]), r"'traj_grid_y' has shape \(2001, 4\), expected \(2001, 22\)"),
    ("grid", "t-repeated", _set("traj_grid_t", lambda v: np.concatenate([v[:1], v[:-1]])),
     r"traj_grid_t is not strictly increasing \(traj_grid_t\[1\] = 0.0 after 0.0\)"),
    ("grid", "t-nan", _nan_at("traj_grid_t", 10), r"traj_grid_t holds a time that is not finite \(traj_grid_t\[10\] = nan\)"),
    ("grid", "t-short", _set("traj_grid_t", lambda v: v[:-1]), r"'traj_grid_y' has shape \(2001, 22\), expected \(2000, 22\)"),
    ("grid", "t-scaled", _set("traj_grid_t", lambda v: v * 0.5), r"traj_grid_t must run from 0 to t_final = 2.0"),
    ("grid", "t-strings", _set("traj_grid_t", lambda v: v.astype(str)), r"'traj_grid_t' has dtype <U"),
    # exact engine: anchor logs
    ("exact", "node-width", _set("traj_exact_node_rows", lambda v: v[:, :-1]),
     r"'traj_exact_node_rows' has shape \(\d+, 12\), expected \(\d+, 13\) \(\d+ records x 1 \+ 12 u-basis"),
    ("exact", "edge-width", _set("traj_exact_edge_rows", lambda v: np.concatenate([v, v[:, :3]], axis=1)),
     r"'traj_exact_edge_rows' has shape \(\d+, 15\), expected \(\d+, 12\) \(\d+ records x 3 x 4 weight-basis"),
    ("exact", "node-time-short", _set("traj_exact_node_time", lambda v: v[:-1]), r"'traj_exact_node_time' has shape"),
    ("exact", "node-item-range", _set("traj_exact_node_item", lambda v: np.where(v == 3, 4, v)),
     r"traj_exact_node_item must hold nodes 0..3 \(got 0..4\)"),
    ("exact", "edge-item-float", _set("traj_exact_edge_item", lambda v: v.astype(float)),
     r"'traj_exact_edge_item' has dtype float64, expected integers"),
    ("exact", "node-item-unsorted", _set("traj_exact_node_item", lambda v: v[::-1].copy()), r"traj_exact_node_item is not sorted"),
    ("exact", "node-time-unsorted", _swap_first_two_times_of_item0("traj_exact_node"),
     r"traj_exact_node_time is not sorted for node 0"),
    ("exact", "node-time-nan", _nan_at("traj_exact_node_time", 5), r"traj_exact_node_time holds a time that is not finite"),
    ("exact", "node-time-late", _set("traj_exact_node_time", lambda v: v + 10.0), r"traj_exact_node_time runs outside \[0, t_final"),
    ("exact", "edge-missing", _drop_records_of("traj_exact_edge", 2), r"traj_exact_edge_item has no record of edge\(s\) \[2\]"),
    ("exact", "node-no-start", _set("traj_exact_node_time", lambda v: np.where(v == 0, 1e-3, v)),
     r"first record of node 0 is at t = 0.001, expected 0"),
    ("exact", "logs-incomplete", lambda a: a.pop("traj_exact_edge_rows"), r"anchor logs are incomplete.*traj_exact_edge_rows"),
    ("exact", "ops-width", _ops_change(lambda o: o[:, :2]), r"'traj_exact_ops' has shape \(\d+, 2\), expected \(K, 3\)"),
    ("exact_setc", "node-width", _set("traj_exact_node_rows", lambda v: np.concatenate([v, v], axis=1)),
     r"'traj_exact_node_rows' has shape \(\d+, 10\), expected \(\d+, 5\)"),
    ("exact_setc", "edge-width", _set("traj_exact_edge_rows", lambda v: v[:, :1]),
     r"'traj_exact_edge_rows' has shape \(\d+, 1\), expected \(\d+, 3\)"),
    # exact engine: operation log (replayed without the anchor logs)
    ("exact_nolog", "ops-jump-renumbered", _ops_change(_renumber_jump), r"traj_exact_ops holds \d+ jumps"),
    ("exact_nolog", "ops-jump-dropped", _ops_change(_drop_last_jump),
     r"traj_exact_ops holds \d+ jumps .*expected the \d+ jumps"),
    ("exact_nolog", "ops-unsorted", _ops_change(_unsort_ops), r"traj_exact_ops\[:, 0\] is not sorted"),
    ("exact_nolog", "ops-kind", _ops_change(_bad_kind), r"traj_exact_ops row 0 has kind 7.0"),
    ("exact_nolog", "ops-kink-node", _ops_change(_kink_out_of_range), r"kink of a node outside 0..3"),
    ("exact_nolog", "ops-jump-time", _ops_change(_move_first_jump), r"traj_exact_ops jump 0 is at t = .*, its events at"),
    ("exact_nolog", "opts-not-object", _set("traj_exact_opts", lambda v: np.asarray("[1, 2]")), r"traj_exact_opts"),
    # the event table and the metadata's integrals
    ("grid", "ev-node-float", _set("ev_node", lambda v: v.astype(float)), r"'ev_node' has dtype float64, expected integers"),
    ("exact", "ev-time-2d", lambda a: [a.__setitem__(k, a[k][:, None]) for k in
     ("ev_time", "ev_node", "ev_jump", "ev_slope", "ev_x")], r"ev_time has shape \(\d+, 1\), expected \(K,\)"),
    ("exact", "integrals", lambda a: a.__setitem__("metadata", np.asarray(json.dumps(
        {**json.loads(str(a["metadata"])), "integrals": {"sq_err": [0.0, 1.0], "effort": 0.1}}))),
     r"integrals.sq_err has shape \(2,\), expected \(4,\)"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("label", "change", "match"), [c[:1] + c[2:] for c in TAMPERED], ids=[f"{c[0]}-{c[1]}" for c in TAMPERED]
)
def test_tampered_arc_files_are_refused_naming_the_array(arcs, tmp_path, label, change, match):
    _, path = arcs[label]
    bad = tmp_path / "bad.npz"
    _tamper(path, bad, change)
    with pytest.raises(ConfigError, match=match) as info:
        hoc.HybridArc.load(bad)
    assert str(info.value).startswith(f"`path` {str(bad)!r} is not a valid hybrid-oc arc file: ")


def test_the_reviewers_cut_coefficients_were_wrong_and_are_now_refused(arcs, tmp_path):
    """The reported case, on a full 40 s run: DOP853's coefficients cut from (S, 7, 4) to
    (S, 3, 4) evaluated ``x`` off by about 1e-6 when the file was accepted."""
    arc = hoc.simulate("ex1-petc-0.3-18", engine="continuous")
    path = arc.save(tmp_path / "a.npz")
    S = arc.trajectory.n_steps
    bad = tmp_path / "cut.npz"
    _tamper(path, bad, _cut_coef_rows)
    with pytest.raises(ConfigError, match=rf"'traj_coef' has shape \({S}, 3, 4\), expected \({S}, 7, 4\)"):
        hoc.HybridArc.load(bad)
    t = np.linspace(0.0, 40.0, 4001)
    assert np.array_equal(hoc.HybridArc.load(path).x(t), arc.x(t))


# ----------------------------------------------------------------------------- numpy scalars
@pytest.mark.parametrize(
    ("kw", "plain"),
    [
        ({"delta": np.float32(0.05)}, {"delta": float(np.float32(0.05))}),
        ({"horizon": np.int64(1)}, {"horizon": 1.0}),
        ({"horizon": np.float32(1.5), "delta": np.float64(0.05)}, {"horizon": 1.5, "delta": 0.05}),
        ({"delta": np.int8(1), "horizon": np.uint16(2)}, {"delta": 1.0, "horizon": 2.0}),
    ],
)
def test_numpy_scalars_are_real_numbers(kw, plain):
    arc = hoc.simulate("example1", **{"horizon": 1.0, **kw})
    ref = hoc.simulate("example1", **{"horizon": 1.0, **plain})
    assert type(arc.horizon) is float and type(arc.delta) is float
    assert arc.horizon == ref.horizon and arc.delta == ref.delta
    assert np.array_equal(arc.events.time, ref.events.time) and len(arc.events) > 0


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"delta": np.float64("nan")}, "`delta` must be > 0 and finite (got np.float64(nan))"),
        ({"horizon": np.float32("inf")}, "`horizon` must be > 0 and finite (got np.float32(inf))"),
        ({"horizon": np.int64(0)}, "`horizon` must be > 0 and finite (got np.int64(0))"),
        ({"delta": np.float32(-0.05)}, "`delta` must be > 0 and finite (got np.float32(-0.05))"),
        ({"delta": np.bool_(True)}, "`delta` must be a real number > 0 (got np.True_)"),
        ({"delta": True}, "`delta` must be a real number > 0 (got True)"),
        ({"horizon": "1.0"}, "`horizon` must be a real number > 0 (got '1.0')"),
        ({"delta": np.array([0.05])}, "`delta` must be a real number > 0 (got array([0.05]))"),
    ],
)
def test_bad_delta_and_horizon_are_still_refused(kw, message):
    with pytest.raises(ConfigError) as info:
        hoc.simulate("example1", **kw)
    assert str(info.value) == message + "."


def test_numpy_scalars_in_a_scenario_built_directly():
    base = hoc.get_scenario("example1")
    sc = dataclasses.replace(base, delta=np.float32(0.05), horizon=np.int64(2))
    assert sc.delta == float(np.float32(0.05)) and sc.horizon == 2.0


# ----------------------------------------------------------------------------- x0 vs network
_TOML = """
x0 = {x0}

[network]
edges = [[1, 2], [2, 3], [3, 4]]
leaders = [1]
one_based = true
{extra}
"""


@pytest.mark.parametrize(
    ("x0", "extra", "message"),
    [
        (
            [0.6, -0.4, 0.2, -0.8, 0.1],
            "",
            "`x0` has 5 entries for a network of 4 nodes (from `network.edges`, whose largest node "
            "label is 4); give one initial state per node, or add edges for node(s) [5]",
        ),
        ([0.6, -0.4, 0.2], "", "`x0` has 3 entries for a network of 4 nodes (from `network.edges`"),
        ([0.6, -0.4, 0.2, -0.8, 0.1, 0.3], "", "add edges for node(s) [5, 6]"),
        (
            [0.6, -0.4, 0.2, -0.8, 0.1],
            "n = 4",
            "`x0` has 5 entries for a network of 4 nodes (from `network.n`)",
        ),
    ],
)
def test_x0_longer_or_shorter_than_the_network_says_so(tmp_path, x0, extra, message):
    path = tmp_path / "s.toml"
    path.write_text(_TOML.format(x0=x0, extra=extra))
    with pytest.raises(ScenarioError) as info:
        hoc.load_scenario(path)
    text = str(info.value)
    assert text.startswith(f"{path}: ") and message in text
    assert "needs at least" not in text  # not the connectivity check's count of edges


def test_x0_array_longer_than_the_network_from_a_dict():
    data = {"x0": np.array([0.1, 0.2, 0.3]), "network": {"edges": [[0, 1]], "leaders": [0]}}
    with pytest.raises(ScenarioError, match=r"`x0` has 3 entries for a network of 2 nodes"):
        scenario_from_dict(data)


def test_a_matching_x0_still_loads(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(_TOML.format(x0=[0.6, -0.4, 0.2, -0.8], extra=""))
    sc = hoc.load_scenario(path)
    assert sc.network.n == 4 and sc.x0.tolist() == [0.6, -0.4, 0.2, -0.8]


def test_metrics_and_run_specs_take_numpy_scalars():
    from hybrid_oc.sweep import RunSpec

    arc = hoc.simulate("ex1-setc-a1", engine="exact", horizon=2.0)
    assert arc.metrics(np.float64(0.002)).rmse == arc.metrics(0.002).rmse
    assert RunSpec("ex1-setc-a1", {}, Ts=np.float32(0.5)).Ts == 0.5
    with pytest.raises(ConfigError, match="`Ts` must be > 0"):
        arc.metrics(np.bool_(True))


def test_a_continuous_run_stopped_inside_a_segment_saves_and_loads(tmp_path):
    """max_wall inside a flow segment (the check every 256 steps): the arc ends where its
    stored steps end, its integrals with it, and the file loads."""
    arc = hoc.simulate("ex1-setc-a1", engine="continuous", max_step=1e-5, max_wall=0.3, horizon=5.0)
    assert arc.termination.value == "wall_time_exceeded" and 0 < arc.t_final < 5.0
    steps = arc.trajectory.steps if hasattr(arc.trajectory, "steps") else arc.trajectory
    assert steps._t1[-1] == arc.t_final
    back = hoc.HybridArc.load(arc.save(tmp_path / "a.npz"))
    t = np.linspace(0.0, arc.t_final, 7)
    np.testing.assert_array_equal(back.x(t), arc.x(t))
    assert back.t_final == arc.t_final and np.isfinite(arc.metrics().rmse_exact)


def test_older_files_with_steps_past_t_final_still_load(tmp_path):
    arc = hoc.simulate("ex1-setc-a1", engine="continuous", horizon=2.0)
    path = arc.save(tmp_path / "a.npz")
    with np.load(path) as z:
        arrs = dict(z)
    meta = json.loads(str(arrs["metadata"]))
    t_stop = float(arrs["ev_time"][-1])  # a stop after the last event, inside the last segment
    assert t_stop < 2.0 and arrs["traj_t1"][-1] == 2.0
    meta["t_final"] = t_stop  # as a run stopped inside a segment used to write it
    arrs["metadata"] = np.asarray(json.dumps(meta))
    np.savez(tmp_path / "old.npz", **arrs)
    old = hoc.HybridArc.load(tmp_path / "old.npz")
    assert old.t_final == t_stop
