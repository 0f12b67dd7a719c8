"""Benchmarks of the engines (not part of the test run).

One command (from the repository root)::

    python -m benchmarks.run                 # everything, writes benchmarks/results.{csv,md}
    python -m benchmarks.run --quick         # short horizons, a smoke run of the script

Sections (all measured in the same invocation, one process per scaling run):

1. ``table``: every Table 1 and 2 configuration (paper ``x0``, ``T = 40 s``) and the same
   configuration with ``x0`` moved off the ``delta``-lattice (``+off``, where the event
   sequence is not decided by round-off, see tests/test_exact_engine.py), for the engines
   ``continuous``, ``sampled`` (paper ``x0`` only), ``exact`` and the naive baseline
   (``benchmarks/naive_baseline.py``): CPU and wall time, events, events per CPU second,
   right-hand-side evaluations (exact engine: closed-form evaluations), speed-up over the
   naive baseline (CPU time ratio, same run) and whether the event counts agree with it;
2. ``scaling``: ``networkx.connected_watts_strogatz_graph(n, 4, 0.1, seed=0)``, leader 0,
   canonical command, PETC ``a_min = 0.3, a_max = 18, eps = 0.08``, ``delta = 0.05``,
   ``x0 ~ U[-1, 1]`` (``numpy.random.default_rng(0)``), ``T = 20 s``: CPU and wall time,
   events, CPU cost per event and peak resident memory (``ru_maxrss`` of a fresh process;
   the bare interpreter with numpy/scipy is reported as ``baseline_rss``) for the exact
   engine at ``n = 10 ... 10000`` and the continuous engine where it stays affordable
   (``n <= 100`` at ``T = 20 s``; ``n = 1000`` on a shortened horizon, with the exact
   engine on the same horizon for the ratio). The scaling processes run on a second core
   while section 1 runs.

Times: CPU time (``time.process_time`` / ``getrusage``) is the figure of merit because the
benchmark machine may be shared; wall time is reported alongside.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import resource
import subprocess
import sys
import threading
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
FIELDS = [
    "section",
    "config",
    "engine",
    "n",
    "horizon",
    "cpu_time_s",
    "wall_time_s",
    "events",
    "events_per_s",
    "rhs_evaluations",
    "us_per_event",
    "speedup_vs_naive",
    "events_equal_naive",
    "peak_rss_mib",
    "note",
]
OFFSETS = np.array([0.0123, -0.0271, 0.0317, -0.0059, 0.0213, -0.0143])


# --------------------------------------------------------------------------- section 1
def _run_engine(name: str, engine: str, horizon: float, x0: np.ndarray | None) -> dict[str, Any]:
    import hybrid_oc
    from benchmarks.naive_baseline import simulate_naive

    sc = hybrid_oc.get_scenario(name)
    x = sc.x0 if x0 is None else x0
    c0 = time.process_time()
    if engine == "naive":
        r = simulate_naive(sc.automaton(), x, horizon)
        return {
            "wall": r["wall_time"],
            "cpu": time.process_time() - c0,
            "events": r["events"],
            "rhs": r["rhs_evaluations"],
        }
    t0 = time.perf_counter()
    arc = hybrid_oc.simulate(name, engine=engine, horizon=horizon, x0=x)
    wall = time.perf_counter() - t0
    rhs = arc.stats.get("rhs_evaluations", arc.stats.get("closed_form_evaluations", 0))
    return {"wall": wall, "cpu": time.process_time() - c0, "events": len(arc.events), "rhs": rhs}


def table_section(horizon: float) -> list[dict[str, Any]]:
    from hybrid_oc.scenarios import TABLE1, TABLE2, get_scenario

    rows = []
    for name in [*TABLE1, *TABLE2]:
        for shifted in (False, True):
            sc = get_scenario(name)
            x0 = sc.x0 + OFFSETS[: sc.x0.size] if shifted else None
            label = name + ("+off" if shifted else "")
            engines = (
                ("naive", "continuous", "exact") if shifted else ("naive", "continuous", "sampled", "exact")
            )
            res = {}
            for engine in engines:
                res[engine] = _run_engine(name, engine, horizon, x0)
                r = res[engine]
                print(
                    f"{label:22s} {engine:10s} cpu {r['cpu']:8.3f} s wall {r['wall']:8.3f} s "
                    f"{r['events']:6d} events",
                    flush=True,
                )
            naive = res["naive"]
            for engine, r in res.items():
                rows.append(
                    {
                        "section": "table",
                        "config": label,
                        "engine": engine,
                        "n": sc.network.n,
                        "horizon": horizon,
                        "cpu_time_s": r["cpu"],
                        "wall_time_s": r["wall"],
                        "events": r["events"],
                        "events_per_s": r["events"] / r["cpu"],
                        "rhs_evaluations": r["rhs"],
                        "us_per_event": 1e6 * r["cpu"] / max(r["events"], 1),
                        "speedup_vs_naive": naive["cpu"] / r["cpu"],
                        "events_equal_naive": r["events"] == naive["events"],
                        "peak_rss_mib": "",
                        "note": "x0 off the delta-lattice" if shifted else "paper x0 (delta-lattice)",
                    }
                )
    return rows


# --------------------------------------------------------------------------- section 2


def scaling_child(engine: str, n: int, horizon: float, opts: dict[str, Any] | None = None) -> dict[str, Any]:
    """One scaling run in this (fresh) process; prints a JSON line.

    ``opts`` are exact-engine options (``history``, ``profile``, ``compiled``). The exact
    engine is first called once on a 1 ms horizon (``first_call_s``: loading the compiled
    kernels from numba's cache, or compiling them when the cache is cold) and then timed.
    """
    import networkx as nx

    from hybrid_oc.automaton import HybridAutomaton
    from hybrid_oc.command import FilteredSquareWave
    from hybrid_oc.coupling import OrchestratedCoupling
    from hybrid_oc.engines.continuous import simulate_continuous
    from hybrid_oc.engines.exact import ExactOptions, simulate_exact
    from hybrid_oc.network import Network

    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    g = nx.connected_watts_strogatz_graph(n, 4, 0.1, seed=0)
    net = Network(n, list(g.edges()), leaders=(0,))
    law = OrchestratedCoupling(a_min=0.3, a_max=18.0, eps=0.08)
    aut = HybridAutomaton(net, FilteredSquareWave(), law, 0.05)
    x0 = np.random.default_rng(0).uniform(-1.0, 1.0, n)
    first_call = None
    opts = dict(opts or {})
    profile = bool(opts.pop("profile", False))
    if engine == "exact":
        options = ExactOptions(**opts)  # the default event budget: the runs must end at T
        c0, w0 = time.process_time(), time.perf_counter()
        simulate_exact(aut, x0, 1e-3, options=options)
        first_call = {"cpu": time.process_time() - c0, "wall": time.perf_counter() - w0}

        def run(a: Any, x: Any, h: float) -> Any:
            return simulate_exact(a, x, h, options=options)

    else:
        run = simulate_continuous
    r0 = resource.getrusage(resource.RUSAGE_SELF)
    t0 = time.perf_counter()
    arc = run(aut, x0, horizon)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
    peak = r1.ru_maxrss / 1024
    stats = {k: v for k, v in arc.stats.items() if isinstance(v, int | float)}
    if profile and engine == "exact":
        # the per-phase split from a second, profiled run (the timed run is not profiled)
        del arc
        prof = simulate_exact(aut, x0, horizon, options=ExactOptions(profile=True, **opts))
        stats.update({k: v for k, v in prof.stats.items() if k.startswith("phase_")})
        stats["profiled_run_cpu_s"] = prof.stats.get("loop_cpu_s", 0.0)
        arc = prof
    out = {
        "engine": engine,
        "n": n,
        "horizon": horizon,
        "opts": {**opts, "profile": profile},
        "wall": wall,
        "cpu": cpu,
        "events": len(arc.events),
        "rhs": arc.stats.get("rhs_evaluations", 0),
        "peak_rss_mib": peak,
        "baseline_rss_mib": base,
        "first_call": first_call,
        "load": os.getloadavg()[0],
        "termination": arc.termination.name,
        "stats": stats,
    }
    print("RESULT " + json.dumps(out), flush=True)
    return out


def _spawn(
    engine: str,
    n: int,
    horizon: float,
    timeout: float,
    opts: dict[str, Any] | None = None,
    env: dict[str, str] | None = None,
) -> dict[str, Any] | None:
    cmd = [sys.executable, "-m", "benchmarks.run", "--child", engine, str(n), str(horizon)]
    if opts:
        cmd += ["--child-opts", json.dumps(opts)]
    label = f"{engine} n={n} T={horizon}" + (f" {opts}" if opts else "")
    print(f"scaling {label} ...", flush=True)
    # the engines' hot paths are single-threaded: no OpenBLAS threads spinning on the
    # shared cores (as in tests/conftest.py)
    child_env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", **(env or {})}
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=HERE.parent, env=child_env)
    except subprocess.TimeoutExpired:
        print(f"  {label}: timeout after {timeout:.0f} s", flush=True)
        return None
    for line in p.stdout.splitlines():
        if line.startswith("RESULT "):
            r = json.loads(line[7:])
            print(
                f"  {label}: cpu {r['cpu']:.2f} s wall {r['wall']:.2f} s, "
                f"{r['events']} events, peak {r['peak_rss_mib']:.0f} MiB, load {r['load']:.1f}",
                flush=True,
            )
            return r
    print(p.stderr[-2000:], flush=True)
    return None


def scaling_section(
    ns: list[int], horizon: float, cont_max_n: int, cont_short: float, timeout: float
) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []

    def add(r: dict[str, Any] | None, engine: str, n: int, T: float, note: str = "") -> None:
        if r is None:
            rows.append(
                {
                    "section": "scaling",
                    "config": f"ws-{n}",
                    "engine": engine,
                    "n": n,
                    "horizon": T,
                    "note": f"not run / timeout ({timeout:.0f} s)",
                }
            )
            return
        rows.append(
            {
                "section": "scaling",
                "config": f"ws-{n}",
                "engine": engine,
                "n": n,
                "horizon": T,
                "cpu_time_s": r["cpu"],
                "wall_time_s": r["wall"],
                "events": r["events"],
                "events_per_s": r["events"] / r["cpu"],
                "rhs_evaluations": r["rhs"],
                "us_per_event": 1e6 * r["cpu"] / max(r["events"], 1),
                "speedup_vs_naive": "",
                "events_equal_naive": "",
                "peak_rss_mib": r["peak_rss_mib"],
                "note": f"baseline_rss {r['baseline_rss_mib']:.0f} MiB; {r['termination']}"
                + (f"; {note}" if note else ""),
            }
        )

    for n in ns:
        add(_spawn("exact", n, horizon, timeout), "exact", n, horizon)
    for n in ns:
        if n <= cont_max_n:
            add(_spawn("continuous", n, horizon, timeout), "continuous", n, horizon)
        elif n <= 10 * cont_max_n:
            note = "shortened horizon: continuous vs exact ratio"
            add(_spawn("continuous", n, cont_short, timeout), "continuous", n, cont_short, note)
            add(_spawn("exact", n, cont_short, timeout), "exact", n, cont_short, note)
    return rows


# --------------------------------------------------------------------------- section 3
EXACT_FIELDS = [
    "n",
    "path",
    "history",
    "horizon",
    "events",
    "cpu_s",
    "us_per_event",
    "repeats",
    "us_per_event_min",
    "us_per_event_max",
    "loop_us_per_event",
    "wall_s",
    "peak_rss_mib",
    "first_call_s",
    "load",
    "prediction_us",
    "queue_us",
    "jump_map_us",
    "update_us",
    "effort_us",
    "other_us",
    "termination",
]


def _repeated(runs: list[dict[str, Any] | None]) -> dict[str, Any] | None:
    """The median run of repeated ones (by CPU time), with the range of the others
    (``cpu_min``/``cpu_max``, ``repeats``) and the per-phase profile of the first, the
    profiled one. ``None`` if none finished."""
    ok = [r for r in runs if r is not None]
    if not ok:
        return None
    by_cpu = sorted(ok, key=lambda r: r["cpu"])
    med = dict(by_cpu[(len(by_cpu) - 1) // 2])  # the lower median: a run that happened
    if runs[0] is not None:  # the profiled run finished: its phases
        med["stats"] = {**med["stats"], **{k: v for k, v in runs[0]["stats"].items() if k.startswith("phase_")}}
    med.update(cpu_min=by_cpu[0]["cpu"], cpu_max=by_cpu[-1]["cpu"], repeats=len(ok))
    if len(ok) < len(runs):
        med["termination"] = f"{med['termination']} ({len(runs) - len(ok)} of {len(runs)} runs timed out)"
    return med


def exact_section(
    ns: list[int],
    horizon: float,
    history_max_n: int,
    python_ns: list[int],
    python_long_max_n: int,
    timeout: float,
    repeats: int = 1,
) -> list[dict[str, Any]]:
    """Section ``exact``: the compiled exact engine on the scaling network (per-phase
    profile, both anchor-log settings), the cold-cache compile time, and the pure-Python
    path for the before/after profile. Rows go to ``results_exact.{csv,md}``.

    ``repeats``: the compiled runs without anchor log are repeated in as many fresh
    processes; the row is the median run, with the fastest and slowest beside it (the
    machine is shared: single runs vary by some 10 %)."""
    import tempfile

    rows: list[dict[str, Any]] = []

    def add(r: dict[str, Any] | None, n: int, path: str, history: bool, T: float) -> None:
        row: dict[str, Any] = {"n": n, "path": path, "history": history, "horizon": T}
        if r is None:
            row["termination"] = f"not run / timeout ({timeout:.0f} s)"
            rows.append(row)
            return
        st = r["stats"]
        ev = max(r["events"], 1)
        row.update(
            events=r["events"],
            cpu_s=r["cpu"],
            us_per_event=1e6 * r["cpu"] / ev,
            repeats=r.get("repeats", 1),
            us_per_event_min=1e6 * r.get("cpu_min", r["cpu"]) / ev,
            us_per_event_max=1e6 * r.get("cpu_max", r["cpu"]) / ev,
            wall_s=r["wall"],
            peak_rss_mib=r["peak_rss_mib"],
            first_call_s=(r["first_call"] or {}).get("cpu", ""),
            load=r["load"],
            termination=r["termination"],
        )
        if "loop_cpu_s" in st:
            row["loop_us_per_event"] = 1e6 * st["loop_cpu_s"] / ev
        # phases of the profiled run (wall clock), as fractions of the timed run's CPU time
        phases = {k[6:-2]: v for k, v in st.items() if k.startswith("phase_") and k.endswith("_s")}
        if phases:
            scale = r["cpu"] / max(sum(phases.values()), 1e-12)
            for k, v in phases.items():
                row[f"{k}_us"] = 1e6 * v * scale / ev
        rows.append(row)

    # compile time from a cold cache (a fresh NUMBA_CACHE_DIR), n = 100
    with tempfile.TemporaryDirectory() as cache:
        r = _spawn("exact", 100, 0.5, timeout, {"history": False}, env={"NUMBA_CACHE_DIR": cache})
    compile_row = {"n": 100, "path": "compile (cold numba cache)", "history": False, "horizon": 0.5}
    if r is not None:
        compile_row.update(first_call_s=r["first_call"]["cpu"], load=r["load"], termination="first call: compile")
    rows.append(compile_row)
    for n in ns:
        runs = [_spawn("exact", n, horizon, timeout, {"history": False, "profile": k == 0}) for k in range(repeats)]
        add(_repeated(runs), n, "compiled", False, horizon)
        if n <= history_max_n:
            add(_spawn("exact", n, horizon, timeout, {"history": True}), n, "compiled", True, horizon)
    for n in python_ns:
        T = horizon if n <= python_long_max_n else horizon / 10
        opts = {"history": False, "profile": True, "compiled": False}
        add(_spawn("exact", n, T, timeout, opts), n, "python", False, T)
    return rows


def write_exact(rows: list[dict[str, Any]], out: Path, header: str) -> None:
    """``results_exact.csv`` and ``results_exact.md`` (the exact engine's rows)."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "results_exact.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=EXACT_FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in EXACT_FIELDS})
    cols = [c for c in EXACT_FIELDS if any(r.get(c, "") != "" for r in rows)]
    lines = [header, "", "## exact engine (section `exact`)", ""]
    lines += [
        "Watts-Strogatz n nodes (k = 4, p = 0.1, seed 0), leader 0, PETC [0.3, 18], delta 0.05, "
        "x0 ~ U[-1, 1] (seed 0); the default options otherwise (max_events = 1e7 and its projection: "
        "each run must end T_REACHED_END). cpu_s: getrusage of the timed run "
        "(after a 1 ms warm-up run that loads the kernels: first_call_s); loop_us_per_event: this "
        "thread's CPU inside the compiled loop; repeats: runs in fresh processes, the median "
        "reported (us_per_event_min/max: the fastest and slowest); *_us: per-phase split "
        "(ExactOptions(profile=True), the first run), us per event; load: 1-min load average at the end of the run (2 cores, shared).",
        "",
    ]
    lines += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_fmt(r.get(c, "")) for c in cols) + " |" for r in rows]
    lines.append("")
    (out / "results_exact.md").write_text("\n".join(lines))


# --------------------------------------------------------------------------- section 4
def phases_child(engine: str) -> None:
    """The phases of ``hybrid-oc run ex1-petc-0.3-18`` in this (fresh) process, CPU seconds:
    ``import hybrid_oc``, simulation, metrics, conditioning, figure (prints a JSON line)."""
    import tempfile

    c = [time.process_time()]
    import hybrid_oc as hoc

    c.append(time.process_time())
    arc = hoc.simulate("ex1-petc-0.3-18", engine=engine)
    c.append(time.process_time())
    arc.metrics()
    c.append(time.process_time())
    from hybrid_oc.conditioning import assess

    assess(arc)
    c.append(time.process_time())
    from hybrid_oc.plotting import plot_arc

    with tempfile.TemporaryDirectory() as tmp:
        plot_arc(arc).savefig(Path(tmp) / "f.png")
    c.append(time.process_time())
    names = ("import", "simulate", "metrics", "conditioning", "figure")
    print("PHASES " + json.dumps({k: c[q + 1] - c[q] for q, k in enumerate(names)}), flush=True)


_FLOOR_CODES = ("pass", "import numpy", "import numba", "import matplotlib.pyplot", "import numba, matplotlib.pyplot")


def _import_floor(env: dict[str, str], reps: int, timeout: float) -> dict[str, float]:
    """Median CPU (user + system) of ``python -c CODE`` for each of :data:`_FLOOR_CODES`."""
    out: dict[str, float] = {}
    for code in _FLOOR_CODES:
        cpus = []
        for _ in range(max(1, reps)):
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, timeout=timeout, check=True)
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpus.append((r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime))
        out[code] = float(np.median(cpus))
    return out


def whole_process_section(
    out: Path, reps: int, timeout: float, header: str = "# hybrid-oc benchmarks: whole process"
) -> list[dict[str, Any]]:
    """Section ``whole``: ``hybrid-oc run ex1-petc-0.3-18 --engine E --out DIR`` as a whole
    process (imports, kernels from numba's cache, simulation, metrics, conditioning,
    figure, files), for the exact and the continuous engine, alternating, ``reps`` times.
    CPU is the child's user + system time (``getrusage(RUSAGE_CHILDREN)``)."""
    import tempfile

    rows: list[dict[str, Any]] = []
    # bytecode caches as on a user's machine (the warm-up runs write them)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["OPENBLAS_NUM_THREADS"] = "1"
    with tempfile.TemporaryDirectory() as tmp:
        for engine in ("exact", "continuous"):  # warm numba's cache and the OS file cache
            subprocess.run([sys.executable, "-m", "hybrid_oc", "run", "ex1-petc-0.3-18", "--engine", engine,
                            "--out", f"{tmp}/warm-{engine}", "--quiet"], env=env, cwd=HERE.parent,
                           capture_output=True, timeout=timeout, check=True)  # fmt: skip
        for rep in range(reps):
            for engine in ("exact", "continuous"):
                r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                w0 = time.perf_counter()
                p = subprocess.run([sys.executable, "-m", "hybrid_oc", "run", "ex1-petc-0.3-18", "--engine", engine,
                                    "--out", f"{tmp}/{engine}-{rep}", "--quiet"], env=env, cwd=HERE.parent,
                                   capture_output=True, text=True, timeout=timeout)  # fmt: skip
                wall = time.perf_counter() - w0
                r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpu = (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
                rows.append({"engine": engine, "rep": rep, "cpu_s": cpu, "wall_s": wall, "rc": p.returncode,
                             "load": os.getloadavg()[0]})  # fmt: skip
                print(f"  whole process {engine} #{rep}: cpu {cpu:.2f} s wall {wall:.2f} s rc {p.returncode}", flush=True)
    med = {e: float(np.median([r["cpu_s"] for r in rows if r["engine"] == e])) for e in ("exact", "continuous")}
    floor = _import_floor(env, reps, timeout)
    phases: dict[str, dict[str, float]] = {}
    for engine in ("exact", "continuous"):
        p = subprocess.run([sys.executable, "-m", "benchmarks.run", "--child-phases", engine], env=env,
                           cwd=HERE.parent, capture_output=True, text=True, timeout=timeout)  # fmt: skip
        for line in p.stdout.splitlines():
            if line.startswith("PHASES "):
                phases[engine] = json.loads(line[7:])
    names = ("import", "simulate", "metrics", "conditioning", "figure")
    lines = [
        header,
        "",
        "## whole process (section `whole`)",
        "",
        "`hybrid-oc run ex1-petc-0.3-18 --engine E --out DIR --quiet`, alternating engines, after one warm-up "
        "run of each (numba's cache and the OS file cache warm). cpu: user + system of the child process.",
        "",
        "| engine | rep | cpu_s | wall_s | rc | load |",
        "|---|---|---|---|---|---|",
        *[f"| {r['engine']} | {r['rep']} | {r['cpu_s']:.3f} | {r['wall_s']:.3f} | {r['rc']} | {r['load']:.2f} |" for r in rows],
        "",
        f"Median CPU: exact {med['exact']:.2f} s, continuous {med['continuous']:.2f} s: continuous / exact = "
        f"{med['continuous'] / med['exact']:.2f}.",
        "",
        "Where the time goes: one more process per engine timing the phases of the same run in turn "
        "(`python -m benchmarks.run --child-phases E`; CPU seconds; the rest of a whole process is the "
        "interpreter's start, argument parsing and writing the files):",
        "",
        "| engine | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
        *[f"| {e} | " + " | ".join(f"{phases[e][k]:.3f}" for k in names) + " |" for e in phases],
        "",
        "The floor of any `hybrid-oc run` that writes its figure with the exact engine: processes that only "
        "start the interpreter and import what such a run cannot do without (numba for the compiled kernels, "
        "matplotlib for the figure), median CPU of the same number of repetitions:",
        "",
        "| process | cpu_s |",
        "|---|---|",
        *[f"| `python -c \"{code}\"` | {v:.3f} |" for code, v in floor.items()],
        "",
        f"A continuous / exact ratio of 5 would need the exact run under {med['continuous'] / 5:.2f} s of CPU; "
        f"importing numba and matplotlib alone takes {floor[_FLOOR_CODES[-1]]:.2f} s.",
        "",
    ]
    out.mkdir(parents=True, exist_ok=True)
    (out / "results_whole.md").write_text("\n".join(lines))
    return rows


def ratios_section(out: Path) -> None:
    """Section ``ratios``: the engine-vs-naive ratios (benchmarks/continuous_vs_naive.py and
    benchmarks/sampled_vs_naive.py), written next to the other results."""
    from benchmarks import continuous_vs_naive, sampled_vs_naive

    continuous_vs_naive.main(["--out", str(out / "results_continuous.md")])
    sampled_vs_naive.main(["--out", str(out / "results_sampled.md")])


# --------------------------------------------------------------------------- output
def cpu_model() -> str:
    """The processor's model name (``/proc/cpuinfo``; ``platform.processor()`` is often empty)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _header(title: str, started: datetime, load0: float, argv: list[str] | None) -> str:
    """The heading of a results file: what ran, when, where, under which load."""
    return (
        f"# hybrid-oc benchmarks{': ' + title if title else ''}\n\nstarted {started:%Y-%m-%d %H:%M} UTC, finished "
        f"{datetime.now(UTC):%H:%M} UTC; {cpu_model()}, {platform.machine()}, {os.cpu_count()} cores (shared), load average "
        f"{load0:.1f} at start / {os.getloadavg()[0]:.1f} at end; python {platform.python_version()}; "
        f"command `python -m benchmarks.run {' '.join(argv if argv is not None else sys.argv[1:])}`"
    )


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def write(rows: list[dict[str, Any]], out: Path, header: str) -> None:
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in FIELDS})
    lines = [header, ""]
    for section in ("table", "scaling"):
        sel = [r for r in rows if r["section"] == section]
        if not sel:
            continue
        cols = [c for c in FIELDS if c != "section" and any(r.get(c, "") != "" for r in sel)]
        lines += [f"## {section}", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        lines += ["| " + " | ".join(_fmt(r.get(c, "")) for c in cols) + " |" for r in sel]
        lines.append("")
    (out / "results.md").write_text("\n".join(lines))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short horizons and n <= 1000 (smoke run)")
    ap.add_argument(
        "--sections",
        default="table,scaling",
        help="comma-separated: table, scaling (results.*), exact (results_exact.*), whole (results_whole.md: "
        "the CLI as a whole process, exact vs continuous), ratios (results_continuous.md, results_sampled.md), "
        "metrics (results_metrics.md: an exact arc's metrics vs its simulation); all: every section",
    )
    ap.add_argument("--whole-reps", type=int, default=5, help="section whole: repetitions per engine")
    ap.add_argument("--ns", default="10,100,1000,10000")
    ap.add_argument("--cont-max-n", type=int, default=100, help="largest n for the continuous engine at T")
    ap.add_argument("--cont-short", type=float, default=0.5, help="horizon of the continuous n=1000 run")
    ap.add_argument("--timeout", type=float, default=3600.0, help="wall-time cap per scaling run (s)")
    ap.add_argument("--out", default=str(HERE))
    ap.add_argument("--merge", action="store_true", help="keep the other sections' rows of results.csv")
    ap.add_argument("--child", nargs=3, metavar=("ENGINE", "N", "T"), help=argparse.SUPPRESS)
    ap.add_argument("--child-opts", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--child-phases", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--exact-ns", default="100,1000,10000,100000", help="section exact: network sizes")
    ap.add_argument("--exact-history-max-n", type=int, default=10000, help="section exact: largest n with history")
    ap.add_argument(
        "--exact-repeat", type=int, default=1, help="section exact: runs per n without history (the median reported)"
    )
    ap.add_argument("--exact-python-ns", default="100,1000,10000", help="section exact: pure-Python path sizes")
    ap.add_argument(
        "--exact-python-long-max-n", type=int, default=1000, help="largest n of the Python path at the full horizon"
    )
    args = ap.parse_args(argv)
    if args.exact_repeat < 1:
        ap.error(f"--exact-repeat must be at least 1 (got {args.exact_repeat})")
    if args.child_phases:
        phases_child(args.child_phases)
        return
    if args.child:
        opts = json.loads(args.child_opts) if args.child_opts else None
        scaling_child(args.child[0], int(args.child[1]), float(args.child[2]), opts)
        return
    sections = args.sections.split(",")
    if sections == ["all"]:
        sections = ["exact", "whole", "ratios", "metrics", "table", "scaling"]
    unknown = set(sections) - {"table", "scaling", "exact", "whole", "ratios", "metrics"}
    if unknown:
        ap.error(f"unknown section(s) {sorted(unknown)}")
    T_table, T_scale = (10.0, 2.0) if args.quick else (40.0, 20.0)
    ns = [int(v) for v in args.ns.split(",")]
    if args.quick:
        ns = [v for v in ns if v <= 1000]
    started = datetime.now(UTC)
    load0 = os.getloadavg()[0]
    rows: list[dict[str, Any]] = []
    scaling_rows: list[dict[str, Any]] = []
    worker = None
    if "scaling" in sections:
        # the scaling runs are separate processes: run them on the second core meanwhile
        def work() -> None:
            scaling_rows.extend(scaling_section(ns, T_scale, args.cont_max_n, args.cont_short, args.timeout))

        worker = threading.Thread(target=work)
        worker.start()
    if "exact" in sections:  # alone on its core: the per-event costs are the point
        if worker is not None:
            worker.join()
            worker = None
        ens = [int(v) for v in args.exact_ns.split(",")]
        pns = [int(v) for v in args.exact_python_ns.split(",")] if args.exact_python_ns else []
        if args.quick:
            ens, pns = [v for v in ens if v <= 1000], [v for v in pns if v <= 1000]
        exact_rows = exact_section(
            ens, T_scale, args.exact_history_max_n, pns, args.exact_python_long_max_n, args.timeout, args.exact_repeat
        )
        write_exact(exact_rows, Path(args.out), _header("exact engine", started, load0, argv))
        print(f"wrote {Path(args.out) / 'results_exact.csv'} and results_exact.md")
        if sections == ["exact"]:
            return
    if "whole" in sections:  # alone on the machine's cores, like the exact section
        whole_process_section(
            Path(args.out), args.whole_reps, args.timeout, _header("whole process", started, load0, argv)
        )
    if "ratios" in sections:
        ratios_section(Path(args.out))
    if "metrics" in sections:
        from benchmarks import metrics_vs_simulation

        metrics_vs_simulation.main(["--out", str(Path(args.out) / "results_metrics.md")])
    if not {"table", "scaling"} & set(sections):
        return
    if "table" in sections:
        rows += table_section(T_table)
    if worker is not None:
        worker.join()
    rows += scaling_rows
    if args.merge and (Path(args.out) / "results.csv").exists():
        # keep the rows of the sections not re-run from the previous results file
        with open(Path(args.out) / "results.csv", newline="") as f:
            old = [r for r in csv.DictReader(f) if r["section"] not in sections]
        rows = (
            [r for r in old if r["section"] == "table"] + rows + [r for r in old if r["section"] == "scaling"]
        )
    write(rows, Path(args.out), _header("", started, load0, argv))
    print(f"wrote {Path(args.out) / 'results.csv'} and results.md")


if __name__ == "__main__":
    main()
