"""Sweep runner: process pool, resume, per-row failures, TOML specs, a real Dask cluster.

Runs use 2 s horizons and the sampled engine (about 0.3 s each) to stay fast.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import sys
import textwrap

import numpy as np
import pytest

import hybrid_oc as hoc
from hybrid_oc.errors import ConfigError
from hybrid_oc.sweep import (
    RunSpec,
    SweepSpec,
    load_spec,
    main_sweep,
    read_table,
    run_one,
    run_sweep,
)

H = 2.0


class CountingExecutor(cf.Executor):
    """Wraps an executor and counts submitted runs."""

    def __init__(self, inner: cf.Executor) -> None:
        self.inner = inner
        self.calls = 0

    def submit(self, fn, /, *args, **kwargs):
        self.calls += 1
        return self.inner.submit(fn, *args, **kwargs)

    def shutdown(self, wait=True, *, cancel_futures=False):
        self.inner.shutdown(wait=wait, cancel_futures=cancel_futures)


def _grid_spec(**kw) -> SweepSpec:
    return SweepSpec.from_grid("ex1-setc-a1", {"a": [1.0, 3.0], "horizon": [H]}, engine="sampled", **kw)


def test_run_id_is_stable_and_parameter_sensitive():
    a = RunSpec("ex1-setc-a1", {"a": 1.0, "horizon": H}, engine="sampled")
    b = RunSpec("ex1-setc-a1", {"horizon": H, "a": 1.0}, engine="sampled", label="other label")
    c = RunSpec("ex1-setc-a1", {"a": 1.5, "horizon": H}, engine="sampled")
    assert a.run_id == b.run_id  # key order and label do not matter
    assert a.run_id != c.run_id
    # A Scenario object as base is stored as its table, so it hashes by content.
    sc = hoc.get_scenario("ex1-setc-a1")
    assert RunSpec(sc, {}).run_id == RunSpec(sc, {}).run_id


def test_process_pool_grid_matches_api(tmp_path):
    res = run_sweep(_grid_spec(), tmp_path, max_workers=2, progress=False)
    assert (res.ran, res.skipped, res.failed) == (2, 0, 0)
    rows = read_table(tmp_path / "sweep.csv")
    assert [r["p.a"] for r in rows] == [1.0, 3.0]
    for r in rows:
        m = hoc.simulate("ex1-setc-a1", engine="sampled", a=r["p.a"], horizon=H).metrics(1e-3)
        assert r["status"] == "ok" and r["termination"] == "t_reached_end"
        assert r["events"] == m.events and r["events_per_node"] == list(m.events_per_node)
        assert r["rmse"] == pytest.approx(m.rmse, rel=1e-12)
        assert r["effort_exact"] == pytest.approx(m.effort_exact, rel=1e-12)
        assert r["wall_time"] > 0


def test_resume_skips_done_rows(tmp_path):
    spec = _grid_spec()
    with cf.ThreadPoolExecutor(2) as pool:
        ex = CountingExecutor(pool)
        first = run_sweep(SweepSpec(spec.runs[:1]), tmp_path, executor=ex, progress=False)
        assert ex.calls == 1 and first.ran == 1
        second = run_sweep(spec, tmp_path, executor=ex, progress=False)
        assert ex.calls == 2  # only the new run was submitted
        assert (second.ran, second.skipped) == (1, 1)
        third = run_sweep(spec, tmp_path, executor=ex, progress=False)
        assert ex.calls == 2 and third.ran == 0
    with (tmp_path / "sweep.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 2  # one row per run


def test_failing_row_is_recorded_and_others_succeed(tmp_path):
    spec = SweepSpec.from_grid("ex1-setc-a1", {"a": [1.0, -2.0, 2.0], "horizon": [H]}, engine="sampled")
    # By default the whole spec is validated first: nothing runs, the error names the key.
    with pytest.raises(ConfigError, match=r"run 2 of 3.*`a` must be > 0"):
        run_sweep(spec, tmp_path, max_workers=2, progress=False)
    assert not (tmp_path / "sweep.csv").exists()
    res = run_sweep(spec, tmp_path, max_workers=2, progress=False, validate=False)
    status = {r["p.a"]: r for r in res.rows}
    assert status[-2.0]["status"] == "error"
    assert status[-2.0]["error_type"] == "ConfigError"
    assert "`a` must be > 0" in status[-2.0]["error_message"]
    assert status[1.0]["status"] == status[2.0]["status"] == "ok"
    assert res.failed == 1
    # A failed row is retried on resume (and fails again, deterministically).
    again = run_sweep(spec, tmp_path, max_workers=1, progress=False, validate=False)
    assert (again.ran, again.skipped, again.failed) == (1, 2, 1)


def test_command_x0_seed_and_extras_overrides():
    run = RunSpec(
        "ex1-petc-0.2-3",
        {"period": 10.0, "tau": 0.1, "x0_seed": 3, "horizon": H, "remark4": "mirror"},
        engine="sampled",
    )
    row = run_one(run, extras=("tests.test_sweep:_extra",))
    assert row["status"] == "ok", row
    assert row["x.n_jumps"] >= 1
    from hybrid_oc.sweep import build_scenario

    sc = build_scenario(run)
    assert (sc.command.period, sc.command.tau) == (10.0, 0.1)
    assert sc.coupling.remark4 == "mirror" and sc.horizon == H
    # the documented draw, uniform on [-1, 1]^n from numpy.random.default_rng(x0_seed)
    np.testing.assert_array_equal(sc.x0, np.random.default_rng(3).uniform(-1.0, 1.0, sc.network.n))
    assert not np.array_equal(sc.x0, hoc.get_scenario("ex1-petc-0.2-3").x0)
    # and the run used it: another seed gives another run
    other = run_one(RunSpec("ex1-petc-0.2-3", {**run.overrides, "x0_seed": 4}, engine="sampled"))
    assert other["status"] == "ok" and (other["rmse"], other["events"]) != (row["rmse"], row["events"])


def _extra(arc):
    return {"n_jumps": int(arc.jump_times.size)}


def test_toml_spec_and_main_sweep(tmp_path):
    spec_file = tmp_path / "s.toml"
    spec_file.write_text(
        textwrap.dedent(
            f"""
            [sweep]
            name = "toy"
            base = "ex1-setc-a1"
            engine = "sampled"
            Ts = 0.002
            [grid]
            horizon = [{H}]
            [[runs]]
            label = "setc"
            a = 2.0
            [[runs]]
            label = "petc"
            base = "ex1-petc-0.2-3"
            eps = 0.1
            """
        )
    )
    spec = load_spec(spec_file)
    assert [(r.base, r.label, r.Ts) for r in spec.runs] == [
        ("ex1-setc-a1", "setc", 0.002),
        ("ex1-petc-0.2-3", "petc", 0.002),
    ]
    with cf.ThreadPoolExecutor(2) as pool:
        assert main_sweep(spec_file, tmp_path / "out", executor=pool, quiet=True) == 0
    rows = read_table(tmp_path / "out" / "toy.csv")
    assert {r["label"] for r in rows} == {"setc", "petc"}
    # Local process pool of `workers` processes (the CLI's --workers); everything is done already.
    assert main_sweep(spec_file, tmp_path / "out", workers=1, quiet=True) == 0
    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep]\nbase = 'ex1-setc-a1'\nbogus = 1\n")
    assert main_sweep(bad, tmp_path / "out", quiet=True) == 2
    with pytest.raises(ConfigError, match="bogus"):
        load_spec(bad)


def test_missing_dask_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    from hybrid_oc.sweep import dask_executor

    with pytest.raises(ConfigError, match=r"pip install hybrid-oc\[dask\]"):
        dask_executor("tcp://127.0.0.1:1")


def test_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    spec = _grid_spec()
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        res = run_sweep(spec, tmp_path, executor=client.get_executor(), progress=False)
        assert (res.ran, res.failed) == (2, 0)
        # The CLI path: scheduler address -> Client(address).get_executor(); all rows done.
        spec_file = tmp_path / "s.toml"
        spec_file.write_text(
            f"[sweep]\nname='sweep'\nbase='ex1-setc-a1'\nengine='sampled'\n"
            f"[grid]\na=[1.0, 3.0, 4.0]\nhorizon=[{H}]\n"
        )
        assert main_sweep(spec_file, tmp_path, scheduler=cluster.scheduler_address, quiet=True) == 0
    rows = read_table(tmp_path / "sweep.csv")
    assert sorted(r["p.a"] for r in rows) == [1.0, 3.0, 4.0]
    local = {r.overrides["a"]: run_one(r) for r in spec.runs}
    for r in rows[:2]:
        assert r["events"] == local[r["p.a"]]["events"]
