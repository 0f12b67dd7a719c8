"""Broadcast rules compared under static and orchestrated couplings: ``reports/comparators.md``.

Usage::

    python -m reports.comparators                       # full size, engine chosen from ENGINE_TRIGGERS
    python -m reports.comparators --engine sampled --workers 2 --graphs 20
    python -m reports.comparators --quick --out DIR     # 1 s horizons, 2 graphs, 1 band sample (tests)
    python -m reports.comparators --fresh               # ignore reports/_cache/comparators.csv

The four broadcast rules of :mod:`hybrid_oc.trigger` (constant, exponential, relative
with and without a floor, dynamic) run under SETC ``a = 1`` and PETC ``[0.3, 18]`` on
Examples 1-2 (the named scenarios ``ex1-setc-a1`` / ``ex1-petc-0.3-18`` and
``ex2-setc-a1`` / ``ex2-petc-0.3-18``) and on random connected graphs
(:func:`hybrid_oc.testing.random_network`, one seed per graph). Per run: the paper's
metrics (:meth:`HybridArc.metrics`), the termination cause, the rule's inter-event bound
(:func:`analysis.triggers.check_trigger_bounds`) and the accumulation test
(:func:`analysis.triggers.accumulation_report`, inside the bound check); on Examples 1-2
the metric bands over ``x0 + 1e-6 U[-1, 1]^n`` (:func:`hybrid_oc.sensitivity.run_sensitivity`).

Runs go through a :class:`concurrent.futures.ProcessPoolExecutor` (``--workers``) and are
cached, one CSV row per run keyed by a hash of its parameters, in
``<out>/_cache/comparators.csv``: a re-run resumes (failed rows are retried). ``--fresh``
deletes that one file, no other cache. The engine is read from
:data:`hybrid_oc.engines.ENGINE_TRIGGERS` when the command runs (not when this module is
imported): ``--engine auto`` (default) takes the continuous engine for Examples 1-2 once it
runs every rule, else the sampled engine, and the sampled engine for the random graphs;
an explicit ``--engine`` is used everywhere and refused (exit 2) when it does not run
every rule. Wall times go to ``comparators.json``, not into the markdown, so that the
markdown is reproducible byte for byte from the cache.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import csv
import fcntl
import hashlib
import json
import math
import os
import sys
import time
import traceback
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

if __package__ in (None, ""):  # run as a script: make `reports` importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

# One BLAS thread per process (the pool keeps the cores busy); see reports/reproduce.py.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np

import hybrid_oc as hoc
from hybrid_oc.command import FilteredSquareWave
from hybrid_oc.coupling import OrchestratedCoupling, StaticCoupling
from hybrid_oc.errors import ConfigError
from hybrid_oc.scenarios import Scenario
from hybrid_oc.sweep import RunSpec, build_scenario, scenario_spec
from hybrid_oc.testing import random_network

__all__ = [
    "EXAMPLES",
    "RULES",
    "SEED",
    "Config",
    "comparators",
    "graph_scenario",
    "main",
    "resolve_engines",
    "rule_variants",
]

SEED = 2026
HERE = Path(__file__).resolve().parent
SCHEMA = "hybrid-oc-comparators/1"
#: Per task kind: bump when the content of a cached row changes meaning (old rows are then re-run).
ROW_VERSION = {"run": "2", "band": "1", "tscheck": "2"}
#: A run *diverged* when some |x_i| on the metrics grid exceeds this (x0 and the command lie in [-1, 1]).
DIVERGED_X = 10.0
#: The late window: the last LATE share of the horizon (the command is constant there: its last step is
#: at 10 s for the 20 s horizon, at 30 s for 40 s).
LATE = 0.1
#: A run is *not tracking* when its late-window RMS error exceeds NOT_TRACKING x that of the constant rule
#: on the same configuration plus delta.
NOT_TRACKING = 2.0
#: Sample time of the re-check of flagged runs (the sampled engine), and how many are re-checked.
TS_CHECK = 2.5e-4
MAX_TSCHECK = 4
#: Example -> (static scenario, orchestrated scenario).
EXAMPLES = {"ex1": ("ex1-setc-a1", "ex1-petc-0.3-18"), "ex2": ("ex2-setc-a1", "ex2-petc-0.3-18")}
EX_TITLE = {"ex1": "Example 1", "ex2": "Example 2"}
LAWS = ("setc", "petc")
LAW_LABEL = {"setc": "SETC", "petc": "PETC"}
#: The rules compared (the primary parameter set of each); "relative-nofloor" shows the Zeno risk.
RULES = ("constant", "exponential", "relative", "relative-nofloor", "dynamic")
RULE_PHRASE = {
    "constant": "constant rule",
    "exponential": "exponential rule",
    "relative": "relative rule with a floor",
    "relative-nofloor": "relative rule without a floor",
    "dynamic": "dynamic rule",
}
RULE_LABEL = {
    "constant": "constant",
    "exponential": "exponential",
    "relative": "relative + floor",
    "relative-nofloor": "relative, no floor",
    "dynamic": "dynamic",
}
#: Random graphs: nodes in [N_MIN, N_MAX], extra edges in [1, EXTRA_MAX], one leader.
N_MIN, N_MAX, EXTRA_MAX = 6, 12, 3
GRAPH_DELTA = 0.05
GRAPH_LAWS = {"setc": {"a": 1.0}, "petc": {"a_min": 0.3, "a_max": 18.0, "eps": 0.08}}
KINDS = ("constant", "exponential", "relative", "dynamic")


# --------------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class Config:
    """Sizes of the comparison; :meth:`quick_config` is the test-sized one."""

    out: Path = HERE
    engine: str = "auto"  # auto | sampled | continuous | exact
    workers: int = 2
    graphs: int = 20
    ex_horizon: float | None = None  # None: the scenarios' 40 s
    graph_horizon: float = 20.0
    band_samples: int = 2
    band_perturb: float = 1e-6
    pareto: bool = True  # the two extra parameter values per rule on Examples 1-2
    quick: bool = False
    progress: bool = True
    Ts: float = 1e-3

    @classmethod
    def quick_config(cls, out: Path) -> Config:
        return cls(out=Path(out), graphs=2, ex_horizon=1.0, graph_horizon=1.0, band_samples=1, quick=True)


@dataclass(frozen=True)
class Variant:
    """One parameter set of one rule, in the override keys of ``Scenario.with_overrides``."""

    rule: str
    name: str  # short id, e.g. "alpha=0.25"
    overrides: dict
    primary: bool
    params: str  # human-readable, in units of delta
    why: str = ""


def rule_variants(delta: float, *, pareto: bool = True) -> list[Variant]:
    """The rule/parameter points for a scenario with threshold ``delta`` (primary first).

    Every threshold scale is a multiple of ``delta`` so that the rules are comparable
    across scenarios (Example 2 has ``delta = 0.01``, the others ``0.05``).
    """
    d = float(delta)
    rel = {"trigger": "relative", "sigma": 0.25, "floor": d / 2}
    dyn = {
        "trigger": "dynamic",
        "sigma": 0.25,
        "floor": d / 2,
        "theta": 1.0,
        "beta": 1.0,
        "delta_eta": 1.0,
        "eta0": d * d,
    }
    out = [
        Variant("constant", "delta", {"trigger": "constant"}, True, "delta"),
        Variant(
            "exponential",
            "alpha=1",
            {"trigger": "exponential", "c0": d, "c1": 4 * d, "alpha": 1.0},
            True,
            "c0 = delta, c1 = 4 delta, alpha = 1",
        ),
        Variant("relative", "sigma=0.25", rel, True, "sigma = 0.25, floor = delta/2"),
        Variant(
            "relative-nofloor",
            "sigma=0.25",
            {"trigger": "relative", "sigma": 0.25, "floor": 0.0},
            True,
            "sigma = 0.25, floor = 0",
        ),
        Variant(
            "dynamic",
            "theta=1",
            dyn,
            True,
            "relative base sigma = 0.25, floor = delta/2; theta = 1, beta = 1, delta_eta = 1, eta0 = delta^2",
        ),
    ]
    if pareto:
        for a in (0.25, 0.1):
            out.append(
                Variant(
                    "exponential",
                    f"alpha={a:g}",
                    {**out[1].overrides, "alpha": a},
                    False,
                    f"c0 = delta, c1 = 4 delta, alpha = {a:g}",
                )
            )
        for s in (0.1, 0.5):
            out.append(
                Variant(
                    "relative", f"sigma={s:g}", {**rel, "sigma": s}, False, f"sigma = {s:g}, floor = delta/2"
                )
            )
        for th in (0.25, 4.0):
            out.append(
                Variant(
                    "dynamic", f"theta={th:g}", {**dyn, "theta": th}, False, f"as the primary, theta = {th:g}"
                )
            )
    return out


def graph_scenario(g: int, law: str, horizon: float = 20.0) -> Scenario:
    """Random graph ``g``: seeded spanning tree plus 1-3 chords, one leader, ``x0 ~ U[-1, 1]^n``.

    ``rng = default_rng([SEED, g])`` draws ``n`` in ``[6, 12]``, the number of extra edges in
    ``[1, 3]`` and the graph (:func:`~hybrid_oc.testing.random_network`, same generator);
    ``x0`` comes from ``default_rng([SEED, g, 1])``. The command is the paper's filtered
    square wave (period 20 s, tau 0.25 s), ``delta = 0.05``.
    """
    rng = np.random.default_rng([SEED, g])
    n = int(rng.integers(N_MIN, N_MAX + 1))
    extra = int(rng.integers(1, EXTRA_MAX + 1))
    net = random_network(rng, n, extra_edges=extra, n_leaders=1)
    x0 = np.random.default_rng([SEED, g, 1]).uniform(-1.0, 1.0, n)
    law_obj = (
        StaticCoupling(**GRAPH_LAWS["setc"]) if law == "setc" else OrchestratedCoupling(**GRAPH_LAWS["petc"])
    )
    return Scenario(
        name=f"graph{g:02d}-{law}",
        network=net,
        x0=x0,
        command=FilteredSquareWave(period=20.0, tau=0.25),
        coupling=law_obj,
        delta=GRAPH_DELTA,
        horizon=float(horizon),
    )


def resolve_engines(requested: str = "auto") -> dict[str, str]:
    """``{"examples": engine, "graphs": engine}`` from :data:`ENGINE_TRIGGERS` as it is now.

    Raises :class:`ConfigError` for an engine that does not run every rule.
    """
    from hybrid_oc.engines import ENGINE_TRIGGERS  # read at run time: engines gain rules

    full = [e for e in ("continuous", "sampled", "exact") if set(KINDS) <= set(ENGINE_TRIGGERS.get(e, ()))]
    if requested == "auto":
        if not full:
            raise ConfigError(
                f"no engine runs every broadcast rule {list(KINDS)} (ENGINE_TRIGGERS: {ENGINE_TRIGGERS})."
            )
        ex = "continuous" if "continuous" in full else ("sampled" if "sampled" in full else full[0])
        gr = "sampled" if "sampled" in full else ex
        return {"examples": ex, "graphs": gr}
    if requested not in ENGINE_TRIGGERS:
        raise ConfigError(f"`--engine` must be auto or one of {sorted(ENGINE_TRIGGERS)} (got {requested!r}).")
    if requested not in full:
        raise ConfigError(
            f"engine {requested!r} runs only {list(ENGINE_TRIGGERS[requested])} of the rules {list(KINDS)} "
            f"(hybrid_oc.engines.ENGINE_TRIGGERS); use --engine auto or one of {full}."
        )
    return {"examples": requested, "graphs": requested}


# --------------------------------------------------------------------------- tasks
@dataclass(frozen=True)
class Task:
    kind: str  # "run", "band" or "tscheck" (a flagged run again at Ts = TS_CHECK)
    setting: str  # "ex1", "ex2", "graph07"
    law: str
    variant: Variant
    spec: RunSpec
    samples: int = 0
    perturb: float = 0.0
    cost: float = 1.0
    delta: float = 0.05

    @property
    def key(self) -> str:
        k = {"v": ROW_VERSION[self.kind], "kind": self.kind, "run": self.spec.run_id}
        if self.kind == "band":
            k.update(samples=self.samples, perturb=self.perturb, seed=0)
        return hashlib.sha256(json.dumps(k, sort_keys=True).encode()).hexdigest()[:16]

    def payload(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "spec": self.spec,
            "samples": self.samples,
            "perturb": self.perturb,
            "rule": self.variant.rule,
        }


def _cost(horizon: float, variant: Variant, engine: str) -> float:
    py = engine == "sampled" and variant.rule != "constant"  # the compiled loop runs only the constant rule
    return horizon * (1.0 if py else 0.08)


def build_tasks(cfg: Config, engines: Mapping[str, str]) -> list[Task]:
    tasks: list[Task] = []
    for ex, names in EXAMPLES.items():
        eng = engines["examples"]
        for law, name in zip(LAWS, names, strict=True):
            sc = hoc.get_scenario(name)
            hz = cfg.ex_horizon or sc.horizon
            for v in rule_variants(sc.delta, pareto=cfg.pareto):
                ov = dict(v.overrides)
                if cfg.ex_horizon is not None:
                    ov["horizon"] = cfg.ex_horizon
                spec = RunSpec(name, ov, engine=eng, Ts=cfg.Ts, label=f"{ex} {law} {v.rule} {v.name}")
                c = _cost(hz, v, eng)
                tasks.append(Task("run", ex, law, v, spec, cost=c, delta=sc.delta))
                if v.primary and cfg.band_samples > 0:
                    tasks.append(
                        Task(
                            "band",
                            ex,
                            law,
                            v,
                            spec,
                            cfg.band_samples,
                            cfg.band_perturb,
                            cost=c * (cfg.band_samples + 1),
                            delta=sc.delta,
                        )
                    )
    eng = engines["graphs"]
    for g in range(cfg.graphs):
        for law in LAWS:
            base = scenario_spec(graph_scenario(g, law, cfg.graph_horizon))
            for v in rule_variants(GRAPH_DELTA, pareto=False):
                spec = RunSpec(
                    base, dict(v.overrides), engine=eng, Ts=cfg.Ts, label=f"graph{g:02d} {law} {v.rule}"
                )
                tasks.append(
                    Task("run", f"graph{g:02d}", law, v, spec, cost=_cost(cfg.graph_horizon, v, eng))
                )
    return tasks


# --------------------------------------------------------------------------- worker
def _finite(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def run_task(p: Mapping[str, Any]) -> dict[str, Any]:
    """Worker (top level, picklable): one run or one sensitivity band. Never raises."""
    t0, c0 = time.perf_counter(), time.process_time()
    row: dict[str, Any] = {"status": "ok", "error": ""}
    try:
        sc = build_scenario(p["spec"])
        row["engine"] = sc.engine
        if p["kind"] in ("run", "tscheck"):
            row.update(_run(sc, p["spec"].Ts))
        else:
            row.update(_band(sc, p["samples"], p["perturb"], p["spec"].Ts))
    except Exception as exc:  # a failing run is a row, not a dead report
        row["status"] = "error"
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
        row["error"] = f"{type(exc).__name__}: {exc}{where}"
    row["wall_time"] = round(time.perf_counter() - t0, 3)
    row["cpu_time"] = round(time.process_time() - c0, 3)
    return row


def _run(sc: Scenario, Ts: float) -> dict[str, Any]:
    from analysis.triggers import check_trigger_bounds

    arc = hoc.simulate(sc)
    out: dict[str, Any] = {"termination": arc.termination.value, "t_final": float(arc.t_final)}
    if not arc.success:
        out["status"] = "terminated"
    try:
        m = arc.metrics(Ts)
        out.update(
            events=int(m.events),
            rmse=m.rmse,
            effort=m.effort,
            peak_u=m.peak_u,
            rmse_exact=m.rmse_exact,
            effort_exact=m.effort_exact,
            events_per_node=json.dumps(list(m.events_per_node)),
        )
    except Exception as exc:  # a run stopped before the first sample
        out["events"] = len(arc.events)
        out["error"] = f"metrics not computed: {type(exc).__name__}: {exc}"
    rep = check_trigger_bounds(arc, arc.automaton.trigger)
    hold = rep.all_hold
    out["bound"] = "none" if hold is None else ("holds" if hold else "fails")
    finite = rep.ratio[np.isfinite(rep.ratio)]
    out["bound_ratio"] = float(finite.min()) if finite.size else None
    out["bound_violations"] = int(np.sum(rep.violations))
    out["eta_source"] = rep.eta_source
    out["accumulation"] = bool(rep.accumulation.suspected)
    out["accumulation_reason"] = rep.accumulation.reason
    taus = np.concatenate([t for t in rep.taus if t.size] or [np.empty(0)])
    out["min_tau"] = float(taus.min()) if taus.size else None
    if sc.engine == "sampled":
        Ts_eng = float(arc.options.get("Ts", 1e-3))
        out["tau_at_Ts"] = int(np.sum(taus <= 1.5 * Ts_eng))  # broadcasts one sample after the last one
    out["intervals"] = int(taus.size)
    out.update(_tracking(arc, sc, Ts))
    return out


def _tracking(arc: Any, sc: Scenario, Ts: float) -> dict[str, Any]:
    """``max |x|`` on the metrics grid and the RMS of ``x - c`` over the late window."""
    from hybrid_oc.metrics import grid

    tk = grid(arc.t_final, Ts)
    with np.errstate(over="ignore", invalid="ignore"):
        x = arc.x(tk)
        c = np.asarray(arc.c(tk), dtype=float)
        finite = bool(np.all(np.isfinite(x)))
        mx = float(np.max(np.abs(x))) if finite else math.inf
        w = tk >= (1.0 - LATE) * sc.horizon
        late = float(np.sqrt(np.mean((x[w] - c[w, None]) ** 2))) if w.any() and finite else math.inf
    return {"max_abs_x": mx, "late_err": late, "diverged": bool(not finite or mx > DIVERGED_X)}


def _band(sc: Scenario, samples: int, perturb: float, Ts: float) -> dict[str, Any]:
    from hybrid_oc.sensitivity import run_sensitivity

    variants = {"Ts": []} if sc.engine == "sampled" else None  # x0 family only: bounded cost
    res = run_sensitivity(
        sc,
        perturb=perturb,
        samples=samples,
        engine=sc.engine,
        horizons_perturb=None,
        variants=variants,
        metrics_Ts=Ts,
        workers=None,
    )
    members = [res.nominal, *[m for m in res.members if m["family"] == "x0"]]
    out: dict[str, Any] = {"members": len(members), "failed": len(res.failed)}
    for k in ("events", "rmse", "effort", "peak_u"):
        vals = [_finite((m.get("metrics") or {}).get(k)) for m in members]
        vals = [v for v in vals if v is not None]
        out[f"{k}_lo"] = min(vals) if vals else None
        out[f"{k}_hi"] = max(vals) if vals else None
    nm = res.nominal.get("metrics") or {}
    out["events"] = nm.get("events")
    out["rmse"] = nm.get("rmse")
    dep = res.distributions.get("x0", {}).get("departure", {})
    out["departed"] = dep.get("departed")
    out["earliest_departure"] = dep.get("earliest")
    out["termination"] = res.nominal.get("termination")
    return out


# --------------------------------------------------------------------------- cache
COLUMNS = {
    "key": str,
    "kind": str,
    "setting": str,
    "law": str,
    "rule": str,
    "variant": str,
    "primary": bool,
    "engine": str,
    "status": str,
    "error": str,
    "termination": str,
    "t_final": float,
    "events": int,
    "rmse": float,
    "effort": float,
    "peak_u": float,
    "rmse_exact": float,
    "effort_exact": float,
    "events_per_node": str,
    "bound": str,
    "bound_ratio": float,
    "bound_violations": int,
    "eta_source": str,
    "accumulation": bool,
    "accumulation_reason": str,
    "min_tau": float,
    "tau_at_Ts": int,
    "intervals": int,
    "members": int,
    "failed": int,
    "events_lo": float,
    "events_hi": float,
    "rmse_lo": float,
    "rmse_hi": float,
    "effort_lo": float,
    "effort_hi": float,
    "peak_u_lo": float,
    "peak_u_hi": float,
    "departed": int,
    "earliest_departure": float,
    "wall_time": float,
    "cpu_time": float,
    "max_abs_x": float,
    "late_err": float,
    "diverged": bool,
}


def _to_cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool | np.bool_):
        return str(bool(v))
    if isinstance(v, float | np.floating):
        return repr(float(v)) if math.isfinite(v) else ""
    return str(v)


def _from_cell(col: str, s: str) -> Any:
    if s == "":
        return None
    typ = COLUMNS.get(col, str)
    if typ is bool:
        return s == "True"
    if typ is int:
        return int(float(s))
    if typ is float:
        return float(s)
    return s


def read_cache(path: Path) -> dict[str, dict[str, Any]]:
    """Rows of the cache by key (rows of other column sets or cut short are dropped)."""
    if not path.exists():
        return {}
    rows = {}
    with path.open(newline="") as fh:
        for r in csv.DictReader(fh):
            if None in r or any(v is None for v in r.values()) or not r.get("key"):
                continue  # a line cut by a crash
            rows[r["key"]] = {c: _from_cell(c, r.get(c, "")) for c in COLUMNS}
    return rows


class _CacheWriter:
    """Append rows to the CSV, flushed and fsynced one by one; an fcntl lock keeps it single-writer."""

    def __init__(self, path: Path) -> None:
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = open(path.with_suffix(".csv.lock"), "w")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock.close()
            raise ConfigError(
                f"another run holds the lock on {path}; wait for it or use another --out."
            ) from None

    def rewrite(self, rows: Sequence[Mapping[str, Any]]) -> None:
        tmp = self.path.with_suffix(".csv.tmp")
        with tmp.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(COLUMNS), lineterminator="\n")
            w.writeheader()
            for r in rows:
                w.writerow({c: _to_cell(r.get(c)) for c in COLUMNS})
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)

    def append(self, row: Mapping[str, Any]) -> None:
        with self.path.open("a", newline="") as fh:
            csv.DictWriter(fh, fieldnames=list(COLUMNS), lineterminator="\n").writerow(
                {c: _to_cell(row.get(c)) for c in COLUMNS}
            )
            fh.flush()
            os.fsync(fh.fileno())

    def close(self) -> None:
        Path(self._lock.name).unlink(missing_ok=True)
        self._lock.close()


def _row_of(task: Task, result: Mapping[str, Any]) -> dict[str, Any]:
    row = {c: None for c in COLUMNS}
    row.update(result)
    row.update(
        key=task.key,
        kind=task.kind,
        setting=task.setting,
        law=task.law,
        rule=task.variant.rule,
        variant=task.variant.name,
        primary=task.variant.primary,
    )
    return {c: _from_cell(c, _to_cell(row.get(c))) for c in COLUMNS}  # the values a re-read would give


# --------------------------------------------------------------------------- statistics
def pareto_mask(xs: Sequence[float | None], ys: Sequence[float | None]) -> list[bool]:
    """Non-dominated points (both coordinates minimised); non-finite points are never on the front."""
    pts = [(_finite(x), _finite(y)) for x, y in zip(xs, ys, strict=True)]
    out = []
    for i, (x, y) in enumerate(pts):
        if x is None or y is None:
            out.append(False)
            continue
        dom = any(
            j != i and a is not None and b is not None and a <= x and b <= y and (a < x or b < y)
            for j, (a, b) in enumerate(pts)
        )
        out.append(not dom)
    return out


def _quart(vals: Sequence[Any]) -> tuple[float, float, float] | None:
    v = np.asarray([f for f in (_finite(x) for x in vals) if f is not None], float)
    if v.size == 0:
        return None
    q = np.quantile(v, [0.25, 0.5, 0.75])
    return float(q[0]), float(q[1]), float(q[2])


def _usable(r: Mapping[str, Any] | None) -> bool:
    return r is not None and r.get("status") in ("ok", "terminated") and _finite(r.get("rmse")) is not None


def _healthy(r: Mapping[str, Any] | None) -> bool:
    """Usable, and neither diverged nor "not tracking" (``health`` set by :func:`summarise`)."""
    return _usable(r) and r.get("health") == "ok"


# --------------------------------------------------------------------------- pipeline
def comparators(cfg: Config) -> dict[str, Any]:
    """Run (or resume) everything into ``cfg.out``; returns the numbers written to the markdown."""
    t_all = time.perf_counter()
    from hybrid_oc.engines import ENGINE_TRIGGERS

    engines = resolve_engines(cfg.engine)
    trig_snapshot = {k: list(v) for k, v in ENGINE_TRIGGERS.items()}
    out = Path(cfg.out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    cache_path = out / "_cache" / "comparators.csv"
    tasks = build_tasks(cfg, engines)
    writer = _CacheWriter(cache_path)
    try:
        cached = read_cache(cache_path)
        done = {k: r for k, r in cached.items() if r.get("status") in ("ok", "terminated")}
        writer.rewrite(list(done.values()))  # drops failed and damaged rows: they are re-run
        t_runs = time.perf_counter()
        rows = {t.key: done[t.key] for t in tasks if t.key in done}
        n_run = _execute([t for t in tasks if t.key not in done], cfg, writer, rows, engines)
        # phase 2: flagged runs of the sampled engine once more at Ts = TS_CHECK
        checks = tscheck_tasks(engines, tasks, rows, healths(tasks, rows))
        rows.update({t.key: done[t.key] for t in checks if t.key in done})
        n_run += _execute([t for t in checks if t.key not in done], cfg, writer, rows, engines, "Ts check")
        tasks = [*tasks, *checks]
        t_runs = time.perf_counter() - t_runs
    finally:
        writer.close()
    res = summarise(cfg, tasks, rows, engines)
    t_fig = time.perf_counter()
    res["figures"] = make_figures(cfg, res)
    t_fig = time.perf_counter() - t_fig
    md = markdown(cfg, res, trig_snapshot)
    (out / "comparators.md").write_text(md)
    res["timing"] = {
        "runs": t_runs,
        "figures": t_fig,
        "total": time.perf_counter() - t_all,
        "wall_seconds_of_rows": float(sum((r.get("wall_time") or 0.0) for r in rows.values())),
        "cpu_seconds_of_rows": float(sum((r.get("cpu_time") or 0.0) for r in rows.values())),
        "rows_with_cpu_time": sum(1 for r in rows.values() if r.get("cpu_time") is not None),
        "tasks": len(tasks),
        "run_now": n_run,
        "workers": cfg.workers,
    }
    res["engine_triggers"] = trig_snapshot
    data = {k: v for k, v in res.items() if k != "_examples"}
    (out / "comparators.json").write_text(json.dumps(_jsonable(data), indent=1, allow_nan=False) + "\n")
    return res


def _execute(
    todo: Sequence[Task],
    cfg: Config,
    writer: _CacheWriter,
    rows: dict[str, dict[str, Any]],
    engines: Mapping[str, str],
    what: str = "",
) -> int:
    """Run ``todo`` in the process pool (longest first), appending each finished row to the cache."""
    todo = sorted(todo, key=lambda t: -t.cost)
    if cfg.progress and (todo or not what):
        print(
            f"comparators{' ' + what if what else ''}: {len(todo)} tasks to run on {cfg.workers} workers"
            f" ({len(rows)} cached; engines: {dict(engines)})",
            file=sys.stderr,
            flush=True,
        )
    if not todo:
        return 0
    with cf.ProcessPoolExecutor(max_workers=cfg.workers) as pool:
        futs = {pool.submit(run_task, t.payload()): t for t in todo}
        for k, fut in enumerate(cf.as_completed(futs), 1):
            t = futs[fut]
            try:
                res = fut.result()
            except Exception as exc:  # a dead worker
                res = {"status": "error", "error": f"{type(exc).__name__}: {exc}"}
            row = _row_of(t, res)
            rows[t.key] = row
            if row["status"] != "error":
                writer.append(row)
            if cfg.progress:
                msg = (
                    f"events {row['events']} RMSE {row['rmse']:.4g}"
                    if _usable(row)
                    else f"{row['status']}: {row['error']}"
                )
                print(
                    f"[{k}/{len(todo)}] {t.kind} {t.setting} {t.law} {t.variant.rule} {t.variant.name}: "
                    f"{msg} ({row['wall_time']:.1f} s)",
                    file=sys.stderr,
                    flush=True,
                )
    return len(todo)


def _health(r: Mapping[str, Any] | None, base_late: float | None, delta: float) -> str | None:
    """``"diverged"``, ``"stopped: <cause>"``, ``"not tracking"``, ``"ok"``, or ``None`` without metrics."""
    if r is None or r.get("status") not in ("ok", "terminated"):
        return None
    if r.get("diverged") or r.get("termination") == "state_not_finite":
        return "diverged"
    if r.get("termination") not in (None, "t_reached_end"):
        return f"stopped: {r['termination']}"  # metrics over a shorter horizon: not comparable
    le = _finite(r.get("late_err"))
    if le is not None and base_late is not None and le > NOT_TRACKING * base_late + delta:
        return "not tracking"
    return "ok" if _usable(r) else None


def healths(tasks: Sequence[Task], rows: Mapping[str, Mapping[str, Any]]) -> dict[str, str | None]:
    """Health of every run and Ts-check row, against the constant rule of the same setting and law."""
    base: dict[tuple[str, str], float | None] = {}
    for t in tasks:
        if t.kind == "run" and t.variant.rule == "constant":
            r = rows.get(t.key)
            base[(t.setting, t.law)] = _finite(r.get("late_err")) if r else None
    return {
        t.key: _health(rows.get(t.key), base.get((t.setting, t.law)), t.delta)
        for t in tasks
        if t.kind in ("run", "tscheck")
    }


def tscheck_tasks(
    engines: Mapping[str, str],
    tasks: Sequence[Task],
    rows: Mapping[str, Mapping[str, Any]],
    health: Mapping[str, str | None],
) -> list[Task]:
    """Up to MAX_TSCHECK flagged primary runs of the sampled engine, one per rule and law, at Ts = TS_CHECK."""
    out: list[Task] = []
    seen: set[tuple[str, str]] = set()
    for t in tasks:
        if t.kind != "run" or not t.variant.primary or health.get(t.key) not in ("diverged", "not tracking"):
            continue
        if engines["examples" if t.setting in EXAMPLES else "graphs"] != "sampled":
            continue
        if (t.variant.rule, t.law) in seen:
            continue
        seen.add((t.variant.rule, t.law))
        spec = RunSpec(
            t.spec.base,
            {**t.spec.overrides, "Ts": TS_CHECK},
            engine=t.spec.engine,
            Ts=t.spec.Ts,
            label=f"{t.spec.label} Ts={TS_CHECK:g}",
        )
        out.append(replace(t, kind="tscheck", spec=spec, cost=t.cost / TS_CHECK * 1e-3))
        if len(out) >= MAX_TSCHECK:
            break
    return out


def _rel(p: Path) -> str:
    try:
        return str(Path(p).resolve().relative_to(HERE.parent))
    except ValueError:
        return str(p)


def _jsonable(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, Path):
        return str(v)
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


# --------------------------------------------------------------------------- summaries
def summarise(
    cfg: Config, tasks: Sequence[Task], rows: Mapping[str, Mapping[str, Any]], engines: Mapping[str, str]
) -> dict[str, Any]:
    """Tables, fronts, counts and the statements, from the rows of ``tasks``."""
    runs: list[dict[str, Any]] = []
    bands: dict[tuple[str, str, str], dict[str, Any]] = {}
    checks: list[dict[str, Any]] = []
    health = healths(tasks, rows)
    for t in tasks:
        r = rows.get(t.key) or {"status": "missing", "error": "not run"}
        r = {
            **r,
            "setting": t.setting,
            "law": t.law,
            "rule": t.variant.rule,
            "variant": t.variant.name,
            "primary": t.variant.primary,
            "params": t.variant.params,
            "scenario": t.spec.base_label(),
            "kind": t.kind,
        }
        if t.kind in ("run", "tscheck"):
            r["health"] = health.get(t.key)
            base = next(
                (
                    rows.get(u.key)
                    for u in tasks
                    if u.kind == "run"
                    and u.variant.rule == "constant"
                    and (u.setting, u.law) == (t.setting, t.law)
                ),
                None,
            )
            r["late_base"] = base.get("late_err") if base else None
        if t.kind == "band":
            bands[(t.setting, t.law, t.variant.rule)] = r
        elif t.kind == "tscheck":
            checks.append(r)
        else:
            runs.append(r)
    for c in checks:
        orig = next(
            (r for r in runs if r["primary"] and all(r[k] == c[k] for k in ("setting", "law", "rule"))), None
        )
        c["health_1ms"] = orig.get("health") if orig else None
        c["max_abs_x_1ms"] = orig.get("max_abs_x") if orig else None
        c["late_err_1ms"] = orig.get("late_err") if orig else None
    examples: dict[str, Any] = {}
    for ex in EXAMPLES:
        pts = [r for r in runs if r["setting"] == ex]
        prim = {(r["law"], r["rule"]): r for r in pts if r["primary"]}
        for (law, rule), r in prim.items():
            b = bands.get((ex, law, rule))
            r["band"] = (
                {k: [b.get(f"{k}_lo"), b.get(f"{k}_hi")] for k in ("events", "rmse", "effort", "peak_u")}
                if b and b.get("status") == "ok"
                else None
            )
            if b and b.get("status") == "ok":
                r["band"].update(
                    members=b.get("members"),
                    failed=b.get("failed"),
                    departed=b.get("departed"),
                    earliest_departure=b.get("earliest_departure"),
                    nominal_matches=(
                        b.get("events") == r.get("events")
                        and _finite(b.get("rmse")) == _finite(r.get("rmse"))
                    ),
                )
        ok = [r for r in pts if _healthy(r)]  # a run that diverges or does not track is never on a front
        fe = pareto_mask([r["events"] for r in ok], [r["rmse"] for r in ok])
        fu = pareto_mask([r["effort"] for r in ok], [r["rmse"] for r in ok])
        for r, a, b in zip(ok, fe, fu, strict=True):
            r["front_events"], r["front_effort"] = a, b
        examples[ex] = {"points": pts, "primary": prim}
    graph_ids = sorted({r["setting"] for r in runs if r["setting"].startswith("graph")})
    per_graph: dict[str, dict[tuple[str, str], dict[str, Any]]] = {
        g: {(r["law"], r["rule"]): r for r in runs if r["setting"] == g} for g in graph_ids
    }
    gstats = graph_statistics(per_graph)
    res: dict[str, Any] = {
        "schema": SCHEMA,
        "config": {k: (_rel(v) if isinstance(v, Path) else v) for k, v in cfg.__dict__.items()},
        "engines": dict(engines),
        "examples": {ex: {"points": v["points"]} for ex, v in examples.items()},
        "graphs": {"ids": graph_ids, "rows": [r for r in runs if r["setting"].startswith("graph")], **gstats},
        "graph_meta": [_graph_meta(g, cfg) for g in range(cfg.graphs)],
        "conditions": rule_condition_table(cfg),
        "sigma_condition": sigma_condition_table(cfg),
        "tscheck": checks,
    }
    res["statements"] = statements(res, examples, gstats)
    res["_examples"] = examples  # for the markdown (not written to JSON)
    return res


def _degrees(net: Any) -> np.ndarray:
    return np.bincount(np.asarray(net.src), minlength=net.n)


def _graph_meta(g: int, cfg: Config) -> dict[str, Any]:
    net = graph_scenario(g, "setc", cfg.graph_horizon).network
    deg = _degrees(net)
    return {
        "id": f"graph{g:02d}",
        "n": net.n,
        "edges": int(net.m // 2),
        "leader": int(net.leaders[0]),
        "leader_degree": int(deg[net.leaders[0]]),
        "max_degree": int(deg.max()),
    }


def sigma_condition_table(cfg: Config) -> list[dict[str, Any]]:
    """Dimarogonas et al.'s guarantee needs ``sigma < 1/(2 d_max)`` (trigger docstring's mapping, sigma_i -> 1)."""
    rows = []
    sigmas = (0.1, 0.25, 0.5) if cfg.pareto else (0.25,)
    for ex, names in EXAMPLES.items():
        d = int(_degrees(hoc.get_scenario(names[0]).network).max())
        rows.append(
            {
                "setting": ex,
                "max_degree": d,
                "bound": 1 / (2 * d),
                "holds": {f"{v:g}": bool(v < 1 / (2 * d)) for v in sigmas},
            }
        )
    ds = [
        int(_degrees(graph_scenario(g, "setc", cfg.graph_horizon).network).max()) for g in range(cfg.graphs)
    ]
    if ds:
        rows.append(
            {
                "setting": "graphs",
                "max_degree": [min(ds), max(ds)],
                "bound": [1 / (2 * max(ds)), 1 / (2 * min(ds))],
                "holds": {"0.25": sum(1 for d in ds if 0.25 < 1 / (2 * d))},
                "of": len(ds),
            }
        )
    return rows


def graph_statistics(per_graph: Mapping[str, Mapping[tuple[str, str], Mapping[str, Any]]]) -> dict[str, Any]:
    """Median and IQR per rule and law, and the per-graph win and Pareto counts."""
    table: dict[str, dict[str, Any]] = {}
    wins = {
        law: {
            k: {r: 0 for r in RULES}
            for k in (
                "fewest_events",
                "lowest_rmse",
                "lowest_effort",
                "lowest_peak_u",
                "pareto",
                "pareto_all",
            )
        }
        for law in LAWS
    }
    compare: dict[str, dict[str, Any]] = {}
    n_graphs = {law: 0 for law in LAWS}
    for law in LAWS:
        for rule in RULES:
            rs = [per_graph[g].get((law, rule)) for g in per_graph]
            ok = [r for r in rs if _usable(r)]
            table[f"{law}/{rule}"] = {
                "law": law,
                "rule": rule,
                "n": len(ok),
                "of": len(rs),
                **{k: _quart([r[k] for r in ok]) for k in ("events", "rmse", "effort", "peak_u")},
                "not_t_end": sum(1 for r in rs if r and r.get("termination") not in (None, "t_reached_end")),
                "failed": sum(1 for r in rs if not r or r.get("status") in ("error", "missing")),
                "bound_holds": sum(1 for r in ok if r.get("bound") == "holds"),
                "bound_fails": sum(1 for r in ok if r.get("bound") == "fails"),
                "bound_none": sum(1 for r in ok if r.get("bound") == "none"),
                "accumulation": sum(1 for r in ok if r.get("accumulation")),
                "zeno_stop": sum(1 for r in rs if r and r.get("termination") == "zeno_suspected"),
                "chatter_runs": sum(1 for r in ok if (r.get("tau_at_Ts") or 0) > 0),
                "chatter_fraction": _quart(
                    [(r.get("tau_at_Ts") or 0) / max(r.get("intervals") or 1, 1) for r in ok]
                ),
                "diverged": [
                    g for g in per_graph if (per_graph[g].get((law, rule)) or {}).get("health") == "diverged"
                ],
                "not_tracking": [
                    g
                    for g in per_graph
                    if (per_graph[g].get((law, rule)) or {}).get("health") == "not tracking"
                ],
                "stopped": [
                    g
                    for g in per_graph
                    if str((per_graph[g].get((law, rule)) or {}).get("health") or "").startswith("stopped")
                ],
            }
    for cells in per_graph.values():
        allpts = [(law, rule, cells.get((law, rule))) for law in LAWS for rule in RULES]
        allpts = [(law, rule, r) for law, rule, r in allpts if _healthy(r)]
        mask_all = pareto_mask([r["events"] for *_, r in allpts], [r["rmse"] for *_, r in allpts])
        for (law, rule, _), m in zip(allpts, mask_all, strict=True):
            if m:
                wins[law]["pareto_all"][rule] += 1
        for law in LAWS:
            pts = [(rule, cells.get((law, rule))) for rule in RULES]
            if not all(_usable(r) for _, r in pts):
                continue  # a graph counts only when every rule ran under this law
            n_graphs[law] += 1
            pts = [
                (rule, r) for rule, r in pts if _healthy(r)
            ]  # a rule that fails on the graph cannot win it
            if not pts:
                continue
            for key, col in (
                ("fewest_events", "events"),
                ("lowest_rmse", "rmse"),
                ("lowest_effort", "effort"),
                ("lowest_peak_u", "peak_u"),
            ):
                best = min(float(r[col]) for _, r in pts)
                for rule, r in pts:
                    if float(r[col]) == best:  # ties: every tied rule counts
                        wins[law][key][rule] += 1
            for (rule, _), m in zip(
                pts, pareto_mask([r["events"] for _, r in pts], [r["rmse"] for _, r in pts]), strict=True
            ):
                if m:
                    wins[law]["pareto"][rule] += 1
    for rule in RULES:
        pairs = [(cells.get(("setc", rule)), cells.get(("petc", rule))) for cells in per_graph.values()]
        pairs = [(s, p) for s, p in pairs if _healthy(s) and _healthy(p)]
        compare[rule] = {
            "n": len(pairs),
            "petc_lower_rmse": sum(1 for s, p in pairs if p["rmse"] < s["rmse"]),
            "petc_more_events": sum(1 for s, p in pairs if p["events"] > s["events"]),
            "petc_more_effort": sum(1 for s, p in pairs if p["effort"] > s["effort"]),
            "rmse_ratio": _quart([p["rmse"] / s["rmse"] for s, p in pairs]),
            "events_ratio": _quart([p["events"] / max(s["events"], 1) for s, p in pairs]),
            "effort_ratio": _quart([p["effort"] / s["effort"] for s, p in pairs if s["effort"] > 0]),
        }
    return {"table": table, "wins": wins, "n_graphs": n_graphs, "petc_vs_setc": compare}


def rule_condition_table(cfg: Config) -> list[dict[str, Any]]:
    """Seyboth et al.'s ``alpha < min Re lambda(L + K D)`` per setting and law (an indication for PETC)."""
    from analysis.triggers import exponential_rate_condition

    rows = []
    alphas = (1.0, 0.25, 0.1) if cfg.pareto else (1.0,)
    for ex, names in EXAMPLES.items():
        for law, name in zip(LAWS, names, strict=True):
            sc = hoc.get_scenario(name)
            w = sc.coupling.a if law == "setc" else sc.coupling.a_min
            rate = exponential_rate_condition(
                {"kind": "exponential", "c0": sc.delta, "c1": 4 * sc.delta, "alpha": 1.0}, sc.network, w
            ).bound
            rows.append(
                {
                    "setting": ex,
                    "law": law,
                    "weights": w,
                    "rate": rate,
                    "holds": {f"{a:g}": bool(a < rate) for a in alphas},
                }
            )
    for law in LAWS:
        rates = []
        w = GRAPH_LAWS["setc"]["a"] if law == "setc" else GRAPH_LAWS["petc"]["a_min"]
        for g in range(cfg.graphs):
            sc = graph_scenario(g, law, cfg.graph_horizon)
            rates.append(
                exponential_rate_condition(
                    {"kind": "exponential", "c0": 0.05, "c1": 0.2, "alpha": 1.0}, sc.network, w
                ).bound
            )
        q = _quart(rates)
        rows.append(
            {
                "setting": "graphs",
                "law": law,
                "weights": w,
                "rate": q,
                "holds": {"1": sum(1 for r in rates if 1.0 < r)},
                "of": len(rates),
            }
        )
    return rows


# --------------------------------------------------------------------------- statements
def _names(rules: Sequence[str]) -> str:
    labs = [RULE_LABEL[r] for r in rules]
    return labs[0] if len(labs) == 1 else ", ".join(labs[:-1]) + " and " + labs[-1]


def _fmt_metric(key: str, v: Any) -> str:
    f = _finite(v)
    if f is None:
        return "n/a"
    if key == "events":
        return f"{f:.0f}" if f == round(f) else f"{f:.1f}"
    if abs(f) >= 1e5:
        return f"{f:.3g}"
    if key == "peak_u":
        return f"{f:.3f}"
    if key == "ratio":
        return f"{f:.2f}"
    return f"{f:.4f}"


METRIC_WORD = {
    "events": "the fewest events",
    "rmse": "the lowest RMSE",
    "effort": "the lowest effort E",
    "peak_u": "the lowest peak |u|",
}


def _example_winner(prim: Mapping[tuple[str, str], Mapping[str, Any]], law: str, key: str) -> str | None:
    """Best healthy rule in ``key`` on one example and law, and whether the bands resolve it."""
    pts = [(rule, prim.get((law, rule))) for rule in RULES]
    pts = [(rule, r) for rule, r in pts if _healthy(r)]
    if len(pts) < 2:
        return None
    pts.sort(key=lambda p: float(p[1][key]))
    best = float(pts[0][1][key])
    winners = [rule for rule, r in pts if float(r[key]) == best]
    rest = [(rule, r) for rule, r in pts if rule not in winners]
    s = f"{_names(winners)} {'has' if len(winners) == 1 else 'have'} {METRIC_WORD[key]} ({_fmt_metric(key, best)}"
    if rest:
        s += f"; next: {RULE_LABEL[rest[0][0]]}, {_fmt_metric(key, rest[0][1][key])}"
    s += ")"
    # robustness: does the winner's band stay below every other rule's band?
    bw = [prim[(law, w)].get("band") for w in winners]
    if rest and all(b for b in bw) and all(r.get("band") for _, r in rest):
        hi = max(b[key][1] for b in bw)
        clash = [
            rule
            for rule, r in rest
            if r["band"][key][0] is not None and hi is not None and r["band"][key][0] <= hi
        ]
        if clash:
            s += f", but its band overlaps that of {_names(clash)}: not resolved at the 1e-6 perturbation"
        else:
            s += ", outside every other rule's band"
    return s


def statements(
    res: Mapping[str, Any], examples: Mapping[str, Any], gstats: Mapping[str, Any]
) -> dict[str, list[str]]:
    """The "which rule wins where" sentences, each computed from the numbers."""
    out: dict[str, list[str]] = {
        "examples": [],
        "pareto": [],
        "graphs": [],
        "laws": [],
        "zeno": [],
        "bounds": [],
        "health": [],
    }
    for ex, data in examples.items():
        prim = data["primary"]
        for law in LAWS:
            parts = [
                p
                for p in (_example_winner(prim, law, k) for k in ("events", "rmse", "effort", "peak_u"))
                if p
            ]
            bad = [
                rule
                for rule in RULES
                if _usable(prim.get((law, rule))) and not _healthy(prim.get((law, rule)))
            ]
            if bad:
                parts.append(
                    f"not ranked: {_names(bad)} ("
                    + ", ".join(prim[(law, rule)]["health"] for rule in bad)
                    + ")"
                )
            if parts:
                out["examples"].append(f"{EX_TITLE[ex]}, {LAW_LABEL[law]}: " + "; ".join(parts) + ".")
        ok = [r for r in data["points"] if _healthy(r)]
        for key, word in (("front_events", "events vs RMSE"), ("front_effort", "E vs RMSE")):
            front = [r for r in ok if r.get(key)]
            front.sort(key=lambda r: float(r["rmse"]))
            desc = ", ".join(f"{RULE_LABEL[r['rule']]} {r['variant']} ({LAW_LABEL[r['law']]})" for r in front)
            by_law = {law: sum(1 for r in front if r["law"] == law) for law in LAWS}
            by_rule = {}
            for r in front:
                by_rule[r["rule"]] = by_rule.get(r["rule"], 0) + 1
            top = sorted(by_rule.items(), key=lambda kv: (-kv[1], RULES.index(kv[0])))
            out["pareto"].append(
                f"{EX_TITLE[ex]}, {word}: {len(front)} of {len(ok)} points are on the front "
                f"({by_law['setc']} SETC, {by_law['petc']} PETC; by rule: "
                + ", ".join(f"{RULE_LABEL[r]} {k}" for r, k in top)
                + f"), from lowest RMSE: {desc}."
            )
        # law comparison per rule on the example
        for rule in RULES:
            s, p = prim.get(("setc", rule)), prim.get(("petc", rule))
            if _healthy(s) and _healthy(p):
                out["laws"].append(
                    f"{EX_TITLE[ex]}, {RULE_LABEL[rule]}: PETC changes RMSE by {100 * (p['rmse'] / s['rmse'] - 1):+.0f} %, "
                    f"events by {100 * (p['events'] / max(s['events'], 1) - 1):+.0f} %, E by "
                    f"{100 * (p['effort'] / s['effort'] - 1):+.0f} %, peak |u| by {100 * (p['peak_u'] / s['peak_u'] - 1):+.0f} %."
                )
    wins, ng = gstats["wins"], gstats["n_graphs"]
    for law in LAWS:
        if not ng[law]:
            continue
        for key, word in (
            ("fewest_events", "the fewest events"),
            ("lowest_rmse", "the lowest RMSE"),
            ("lowest_effort", "the lowest E"),
            ("lowest_peak_u", "the lowest peak |u|"),
            ("pareto", "a Pareto-optimal point (events vs RMSE among the five rules)"),
        ):
            cnt = sorted(wins[law][key].items(), key=lambda kv: (-kv[1], RULES.index(kv[0])))
            lead = cnt[0]
            others = ", ".join(f"{RULE_LABEL[r]} {k}" for r, k in cnt[1:] if k)
            out["graphs"].append(
                f"Under {LAW_LABEL[law]}, the {RULE_PHRASE[lead[0]]} has {word} on {lead[1]} of {ng[law]} graphs"
                + (
                    f" (counting ties for every tied rule; the others: {others})"
                    if others
                    else " (no other rule on any)"
                )
                + "."
            )
    cmp_ = gstats["petc_vs_setc"]
    for rule in RULES:
        c = cmp_[rule]
        if c["n"] and c["rmse_ratio"] and c["events_ratio"]:
            out["laws"].append(
                f"Random graphs, {RULE_LABEL[rule]}: PETC has the lower RMSE on {c['petc_lower_rmse']} of {c['n']} graphs "
                f"(median RMSE ratio PETC/SETC {c['rmse_ratio'][1]:.2f}), more events on {c['petc_more_events']} "
                f"(median ratio {c['events_ratio'][1]:.2f}) and more E on {c['petc_more_effort']}"
                + (f" (median ratio {c['effort_ratio'][1]:.2f})" if c["effort_ratio"] else "")
                + "."
            )
    # Zeno risk of the relative rule without a floor, and the bounds
    allruns = [r for ex in examples.values() for r in ex["points"]] + list(res["graphs"]["rows"])
    out["health"] = _health_statements(res, examples, allruns)
    for rule in ("relative-nofloor", "relative"):
        for law in LAWS:
            for eng in sorted({r.get("engine") for r in allruns if r.get("engine")}):
                sub = [
                    r
                    for r in allruns
                    if r["rule"] == rule and r["primary"] and r["law"] == law and r.get("engine") == eng
                ]
                if not sub:
                    continue
                where = sorted({"Examples 1-2" if r["setting"] in EXAMPLES else "random graphs" for r in sub})
                stops = [r for r in sub if r.get("termination") == "zeno_suspected"]
                acc = sum(1 for r in sub if r.get("accumulation"))
                s = (
                    f"{RULE_LABEL[rule]}, {LAW_LABEL[law]}, {eng} engine ({' and '.join(where)}): {len(stops)} of"
                    f" {len(sub)} runs stopped with zeno_suspected"
                    + (
                        " ("
                        + ", ".join(f"{r['setting']} at t = {_fmt_sci(r.get('t_final'))} s" for r in stops)
                        + ")"
                        if stops
                        else ""
                    )
                    + f", accumulation_report flags {acc}"
                )
                if eng == "sampled":
                    chat = [r for r in sub if (r.get("tau_at_Ts") or 0) > 0]
                    frac = _quart([(r.get("tau_at_Ts") or 0) / max(r.get("intervals") or 1, 1) for r in chat])
                    s += (
                        f"; in {len(chat)} runs some node broadcasts at consecutive samples (inter-event time = Ts)"
                        + (f", median share of such intervals {100 * frac[1]:.1f} %" if frac else "")
                    )
                min_tau = min(
                    (float(r["min_tau"]) for r in sub if _finite(r.get("min_tau")) is not None), default=None
                )
                if min_tau is not None:
                    s += f"; smallest inter-event time {min_tau:.3g} s"
                out["zeno"].append(s + ".")
    with_b = [r for r in allruns if _usable(r) and r.get("bound") in ("holds", "fails")]
    fails = [r for r in with_b if r.get("bound") == "fails"]
    none = [r for r in allruns if _usable(r) and r.get("bound") == "none"]
    if with_b:
        s = (
            f"The rule's own inter-event bound holds on {len(with_b) - len(fails)} of the {len(with_b)} runs whose rule "
            f"has one"
        )
        if fails:
            s += (
                " and fails on "
                + ", ".join(
                    f"{r['setting']} {LAW_LABEL[r['law']]} {RULE_LABEL[r['rule']]} {r['variant']}"
                    for r in fails[:8]
                )
                + (" ..." if len(fails) > 8 else "")
            )
        s += f"; {len(none)} runs (relative rule without a floor) have no bound to check."
        out["bounds"].append(s)
    return out


def _health_statements(
    res: Mapping[str, Any], examples: Mapping[str, Any], allruns: Sequence[Mapping[str, Any]]
) -> list[str]:
    """Which rules diverge or stop tracking, where, and whether it survives a finer Ts."""
    out = []
    meta = {m["id"]: m for m in res["graph_meta"]}
    n_g = len(res["graphs"]["ids"])
    for law in LAWS:
        for rule in RULES:
            rs = [r for r in allruns if r["law"] == law and r["rule"] == rule and r["primary"]]
            kinds = sorted({r.get("health") for r in rs if r["setting"] in meta} - {None, "ok"})
            g_bad = {
                h: [r["setting"] for r in rs if r["setting"] in meta and r.get("health") == h] for h in kinds
            }
            ex_bad = [
                f"{EX_TITLE[r['setting']]} ({r['health']})"
                for r in rs
                if r["setting"] in EXAMPLES and r.get("health") not in (None, "ok")
            ]
            if not (g_bad or ex_bad):
                continue
            bits = []
            for h, gs in g_bad.items():
                if gs:
                    degs = sorted(meta[g]["leader_degree"] for g in gs)
                    bits.append(
                        f"{h} on {len(gs)} of {n_g} graphs ({', '.join(gs)}; leader degree "
                        + ", ".join(str(d) for d in degs)
                        + ")"
                    )
            if ex_bad:
                bits.append("on " + ", ".join(ex_bad))
            out.append(f"{LAW_LABEL[law]}, the {RULE_PHRASE[rule]}: " + "; ".join(bits) + ".")
    extras = [
        r
        for ex in examples.values()
        for r in ex["points"]
        if not r["primary"] and _usable(r) and r.get("health") != "ok"
    ]
    if extras:
        out.append(
            "Pareto values that fail: "
            + ", ".join(
                f"{EX_TITLE[r['setting']]} {LAW_LABEL[r['law']]} {RULE_LABEL[r['rule']]} {r['variant']} ({r['health']},"
                f" max |x| {_fmt_sci(r.get('max_abs_x'))})"
                for r in extras
            )
            + "."
        )
    if meta:
        degs = [m["leader_degree"] for m in meta.values()]
        out.append(
            f"For reference, the leader's degree over the {len(degs)} graphs: "
            + ", ".join(f"{d}: {degs.count(d)} graphs" for d in sorted(set(degs)))
            + "."
        )
    checks = res.get("tscheck") or []
    if checks:
        same = [c for c in checks if c.get("health") not in (None, "ok")]
        out.append(
            f"Re-run at Ts = {TS_CHECK * 1e3:g} ms (a quarter of the paper's sample time), {len(same)} of the"
            f" {len(checks)} flagged runs re-checked are flagged again: "
            + "; ".join(
                f"{c['setting']} {LAW_LABEL[c['law']]} {RULE_LABEL[c['rule']]}: {c.get('health_1ms')} at 1 ms"
                f" (max |x| {_fmt_sci(c.get('max_abs_x_1ms'))}, late error {_fmt_sci(c.get('late_err_1ms'))}),"
                f" {c.get('health')} at {TS_CHECK * 1e3:g} ms (max |x| {_fmt_sci(c.get('max_abs_x'))},"
                f" late error {_fmt_sci(c.get('late_err'))})"
                for c in checks
            )
            + (
                ". The failures are not an artefact of the 1 ms sampling."
                if len(same) == len(checks)
                else "."
            )
        )
    elif any(r.get("health") in ("diverged", "not tracking") for r in allruns):
        out.append("No flagged run was re-checked at a finer Ts (the engine is not the sampled one).")
    return out


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %" if 100 * x < 10 else f"{100 * x:.0f} %"


def _fmt_sci(v: Any) -> str:
    f = _finite(v)
    if f is None:
        return "inf"
    return f"{f:.3g}"


# --------------------------------------------------------------------------- figures
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


MARKERS = {"constant": "o", "exponential": "s", "relative": "^", "relative-nofloor": "v", "dynamic": "D"}
COLORS = {"setc": "tab:blue", "petc": "tab:red"}


def make_figures(cfg: Config, res: Mapping[str, Any]) -> list[str]:
    plt = _plt()
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    paths = []
    for ex, data in res["_examples"].items():
        ok = [r for r in data["points"] if _healthy(r)]
        failing = [r for r in data["points"] if _usable(r) and not _healthy(r)]
        if not ok:
            continue
        fig, axes = plt.subplots(1, 2, figsize=(12, 5))
        for ax, key, front, xlab in (
            (axes[0], "events", "front_events", "broadcast events"),
            (axes[1], "effort", "front_effort", "control effort E"),
        ):
            for r in ok:
                ax.scatter(
                    r[key],
                    r["rmse"],
                    marker=MARKERS[r["rule"]],
                    s=70 if r["primary"] else 38,
                    facecolors=COLORS[r["law"]] if r["primary"] else "none",
                    edgecolors=COLORS[r["law"]],
                    linewidths=1.3,
                    zorder=3,
                )
                ax.annotate(
                    r["variant"] if not r["primary"] else "",
                    (r[key], r["rmse"]),
                    fontsize=6,
                    xytext=(3, 3),
                    textcoords="offset points",
                )
            fr = sorted((r for r in ok if r.get(front)), key=lambda r: r[key])
            if fr:
                ax.step(
                    [r[key] for r in fr],
                    [r["rmse"] for r in fr],
                    where="post",
                    color="k",
                    lw=1.0,
                    ls="--",
                    zorder=2,
                    label="Pareto front",
                )
                ax.scatter(
                    [r[key] for r in fr],
                    [r["rmse"] for r in fr],
                    s=160,
                    facecolors="none",
                    edgecolors="k",
                    linewidths=0.8,
                    zorder=4,
                )
            ax.set_xscale("log")
            ax.xaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
            ax.xaxis.set_major_formatter(ScalarFormatter())
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_xlabel(xlab + " (log scale)")
            ax.set_ylabel("RMSE")
            ax.grid(alpha=0.3)
        handles = [
            plt.Line2D([], [], marker=MARKERS[r], ls="", color="grey", label=RULE_LABEL[r]) for r in RULES
        ]
        handles += [
            plt.Line2D([], [], marker="o", ls="", color=COLORS[law], label=LAW_LABEL[law]) for law in LAWS
        ]
        handles += [plt.Line2D([], [], ls="--", color="k", label="Pareto front (ringed)")]
        axes[1].legend(handles=handles, fontsize=8, loc="best")
        fig.suptitle(
            f"{EX_TITLE[ex]}: every rule/parameter point (filled: primary parameters; hollow: Pareto values)"
            + (
                "\nnot shown (diverged, not tracking or stopped early): "
                + ", ".join(f"{LAW_LABEL[r['law']]} {RULE_LABEL[r['rule']]} {r['variant']}" for r in failing)
                if failing
                else ""
            )
        )
        fig.tight_layout()
        p = Path(cfg.out) / "figures" / f"comparators_pareto_{ex}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(str(p.relative_to(cfg.out)))
    # random graphs: events and RMSE relative to the constant rule on the same graph and law
    rows = res["graphs"]["rows"]
    if rows:
        cells = {(r["setting"], r["law"], r["rule"]): r for r in rows if _healthy(r)}
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
        for ax, key, lab in (
            (axes[0], "events", "events / events of the constant rule"),
            (axes[1], "rmse", "RMSE / RMSE of the constant rule"),
        ):
            data, labels, colors = [], [], []
            for law in LAWS:
                for rule in RULES:
                    vals = []
                    for g in res["graphs"]["ids"]:
                        r, c = cells.get((g, law, rule)), cells.get((g, law, "constant"))
                        if r and c and float(c[key]) > 0:
                            vals.append(float(r[key]) / float(c[key]))
                    data.append(vals or [np.nan])
                    labels.append(f"{LAW_LABEL[law]}\n{RULE_LABEL[rule]}")
                    colors.append(COLORS[law])
            bp = ax.boxplot(data, patch_artist=True, widths=0.6)
            for patch, c in zip(bp["boxes"], colors, strict=True):
                patch.set_facecolor(c)
                patch.set_alpha(0.35)
            ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=6.5, rotation=60)
            ax.axhline(1.0, color="k", lw=0.8, ls=":")
            ax.set_yscale("log")
            ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
            ax.yaxis.set_major_formatter(ScalarFormatter())
            ax.yaxis.set_minor_formatter(NullFormatter())
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3, axis="y")
        fig.suptitle(
            f"{len(res['graphs']['ids'])} random connected graphs: each rule against the constant rule"
            " (graphs where both track)"
        )
        fig.tight_layout()
        p = Path(cfg.out) / "figures" / "comparators_graphs.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(str(p.relative_to(cfg.out)))
    return paths


# --------------------------------------------------------------------------- markdown
def _md_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    out = ["| " + " | ".join(str(h).replace("|", "\\|") for h in header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |" for r in rows]
    return "\n".join(out)


def _with_band(r: Mapping[str, Any], key: str) -> str:
    v = _fmt_metric(key, r.get(key))
    b = r.get("band")
    if not b or b.get(key) is None or None in b[key]:
        return v
    lo, hi = b[key]
    return f"{v} [{_fmt_metric(key, lo)}, {_fmt_metric(key, hi)}]"


def _zeno_cell(r: Mapping[str, Any]) -> str:
    parts = ["accumulation" if r.get("accumulation") else "no accumulation"]
    if r.get("tau_at_Ts"):
        parts.append(f"{r['tau_at_Ts']}/{r.get('intervals')} at Ts")
    if _finite(r.get("min_tau")) is not None:
        parts.append(f"min tau {float(r['min_tau']):.3g} s")
    return "; ".join(parts)


def _eta_sources(res: Mapping[str, Any]) -> str:
    """Where the bound check took the dynamic rule's ``eta`` from, per engine (from the rows)."""
    rows = [r for ex in res["_examples"].values() for r in ex["points"]] + list(res["graphs"]["rows"])
    by: dict[str, set[str]] = {}
    for r in rows:
        if r.get("rule") == "dynamic" and r.get("eta_source") and r.get("engine"):
            by.setdefault(r["engine"], set()).add(r["eta_source"])
    words = {"arc": "measured on the arc", "a priori": "its a-priori lower bound (the arc carries no eta)"}
    return (
        "; ".join(
            f"{eng} engine: " + ", ".join(words.get(v, v) for v in sorted(srcs))
            for eng, srcs in sorted(by.items())
        )
        or "n/a"
    )


def _tracking_cell(r: Mapping[str, Any]) -> str:
    h = r.get("health")
    if h == "diverged":
        return f"diverged (max abs(x) {_fmt_sci(r.get('max_abs_x'))})"
    if h == "not tracking":
        return (
            f"not tracking (late error {_fmt_sci(r.get('late_err'))} vs {_fmt_sci(r.get('late_base'))} for the"
            f" constant rule; max abs(x) {_fmt_sci(r.get('max_abs_x'))})"
        )
    if h and h.startswith("stopped"):
        return f"stopped at t = {_fmt_sci(r.get('t_final'))} s"
    return h or "n/a"


def _bound_cell(r: Mapping[str, Any]) -> str:
    b = r.get("bound")
    if b == "none":
        return "no bound"
    if b is None:
        return "n/a"
    ratio = _finite(r.get("bound_ratio"))
    return f"{b} (min tau/bound {ratio:.3g})" if ratio is not None else b


def _quart_cell(key: str, q: Any) -> str:
    if not q:
        return "n/a"
    return f"{_fmt_metric(key, q[1])} ({_fmt_metric(key, q[0])}-{_fmt_metric(key, q[2])})"


def markdown(cfg: Config, res: Mapping[str, Any], trig: Mapping[str, Sequence[str]]) -> str:
    eng = res["engines"]
    ex_h = cfg.ex_horizon or hoc.get_scenario("ex1-setc-a1").horizon
    L: list[str] = []
    L.append("# Broadcast rules under static and orchestrated couplings")
    L.append("")
    L.append(
        "Generated by `python -m reports.comparators` from the public API of `hybrid_oc` (do not edit by hand);"
        " the numbers and every sentence of the verdicts are computed from the runs. Wall times are in"
        " `reports/comparators.json`, so that this page is reproducible byte for byte from the cache."
    )
    if cfg.quick:
        L += [
            "",
            f"**QUICK RUN** ({cfg.graphs} graphs, {ex_h:g} s and {cfg.graph_horizon:g} s horizons, "
            f"{cfg.band_samples} band sample): structure only, not the report's numbers.",
        ]
    L += ["", "## Set-up", ""]
    L.append(
        f"**Engines.** Examples 1-2: `{eng['examples']}`; random graphs: `{eng['graphs']}`. Chosen when the"
        " command ran from `hybrid_oc.engines.ENGINE_TRIGGERS`, which then read: "
        + "; ".join(f"`{k}`: {', '.join(v)}" for k, v in trig.items() if k != "precise")
        + "."
        " The default (`--engine auto`) prefers the continuous engine for Examples 1-2 once it runs every rule and"
        " keeps the sampled engine (the paper's 1 kHz implementation) for the random graphs; every number below"
        " comes from the engine named here for its setting (and the `engine` field of each row of the JSON)."
    )
    if eng["examples"] == "sampled" or eng["graphs"] == "sampled":
        L.append("")
        L.append(
            "With the sampled engine, guards are checked at the samples `t_k = k Ts` (`Ts = 1 ms`): a broadcast"
            " happens at the first sample at which the rule's condition holds, at most once per node and sample."
            " An accumulation of events (Zeno behaviour) therefore cannot be seen as such; it shows as a node"
            " broadcasting at consecutive samples (inter-event time `Ts`), which is counted."
        )
    L += ["", "**Configurations.**", ""]
    L.append(
        f"- Example 1: static law `ex1-setc-a1` (SETC `a = 1`), orchestrated law `ex1-petc-0.3-18` (PETC"
        f" `a in [0.3, 18]`, `eps = 0.08`); 4-node path, `delta = 0.05`; horizon {ex_h:g} s."
    )
    L.append(
        f"- Example 2: static law `ex2-setc-a1` (SETC `a = 1`), orchestrated law `ex2-petc-0.3-18` (PETC"
        f" `a in [0.3, 18]`, `eps = 0.02`, the paper's Table 2 value for `delta = 0.01`); 6 nodes; horizon {ex_h:g} s."
    )
    L.append(
        f"- {cfg.graphs} random connected graphs `graph00`..: `rng = numpy.random.default_rng([{SEED}, g])` draws"
        f" `n` in [{N_MIN}, {N_MAX}], 1-{EXTRA_MAX} extra edges and the graph"
        " (`hybrid_oc.testing.random_network(rng, n, extra_edges=k, n_leaders=1)`: a random spanning tree plus"
        f" chords, one leader); `x0 ~ U[-1, 1]^n` from `default_rng([{SEED}, g, 1])`; `delta = 0.05`; the paper's"
        f" filtered square wave (period 20 s, tau 0.25 s); horizon {cfg.graph_horizon:g} s; each under SETC `a = 1`"
        " and PETC `a in [0.3, 18]`, `eps = 0.08`. Sizes: "
        + ", ".join(f"{m['id']} n={m['n']} m={m['edges']}" for m in res["graph_meta"])
        + "."
    )
    L += [
        "",
        "**Rules and parameters.** Every threshold scale is a multiple of the scenario's `delta` (0.05, or 0.01"
        " in Example 2), so that a rule means the same on every configuration, and the constant rule at `delta` is"
        " the common reference. The rule replaces only the broadcast condition (`outer_event_rule`); `delta` and"
        " `eps` of PETC's data recording and inner triggering stay the automaton's.",
        "",
    ]
    rule_rows = [
        ["constant", "`delta`", "Paper (Theorem 2)", "the reference: `|e_i| >= delta`", "-"],
        [
            "exponential",
            "`c0 = delta, c1 = 4 delta, alpha = 1`",
            "Seyboth et al. 2013",
            "`c0 = delta` keeps the steady-state resolution of the constant rule; `c1 = 4 delta` relaxes the threshold to"
            " `5 delta` during the initial transient, which it forgets in a few seconds (`alpha = 1`)",
            "`alpha = 0.25, 0.1` (slower decay: the relaxation lasts into the command's steps)",
        ],
        [
            "relative + floor",
            "`sigma = 0.25, floor = delta/2`",
            "Dimarogonas et al. 2012, floor of Garcia et al. 2014",
            "`sigma` in the papers' (0, 1), mid-range; the floor at `delta/2` excludes Zeno behaviour and sets a"
            " steady-state resolution finer than the constant rule's, while large disagreements widen the threshold",
            "`sigma = 0.1, 0.5`",
        ],
        [
            "relative, no floor",
            "`sigma = 0.25`",
            "Dimarogonas et al. 2012",
            "the papers' rule as published, to show the Zeno risk (no positive margin)",
            "-",
        ],
        [
            "dynamic",
            "relative base `sigma = 0.25, floor = delta/2`; `theta = 1, beta = 1, delta_eta = 1, eta0 = delta^2`",
            "Girard 2015, Yi et al. 2019",
            "over the relative rule above; `eta0 = delta^2` gives an initial margin"
            " `sqrt(eta0 / theta) = delta`, the constant rule's; `beta = 1` forgets it on the time scale of the"
            " transient; Yi's `theta > (1 - delta_eta) / beta = 0` holds",
            "`theta = 0.25, 4` (smaller theta: the internal variable weighs more, fewer events)",
        ],
    ]
    L.append(
        _md_table(
            [
                "rule",
                "primary parameters",
                "source",
                "rationale",
                "extra values (Examples 1-2 only, Pareto fronts)",
            ],
            rule_rows,
        )
    )
    L.append("")
    cond = res["conditions"]
    ex_c = [c for c in cond if c["setting"] != "graphs"]
    gr_c = [c for c in cond if c["setting"] == "graphs"]
    L.append(
        "Seyboth et al.'s rate condition `alpha < min Re lambda(L + K D)` (`analysis.triggers.exponential_rate_condition`,"
        " at the SETC weight, and for PETC at the lower corner `a_min` of the box, an indication only): "
        + "; ".join(
            f"{EX_TITLE[c['setting']]} {LAW_LABEL[c['law']]} rate {c['rate']:.3g} (alpha "
            + ", ".join(f"{a} {'holds' if h else 'fails'}" for a, h in c["holds"].items())
            + ")"
            for c in ex_c
        )
        + (
            "; random graphs "
            + "; ".join(
                f"{LAW_LABEL[c['law']]} median rate {c['rate'][1]:.3g} (alpha = 1 holds on {c['holds']['1']} of {c['of']})"
                for c in gr_c
                if c["rate"]
            )
            if gr_c
            else ""
        )
        + ". It is a condition for convergence to the average with `c0 = 0`; with `c0 = delta > 0` the rule"
        " converges to a `delta`-neighbourhood anyway, and `alpha` only sets how long the threshold stays relaxed,"
        " so `alpha = 1` is kept as the primary value and the slower decays are the Pareto values."
    )
    sig = res["sigma_condition"]
    L.append("")
    L.append(
        "Dimarogonas et al.'s guarantee for the relative rule needs, in this library's mapping (the rule's docstring,"
        " `sigma = sqrt(sigma_i a (1 - a |N_i|) / |N_i|)` with `sigma_i < 1`, `a < 1/|N_i|`), `sigma < 1/(2 d_max)`:"
        " "
        + "; ".join(
            f"{EX_TITLE[c['setting']]} `d_max = {c['max_degree']}`, bound {c['bound']:.3g} (sigma "
            + ", ".join(f"{v} {'inside' if h else 'outside'}" for v, h in c["holds"].items())
            + ")"
            for c in sig
            if c["setting"] != "graphs"
        )
        + "".join(
            f"; random graphs `d_max` {c['max_degree'][0]}-{c['max_degree'][1]}, sigma = 0.25 inside on"
            f" {c['holds']['0.25']} of {c['of']}"
            for c in sig
            if c["setting"] == "graphs"
        )
        + ". The primary `sigma = 0.25` (the brief's) is therefore outside the paper's sufficient condition"
        " wherever `d_max >= 2`; the runs show where that matters (next paragraph, and the section on divergence)."
    )
    L += [
        "",
        "**Metrics per run.** `events`, `RMSE`, `E`, `peak |u|` (the paper's definitions on the 1 ms grid,"
        " `HybridArc.metrics()`), the termination cause, the rule's own inter-event bound"
        " (`analysis.triggers.check_trigger_bounds`: every inter-event time against `margin / sup |u_i|`; *holds*,"
        " *fails*, or *no bound* where the paper gives none; the dynamic rule's `eta` at the events: "
        + _eta_sources(res)
        + ") and the accumulation test of"
        " `analysis.triggers.accumulation_report`. Examples 1-2, primary parameters: `[min, max]` bands over the"
        f" nominal run and {cfg.band_samples} runs from `x0 + {cfg.band_perturb:g} U[-1, 1]^n`"
        " (`hybrid_oc.sensitivity.run_sensitivity`, seed 0, initial-state family only; the examples' `x0` lie on the"
        " `delta` lattice, where the perturbation breaks exact threshold ties). A difference between two rules"
        " smaller than their bands is not resolved.",
        "",
        f"**Tracking.** A run *diverged* when some `|x_i|` on the metrics grid exceeds {DIVERGED_X:g} (the initial"
        f" states and the command lie in [-1, 1]); it is *not tracking* when the RMS of `x - c` over the last"
        f" {100 * LATE:g} % of the horizon (the command is constant there) exceeds {NOT_TRACKING:g} times that of the"
        " constant rule on the same configuration plus `delta` (sustained oscillations: the grid RMSE of the broadcast"
        " states can look normal while `E` and peak `|u|` explode). Such runs keep their numbers in the tables but"
        " are never counted as winning, never on a Pareto front, and are left out of the orchestrated-against-static"
        f" comparisons. Flagged runs of the sampled engine (up to {MAX_TSCHECK}, one per rule and law) are re-run at"
        f" `Ts = {TS_CHECK * 1e3:g} ms` to tell the rule's behaviour from the 1 ms sampling.",
    ]
    # ---------------------------------------------------------------- examples
    L += ["", "## Examples 1 and 2", ""]
    head = [
        "rule",
        "law",
        "events",
        "RMSE",
        "E",
        "peak abs(u)",
        "termination",
        "tracking",
        "inter-event bound",
        "Zeno evidence",
    ]
    for ex, data in res["_examples"].items():
        prim = data["primary"]
        body = []
        for rule in RULES:
            for law in LAWS:
                r = prim.get((law, rule))
                if r is None:
                    continue
                if not _usable(r):
                    body.append(
                        [
                            RULE_LABEL[rule],
                            LAW_LABEL[law],
                            f"{r.get('status')}: {r.get('error', '')}",
                            "",
                            "",
                            "",
                            r.get("termination") or "",
                            "",
                            "",
                            "",
                        ]
                    )
                    continue
                body.append(
                    [
                        RULE_LABEL[rule],
                        LAW_LABEL[law],
                        *(_with_band(r, k) for k in ("events", "rmse", "effort", "peak_u")),
                        r.get("termination"),
                        _tracking_cell(r),
                        _bound_cell(r),
                        _zeno_cell(r),
                    ]
                )
        L.append(
            f"**{EX_TITLE[ex]}** ({EXAMPLES[ex][0]} / {EXAMPLES[ex][1]}, engine `{eng['examples']}`): value [band]"
        )
        L.append("")
        L.append(_md_table(head, body))
        L.append("")
        bands = [r.get("band") for r in prim.values() if r.get("band")]
        if bands:
            dep = sum(1 for b in bands if (b.get("departed") or 0) > 0)
            same = sum(1 for b in bands if b.get("nominal_matches"))
            L.append(
                f"Bands: in {dep} of {len(bands)} cells at least one perturbed run's event sequence departs from the"
                f" nominal one; the sensitivity study's nominal re-run reproduces the table's events and RMSE in {same}"
                f" of {len(bands)} cells."
            )
            L.append("")
    # ---------------------------------------------------------------- pareto
    L += ["## Pareto fronts (Examples 1-2)", ""]
    L.append(
        "Every rule/parameter point of each example, static and orchestrated, in (events, RMSE) and (E, RMSE), both"
        " minimised; a point is on the front when no other point of the same example is at least as good in both"
        " coordinates and better in one. Figures: `figures/comparators_pareto_ex1.png`,"
        " `figures/comparators_pareto_ex2.png`."
    )
    L.append("")
    for ex, data in res["_examples"].items():
        body = []
        for r in sorted(
            data["points"], key=lambda r: (RULES.index(r["rule"]), LAWS.index(r["law"]), not r["primary"])
        ):
            if not _usable(r):
                body.append(
                    [
                        RULE_LABEL[r["rule"]],
                        r["params"],
                        LAW_LABEL[r["law"]],
                        r.get("status"),
                        "",
                        "",
                        "",
                        "",
                        "",
                        "",
                    ]
                )
                continue
            body.append(
                [
                    RULE_LABEL[r["rule"]],
                    r["params"],
                    LAW_LABEL[r["law"]],
                    _fmt_metric("events", r["events"]),
                    _fmt_metric("rmse", r["rmse"]),
                    _fmt_metric("effort", r["effort"]),
                    _fmt_metric("peak_u", r["peak_u"]),
                    _tracking_cell(r),
                    "yes" if r.get("front_events") else "",
                    "yes" if r.get("front_effort") else "",
                ]
            )
        L.append(f"**{EX_TITLE[ex]}**")
        L.append("")
        L.append(
            _md_table(
                [
                    "rule",
                    "parameters",
                    "law",
                    "events",
                    "RMSE",
                    "E",
                    "peak abs(u)",
                    "tracking",
                    "front (events)",
                    "front (E)",
                ],
                body,
            )
        )
        L.append("")
        L.append(f"![{EX_TITLE[ex]} fronts](figures/comparators_pareto_{ex}.png)")
        L.append("")
    for s in res["statements"]["pareto"]:
        L.append(f"- {s}")
    # ---------------------------------------------------------------- graphs
    L += ["", f"## {cfg.graphs} random connected graphs", ""]
    g = res["graphs"]
    L.append(
        f"Median (interquartile range q25-q75) over the graphs, engine `{eng['graphs']}`. *Pareto-optimal*: on how"
        " many graphs the rule's (events, RMSE) point is not dominated by another of the five rules under the same"
        " law (*within law*) or by any of the ten rule-and-law points of that graph (*overall*). *Fewest events* and"
        " *lowest RMSE*: on how many graphs the rule is best under its law (ties count for every tied rule)."
    )
    L.append("")
    body = []
    for law in LAWS:
        for rule in RULES:
            t = g["table"][f"{law}/{rule}"]
            w = g["wins"][law]
            body.append(
                [
                    RULE_LABEL[rule],
                    LAW_LABEL[law],
                    *(_quart_cell(k, t[k]) for k in ("events", "rmse", "effort", "peak_u")),
                    f"{w['pareto'][rule]} / {w['pareto_all'][rule]}",
                    w["fewest_events"][rule],
                    w["lowest_rmse"][rule],
                    f"{t['n']}/{t['of']}" + (f", {t['not_t_end']} stopped early" if t["not_t_end"] else ""),
                    f"{len(t['diverged'])} / {len(t['not_tracking'])}",
                    (
                        f"{t['bound_holds']} hold, {t['bound_fails']} fail"
                        if t["bound_none"] == 0
                        else f"no bound ({t['bound_none']})"
                    ),
                ]
            )
    L.append(
        _md_table(
            [
                "rule",
                "law",
                "events",
                "RMSE",
                "E",
                "peak abs(u)",
                "Pareto-optimal (within law / overall)",
                "fewest events",
                "lowest RMSE",
                "runs",
                "diverged / not tracking",
                "inter-event bound",
            ],
            body,
        )
    )
    L.append("")
    L.append("![random graphs](figures/comparators_graphs.png)")
    L.append("")
    L.append(
        "Per rule, orchestrated against static on the same graph (graphs where both runs track, see *Tracking*):"
    )
    L.append("")
    body = []
    for rule in RULES:
        c = g["petc_vs_setc"][rule]
        body.append(
            [
                RULE_LABEL[rule],
                c["n"],
                c["petc_lower_rmse"],
                c["petc_more_events"],
                c["petc_more_effort"],
                _quart_cell("ratio", c["rmse_ratio"]),
                _quart_cell("ratio", c["events_ratio"]),
                _quart_cell("ratio", c["effort_ratio"]),
            ]
        )
    L.append(
        _md_table(
            [
                "rule",
                "graphs",
                "PETC lower RMSE",
                "PETC more events",
                "PETC more E",
                "RMSE ratio PETC/SETC",
                "events ratio",
                "E ratio",
            ],
            body,
        )
    )
    # ---------------------------------------------------------------- zeno and bounds
    L += ["", "## Divergence, Zeno risk and inter-event bounds", ""]
    for s in res["statements"]["health"] + res["statements"]["zeno"] + res["statements"]["bounds"]:
        L.append(f"- {s}")
    if not res["statements"]["health"]:
        L.append("- No run diverged or stopped tracking.")
    # ---------------------------------------------------------------- verdict
    L += ["", "## Which rule wins where", ""]
    L.append(
        "Each sentence is computed from the tables above (primary parameters; on Examples 1-2 with the robustness"
        " of the ranking against the bands; runs that diverge or do not track cannot win)."
    )
    L.append("")
    for s in res["statements"]["examples"] + res["statements"]["graphs"] + res["statements"]["laws"]:
        L.append(f"- {s}")
    L.append("")
    L.append(_summary_paragraph(res))
    # ---------------------------------------------------------------- closing
    L += ["", "## Closing note: the comparison table", ""]
    L.append(
        "Events / RMSE per rule (primary parameters) and law: Examples 1-2 (nominal runs), random graphs (medians)."
    )
    L.append("")
    body = []
    for rule in RULES:
        for law in LAWS:
            cells = [RULE_LABEL[rule], LAW_LABEL[law]]
            for ex in EXAMPLES:
                r = res["_examples"][ex]["primary"].get((law, rule))
                cells.append(
                    f"{_fmt_metric('events', r['events'])} / {_fmt_metric('rmse', r['rmse'])}"
                    + ("" if _healthy(r) else f" ({r.get('health')})")
                    if _usable(r)
                    else "n/a"
                )
            t = g["table"][f"{law}/{rule}"]
            cells.append(
                f"{_fmt_metric('events', t['events'][1])} / {_fmt_metric('rmse', t['rmse'][1])}"
                if t["events"] and t["rmse"]
                else "n/a"
            )
            cells.append(f"{len(t['diverged'])} / {len(t['not_tracking'])}")
            cells.append(f"{g['wins'][law]['pareto'][rule]} of {g['n_graphs'][law]}")
            body.append(cells)
    L.append(
        _md_table(
            [
                "rule",
                "law",
                "Example 1",
                "Example 2",
                f"random graphs (median of {cfg.graphs})",
                "graphs diverged / not tracking",
                "Pareto-optimal on graphs",
            ],
            body,
        )
    )
    L += [
        "",
        "Regenerate: `python -m reports.comparators` (add `--fresh` to ignore `reports/_cache/comparators.csv`;"
        " `--engine`, `--workers`, `--graphs` as in `--help`). All numbers of this page, every run's row and the"
        " wall times are in `reports/comparators.json`.",
        "",
    ]
    return "\n".join(L)


def _summary_paragraph(res: Mapping[str, Any]) -> str:
    """One plain paragraph: per setting and law, the rule with the fewest events and with the lowest RMSE."""
    bits = []
    for ex, data in res["_examples"].items():
        prim = data["primary"]
        for law in LAWS:
            pts = [(rule, prim.get((law, rule))) for rule in RULES]
            pts = [(rule, r) for rule, r in pts if _healthy(r)]
            if not pts:
                continue
            fe = min(pts, key=lambda p: float(p[1]["events"]))[0]
            fr = min(pts, key=lambda p: float(p[1]["rmse"]))[0]
            bits.append(
                f"on {EX_TITLE[ex]} under {LAW_LABEL[law]} the {RULE_PHRASE[fe]} broadcasts least and the "
                f"{RULE_PHRASE[fr]} tracks best"
            )
    g = res["graphs"]
    for law in LAWS:
        if not g["n_graphs"][law]:
            continue
        w = g["wins"][law]
        fe = max(RULES, key=lambda r: (w["fewest_events"][r], -RULES.index(r)))
        fr = max(RULES, key=lambda r: (w["lowest_rmse"][r], -RULES.index(r)))
        po = max(RULES, key=lambda r: (w["pareto"][r], -RULES.index(r)))
        bits.append(
            f"on the random graphs under {LAW_LABEL[law]} the {RULE_PHRASE[fe]} broadcasts least most often"
            f" ({w['fewest_events'][fe]} of {g['n_graphs'][law]}), the {RULE_PHRASE[fr]} tracks best most"
            f" often ({w['lowest_rmse'][fr]}) and the {RULE_PHRASE[po]} is most often Pareto-optimal"
            f" ({w['pareto'][po]})"
        )
    spread = []
    for law in LAWS:
        ex_s = []
        for ex, data in res["_examples"].items():
            v = [float(r["rmse"]) for (lw, _), r in data["primary"].items() if lw == law and _healthy(r)]
            if len(v) > 1:
                ex_s.append(f"{_pct(max(v) / min(v) - 1)} on {EX_TITLE[ex]}")
        per = []
        for gid in g["ids"]:
            v = [
                float(r["rmse"]) for r in g["rows"] if r["setting"] == gid and r["law"] == law and _healthy(r)
            ]
            if len(v) > 1:
                per.append(max(v) / min(v) - 1)
        if ex_s or per:
            spread.append(
                f"under {LAW_LABEL[law]} the RMSE of the rules that track spans "
                + ", ".join(ex_s)
                + (
                    f"{' and ' if ex_s else ''}a median {_pct(float(np.median(per)))} per random graph"
                    if per
                    else ""
                )
            )
    fails = []
    for law in LAWS:
        for rule in RULES:
            t = g["table"][f"{law}/{rule}"]
            k = len(t["diverged"]) + len(t["not_tracking"]) + len(t["stopped"])
            if k:
                fails.append(
                    f"the {RULE_PHRASE[rule]} fails on {k} of {t['of']} graphs under {LAW_LABEL[law]}"
                )
    if not bits:
        return ""
    out = "**In short:** " + "; ".join(bits) + "."
    if spread:
        out += " How much that matters (largest RMSE over smallest, minus one): " + "; ".join(spread) + "."
    if fails:
        out += " Against that, " + "; ".join(fails) + " (diverged, not tracking or stopped early, see above)."
    return out


# --------------------------------------------------------------------------- CLI
def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m reports.comparators", description=__doc__.splitlines()[0])
    ap.add_argument("--engine", default="auto", help="auto (default), sampled, continuous or exact")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--graphs", type=int, default=None, help="random graphs (default 20; --quick: 2)")
    ap.add_argument("--fresh", action="store_true", help="delete <out>/_cache/comparators.csv first")
    ap.add_argument(
        "--quick", action="store_true", help="1 s horizons, 2 graphs, 1 band sample (under a minute)"
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output directory (default reports/; --quick: out/comparators-quick)",
    )
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    out = args.out or (HERE.parent / "out" / "comparators-quick" if args.quick else HERE)
    cfg = Config.quick_config(out) if args.quick else Config(out=out)
    from hybrid_oc.pools import max_local_workers

    if not 1 <= args.workers <= max_local_workers():
        print(f"error: --workers must be in 1..{max_local_workers()} (got {args.workers})", file=sys.stderr)
        return 2
    cfg = replace(cfg, engine=args.engine, workers=args.workers, progress=not args.quiet)
    if args.graphs is not None:
        if args.graphs < 1:
            print("error: --graphs must be >= 1", file=sys.stderr)
            return 2
        cfg = replace(cfg, graphs=args.graphs)
    try:
        resolve_engines(cfg.engine)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.fresh:
        (Path(out) / "_cache" / "comparators.csv").unlink(missing_ok=True)
    try:
        res = comparators(cfg)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {Path(out) / 'comparators.md'} in {res['timing']['total']:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
