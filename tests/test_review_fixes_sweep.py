"""Sweeps and ensembles as a demanding user drives them: text columns stay text, run ids
follow what is run, a dying worker fails only its own run, extras and ``resume=False``
lose nothing, and interruptions (Ctrl-C, SIGTERM to the parent alone) stop the workers
and keep the rows written."""

from __future__ import annotations

import concurrent.futures as cf
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from hybrid_oc.errors import ConfigError
from hybrid_oc.sweep import RunSpec, SweepSpec, build_scenario, read_table, run_sweep

ROOT = Path(__file__).resolve().parents[1]


class _Inline(cf.Executor):
    """Runs each call at once in this process, recording its keyword arguments."""

    def __init__(self) -> None:
        self.kwargs: list[dict] = []

    def submit(self, fn, /, *args, **kwargs):
        self.kwargs.append(kwargs)
        fut: cf.Future = cf.Future()
        fut.set_result(fn(*args, **kwargs))
        return fut


def _quick(a: float, **more) -> RunSpec:
    return RunSpec("ex1-setc-a1", {"a": a, "horizon": 0.5, **more}, engine="sampled")


def test_a_run_id_of_digits_and_a_numeric_label_stay_text(tmp_path):
    a = next(a for a in np.round(np.linspace(0.5, 3.0, 20000), 6) if _quick(float(a)).run_id.isdigit())
    run = RunSpec("ex1-setc-a1", {"a": float(a), "horizon": 0.5}, engine="sampled", label="1.0")
    res = run_sweep(SweepSpec((run,), name="t"), tmp_path, executor=_Inline(), progress=False)
    assert res.rows and res.rows[0]["run_id"] == run.run_id and res.rows[0]["label"] == "1.0"
    (row,) = read_table(tmp_path / "t.csv")
    assert row["run_id"] == run.run_id and isinstance(row["run_id"], str) and row["label"] == "1.0"
    assert row["status"] == "ok" and isinstance(row["events"], int)


def test_editing_the_base_file_reruns_and_moving_it_does_not(tmp_path):
    src = (ROOT / "examples" / "ring5_petc.toml").read_text()
    base = tmp_path / "ring5.toml"
    base.write_text(src)
    spec = lambda p: SweepSpec((RunSpec(str(p), {"horizon": 1.0}, engine="sampled"),), name="t")  # noqa: E731
    first = run_sweep(spec(base), tmp_path / "o", executor=_Inline(), progress=False)
    assert first.ran == 1
    moved = tmp_path / "elsewhere.toml"
    shutil.copy(base, moved)
    assert run_sweep(spec(moved), tmp_path / "o", executor=_Inline(), progress=False).ran == 0
    base.write_text(src.replace("delta = 0.05", "delta = 0.2"))
    assert "delta = 0.2" in base.read_text()
    again = run_sweep(spec(base), tmp_path / "o", executor=_Inline(), progress=False)
    assert again.ran == 1 and again.rows[0]["events"] != first.rows[0]["events"]


def test_equal_numbers_are_one_run():
    assert _quick(1).run_id == _quick(1.0).run_id
    assert _quick(1.0).run_id != _quick(1.5).run_id
    with pytest.raises(ConfigError, match="same run twice"):
        SweepSpec.from_grid("ex1-setc-a1", {"a": [1, 1.0]}, engine="sampled")


def test_period_on_a_base_without_square_wave_is_refused():
    run = RunSpec(str(ROOT / "examples" / "ring5_petc.toml"), {"period": 5.0})
    with pytest.raises(ConfigError, match=r"`period`/`tau` rebuild a filtered square wave.*sinusoid"):
        build_scenario(run)


def test_added_extras_rerun_finished_rows_and_resume_false_keeps_other_rows(tmp_path, monkeypatch):
    hooks = tmp_path / "hooks_for_sweep_test.py"
    hooks.write_text("def njumps(arc):\n    return {'n_jumps': int(arc.jump_times.size)}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    runs = (_quick(1.0), _quick(2.0))
    out = tmp_path / "t.csv"
    assert run_sweep(SweepSpec(runs, name="t"), out, executor=_Inline(), progress=False).ran == 2
    with_x = SweepSpec(runs, name="t", extras=("hooks_for_sweep_test:njumps",))
    res = run_sweep(with_x, out, executor=_Inline(), progress=False)
    assert res.ran == 2 and all(isinstance(r["x.n_jumps"], int) for r in res.rows)
    assert run_sweep(with_x, out, executor=_Inline(), progress=False).ran == 0
    other = SweepSpec((_quick(3.0),), name="t")
    run_sweep(other, out, executor=_Inline(), progress=False, resume=False)
    assert {r["p.a"] for r in read_table(out)} == {1.0, 2.0, 3.0}


def test_arcs_go_to_an_absolute_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    ex = _Inline()
    run_sweep(SweepSpec((_quick(1.0),), name="t"), "rel", executor=ex, save_arcs=True, progress=False)
    arc_dir = ex.kwargs[0]["arc_dir"]
    assert Path(arc_dir).is_absolute() and (Path(arc_dir) / f"{_quick(1.0).run_id}.npz").exists()


_DIE = """
import os

def die_at_2(arc):
    if arc.law.a == 2.0:
        os._exit(7)
    return {"ok": 1}
"""


def test_a_worker_that_dies_fails_only_its_own_run(tmp_path, monkeypatch):
    (tmp_path / "die_hooks.py").write_text(_DIE)
    monkeypatch.syspath_prepend(str(tmp_path))
    runs = tuple(_quick(a) for a in (1.0, 1.5, 2.0, 2.5, 3.0))
    res = run_sweep(SweepSpec(runs, name="t", extras=("die_hooks:die_at_2",)), tmp_path, max_workers=2, progress=False)
    status = {r["p.a"]: r["status"] for r in res.rows}
    assert status == {1.0: "ok", 1.5: "ok", 2.0: "error", 2.5: "ok", 3.0: "ok"}
    (bad,) = [r for r in res.rows if r["status"] == "error"]
    assert bad["error_type"] == "BrokenProcessPool" and "died" in bad["error_message"]


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


def _terminate(proc: subprocess.Popen) -> str:
    """SIGTERM to ``proc`` alone; its stderr once it exited with 128 + SIGTERM."""
    proc.send_signal(signal.SIGTERM)
    try:
        err = proc.communicate(timeout=60)[1]
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    assert proc.returncode == 128 + signal.SIGTERM, err
    return err


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.skipif(shutil.which("pgrep") is None or not Path("/proc").is_dir(), reason="needs pgrep and /proc")
def test_sigterm_to_the_sweep_alone_stops_its_workers_and_keeps_rows(tmp_path):
    spec = tmp_path / "long.toml"
    spec.write_text(
        textwrap.dedent(
            """
            [sweep]
            name = "long"
            base = "ex1-setc-a1"
            engine = "sampled"
            [grid]
            a = [1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0, 2.1]
            horizon = [0.2, 3000.0]
            """
        )
    )
    proc = subprocess.Popen(
        [sys.executable, "-m", "hybrid_oc.cli", "sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "2",
         "--quiet"],
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    csv = tmp_path / "o" / "long.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (not csv.exists() or len(read_table(csv)) < 2):
        time.sleep(0.2)
    kids = _children(proc.pid)
    assert kids, "the sweep started no workers"
    err = _terminate(proc)
    assert "interrupted" in err
    time.sleep(0.5)
    assert not [k for k in kids if _alive(k)], "workers outlived the sweep"
    rows = read_table(csv)
    assert len(rows) >= 2 and all(r["status"] == "ok" for r in rows)


def test_sensitivity_refuses_an_unknown_scenario_before_creating_out(tmp_path):
    out = tmp_path / "never"
    p = subprocess.run(
        [sys.executable, "-m", "hybrid_oc.cli", "sensitivity", "no-such-scenario", "--out", str(out)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert p.returncode == 2 and "no-such-scenario" in p.stderr
    assert not out.exists()


def test_sensitivity_sigterm_writes_its_json_and_drops_the_old_outputs(tmp_path):
    out = tmp_path / "s"
    out.mkdir()
    (out / "sensitivity.json").write_text('{"scenario": "an older run"}')
    (out / "predictability.png").write_bytes(b"old")
    proc = subprocess.Popen(
        [sys.executable, "-m", "hybrid_oc.cli", "sensitivity", "ex1-petc-0.3-18", "--samples", "30", "--horizon",
         "200", "--no-horizons", "--workers", "2", "--out", str(out), "--quiet"],
        stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not _children(proc.pid):
        time.sleep(0.2)
    time.sleep(2.0)
    t0 = time.monotonic()
    _terminate(proc)
    assert time.monotonic() - t0 < 30, "the ensemble ran on after SIGTERM"
    doc = (out / "sensitivity.json").read_text()
    assert '"interrupted"' in doc and "older run" not in doc
    assert not (out / "predictability.png").exists()


def test_rows_keyed_the_old_way_are_rekeyed_or_rerun(tmp_path):
    from hybrid_oc.sweep import _scan, _write_csv

    def as_legacy(path, runs):
        header, rows, _ = _scan(path)
        legacy = {r.run_id: r.legacy_run_id for r in runs}
        _write_csv(path, header, [{**row, "run_id": legacy[row["run_id"]]} for row in rows])

    runs = (_quick(2.0), _quick(1.5))  # 2.0: an integral float, its id changed
    assert runs[0].legacy_run_id != runs[0].run_id
    out = tmp_path / "t.csv"
    run_sweep(SweepSpec(runs, name="t"), out, executor=_Inline(), progress=False)
    as_legacy(out, runs)
    res = run_sweep(SweepSpec(runs, name="t"), out, executor=_Inline(), progress=False)
    assert res.ran == 0 and len(read_table(out)) == 2
    base = tmp_path / "ring5.toml"
    base.write_text((ROOT / "examples" / "ring5_petc.toml").read_text())
    trun = (RunSpec(str(base), {"horizon": 0.5}, engine="sampled"),)
    out2 = tmp_path / "f.csv"
    run_sweep(SweepSpec(trun, name="f"), out2, executor=_Inline(), progress=False)
    as_legacy(out2, trun)
    res = run_sweep(SweepSpec(trun, name="f"), out2, executor=_Inline(), progress=False)
    assert res.ran == 1 and [r["run_id"] for r in read_table(out2)] == [trun[0].run_id]
