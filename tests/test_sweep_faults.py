"""Fault injection on sweeps: SIGKILL at random points, rows cut at every byte, a second sweep.

After every fault, a resumed sweep must end with one valid row per run, equal to the
row computed without faults: no finished row lost, no damaged row kept.

``python -m tests.test_sweep_faults [KILLS]`` runs the kill test outside pytest and
prints the number of kills survived.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import io
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from hybrid_oc.cli import main
from hybrid_oc.errors import ConfigError, OutputBusyError
from hybrid_oc.sweep import SweepSpec, load_spec, main_sweep, read_table, run_one, run_sweep

N_RUNS = 16
SPEC = textwrap.dedent(
    f"""\
    [sweep]
    name = "faults"
    base = "ex1-setc-a1"
    engine = "sampled"
    [grid]
    a = {[round(0.5 + 0.25 * k, 2) for k in range(N_RUNS)]}
    horizon = [0.5]
    """
)
COMPARE = ("run_id", "status", "rmse", "effort", "events", "events_per_node", "peak_u", "termination")


def _key(row: dict) -> tuple:
    return tuple(repr(row.get(k)) for k in COMPARE)


class ReplayExecutor(cf.Executor):
    """Returns precomputed rows instead of simulating (resume logic only); counts submissions."""

    def __init__(self, rows: dict[str, dict]) -> None:
        self.rows = rows
        self.submitted: list[str] = []

    def submit(self, fn, /, *args, **kwargs):
        run = args[0]
        self.submitted.append(run.run_id)
        fut: cf.Future = cf.Future()
        fut.set_result(dict(self.rows[run.run_id]))
        return fut


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("spec") / "faults.toml"
    p.write_text(SPEC)
    return p


@pytest.fixture(scope="module")
def reference(spec_file) -> dict[str, dict]:
    """Rows computed without faults, in this process (the sampled engine is deterministic)."""
    spec = load_spec(spec_file)
    return {r.run_id: run_one(r) for r in spec.runs}


def _reference_table(reference: dict[str, dict], tmp: Path) -> dict[str, tuple]:
    spec = SweepSpec(tuple(_spec_runs()))
    res = run_sweep(spec, tmp / "ref.csv", executor=ReplayExecutor(reference), progress=False)
    return {r["run_id"]: _key(r) for r in res.rows}


def _spec_runs():
    return SweepSpec.from_grid(
        "ex1-setc-a1",
        {"a": [round(0.5 + 0.25 * k, 2) for k in range(N_RUNS)], "horizon": [0.5]},
        engine="sampled",
    ).runs


def _records(path: Path) -> list[list[str]]:
    return list(csv.reader(io.StringIO(path.read_text(), newline="")))


# ----------------------------------------------------------------------------- cut rows
@pytest.mark.parametrize("legacy", [False, True], ids=["checksummed", "legacy-no-checksum"])
def test_last_row_cut_at_every_byte_is_rerun(reference, tmp_path, legacy):
    """The last line cut at every byte offset: resume keeps every other row and re-runs the cut one."""
    want = _reference_table(reference, tmp_path)
    full = (tmp_path / "ref.csv").read_bytes()
    if legacy:  # a table from before the checksum column: drop row_sha
        recs = _records(tmp_path / "ref.csv")
        col = recs[0].index("row_sha")
        buf = io.StringIO()
        csv.writer(buf).writerows([r[:col] + r[col + 1 :] for r in recs])
        full = buf.getvalue().encode()
    start = full.rstrip(b"\n").rfind(b"\n") + 1
    last_len = len(full) - start
    assert last_len > 100
    spec = SweepSpec(tuple(_spec_runs()))
    work = tmp_path / "work"
    work.mkdir()
    for offset in range(last_len):
        path = work / "t.csv"
        path.write_bytes(full[: start + offset])
        ex = ReplayExecutor(reference)
        res = run_sweep(spec, path, executor=ex, progress=False)
        got = {r["run_id"]: _key(r) for r in res.rows}
        assert got == want, offset
        assert len(ex.submitted) == 1, (offset, ex.submitted)  # only the cut row was re-run
        assert res.damaged == (1 if offset else 0), offset
        recs = _records(path)
        assert len(recs) == 1 + N_RUNS and all(len(r) == len(recs[0]) for r in recs)


@pytest.mark.parametrize(
    "damage",
    ["flip-digit-in-rmse", "drop-metrics", "garbage-run-id", "extra-field", "blank-line", "cut-after-status"],
)
def test_damaged_middle_row_is_rerun(reference, tmp_path, damage):
    want = _reference_table(reference, tmp_path)
    recs = _records(tmp_path / "ref.csv")
    head = recs[0]
    victim = recs[5]
    rmse = head.index("rmse")
    if damage == "flip-digit-in-rmse":
        v = victim[rmse]
        victim[rmse] = v[:-1] + ("1" if v[-1] != "1" else "2")
    elif damage == "drop-metrics":
        for k in ("rmse", "effort", "events"):
            victim[head.index(k)] = ""
    elif damage == "garbage-run-id":
        victim[0] = "zz" + victim[0][2:]
    elif damage == "extra-field":
        victim.append("x")
    elif damage == "cut-after-status":
        del victim[head.index("status") + 1 :]
    buf = io.StringIO()
    w = csv.writer(buf)
    for r in recs:
        w.writerow(r)
        if damage == "blank-line" and r is victim:
            buf.write("\n")
    path = tmp_path / "t.csv"
    path.write_text(buf.getvalue())
    ex = ReplayExecutor(reference)
    res = run_sweep(SweepSpec(tuple(_spec_runs())), path, executor=ex, progress=False)
    assert {r["run_id"]: _key(r) for r in res.rows} == want
    if damage != "blank-line":  # a blank line is skipped by the CSV reader: nothing to re-run
        assert len(ex.submitted) == 1 and res.damaged == 1


# ----------------------------------------------------------------------------- SIGKILL
def _start(spec_file: Path, out: Path) -> subprocess.Popen:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hybrid_oc",
            "sweep",
            str(spec_file),
            "--out",
            str(out),
            "--workers",
            "1",
            "--quiet",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,  # its own process group: the kill takes the pool worker too
        env=env,
    )


def kill_loop(spec_file: Path, out: Path, kills: int, seed: int = 1) -> dict[str, int]:
    """Kill a sweep ``kills`` times at random points; check after each kill and at the end."""
    rng = random.Random(seed)
    seen: dict[str, tuple] = {}  # rows valid at some kill point: must survive unchanged
    survived = 0
    phases: list[int] = []  # rows present at each kill: the kills hit every phase
    csv_path = out / "faults.csv"
    # Time a whole sweep from process start, so that kill times spread over every phase.
    t0 = time.perf_counter()
    p = _start(spec_file, out)
    assert p.wait(timeout=120) == 0, p.stderr.read().decode()
    p.stderr.close()
    t_run = time.perf_counter() - t0
    for f in out.glob("faults*"):
        f.unlink()
    for _ in range(kills):
        p = _start(spec_file, out)
        time.sleep(rng.uniform(0.2, t_run))
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
        if p.returncode not in (0, -signal.SIGKILL):
            raise AssertionError(p.stderr.read().decode())
        p.stderr.close()
        rows = read_table(csv_path) if csv_path.exists() else []
        phases.append(len(rows))
        for r in rows:
            k = _key(r)
            assert seen.setdefault(r["run_id"], k) == k, "a finished row changed"
        assert set(seen) <= {r["run_id"] for r in rows}, "a finished row was lost"
        survived += 1
        if len(rows) == N_RUNS:  # finished: start over so later kills hit every phase again
            for f in out.glob("faults*"):
                if f.is_file():
                    f.unlink()
            seen.clear()
    p = _start(spec_file, out)
    assert p.wait(timeout=120) == 0, p.stderr.read().decode()
    p.stderr.close()
    return {"kills survived": survived, "rows": len(read_table(csv_path)), "rows at each kill": phases}


@pytest.mark.parametrize(
    ("kills", "seed"), [(8, 1), pytest.param(30, 2, marks=pytest.mark.slow)], ids=["8-kills", "30-kills"]
)
def test_sigkill_at_random_points(spec_file, reference, tmp_path, kills, seed):
    """8 kills in the default run (about 15 s), 30 with ``-m slow`` (1-2 min on a loaded 2-core machine)."""
    out = tmp_path / "out"
    stats = kill_loop(spec_file, out, kills=kills, seed=seed)
    assert stats["kills survived"] == kills
    rows = read_table(out / "faults.csv")
    want = {rid: _key(r) for rid, r in _parsed(reference).items()}
    assert {r["run_id"]: _key(r) for r in rows} == want  # every run once, equal to the fault-free row
    recs = _records(out / "faults.csv")
    assert len(recs) == 1 + N_RUNS and all(len(r) == len(recs[0]) for r in recs)
    assert not (out / "faults.csv.tmp").exists()


def _parsed(reference: dict[str, dict]) -> dict[str, dict]:
    """Reference rows as read back from a CSV (string cells parsed)."""
    from hybrid_oc.sweep import _parse

    return {rid: {k: _parse(str(v)) for k, v in r.items()} for rid, r in reference.items()}


# ----------------------------------------------------------------------------- the lock
def test_second_sweep_into_the_same_output_is_refused(spec_file, tmp_path, capsys):
    out = tmp_path / "out"
    slow = tmp_path / "slow.toml"
    slow.write_text(
        SPEC.replace("horizon = [0.5]", "horizon = [4.0]").replace('name = "faults"', 'name = "slow"')
    )
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hybrid_oc",
            "sweep",
            str(slow),
            "--out",
            str(out),
            "--workers",
            "1",
            "--quiet",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        lock = out / "slow.csv.lock"
        deadline = time.time() + 60
        while not (lock.exists() and lock.read_text().strip()):
            assert time.time() < deadline and p.poll() is None
            time.sleep(0.05)
        assert main_sweep(slow, out, quiet=True, workers=1) == 5
        err = capsys.readouterr().err
        assert "another sweep is writing" in err and f"pid {p.pid}" in err
    finally:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
    # The killed sweep left no stale lock: the next one runs (and resumes).
    res = run_sweep(slow, out, executor=ReplayExecutor(_replay_rows(slow)), progress=False)
    assert len(res.rows) == N_RUNS


def _replay_rows(spec_path: Path) -> dict[str, dict]:
    spec = load_spec(spec_path)
    return {r.run_id: {"run_id": r.run_id, "status": "error", "error_type": "Skipped"} for r in spec.runs}


def test_lock_in_the_same_process(tmp_path):
    from hybrid_oc.sweep import _Lock

    spec = SweepSpec(tuple(_spec_runs()[:1]))
    with _Lock(tmp_path / "sweep.csv"):
        with pytest.raises(OutputBusyError, match="another sweep is writing"):
            run_sweep(spec, tmp_path, progress=False)
    # released: a sweep runs now
    assert run_sweep(spec, tmp_path, progress=False, max_workers=1).ran == 1


if __name__ == "__main__":  # pragma: no cover
    import tempfile

    kills = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    with tempfile.TemporaryDirectory() as d:
        spec = Path(d) / "faults.toml"
        spec.write_text(SPEC)
        print(kill_loop(spec, Path(d) / "out", kills=kills))


def test_too_many_workers_are_refused_before_anything_runs(tmp_path, capsys):
    """A pool of 10^5 processes would exhaust the memory: refused, naming the value."""
    from hybrid_oc.pools import max_local_workers
    from hybrid_oc.sensitivity import run_sensitivity

    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nbase = "ex1-setc-a1"\nengine = "exact"\nhorizon = 1.0\n[grid]\na = [1.0, 2.0]\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "100000", "--quiet"]) == 2
    assert f"<= {max_local_workers()} (got 100000)" in capsys.readouterr().err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
    with pytest.raises(ConfigError, match="workers"):
        run_sensitivity("ex1-setc-a1", engine="exact", samples=1, horizon=1.0, workers=10**5)
