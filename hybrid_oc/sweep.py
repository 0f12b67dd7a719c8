"""Parameter sweeps: a grid or a list of runs in, a tidy table out.

A sweep is a list of :class:`RunSpec` (a base scenario plus overrides). Each run is
simulated in a worker of any :class:`concurrent.futures.Executor` (a local
:class:`~concurrent.futures.ProcessPoolExecutor` by default, or a Dask cluster through
``dask.distributed.Client(address).get_executor()``), and becomes one row of a CSV
table: the run's parameters, its metrics (grid and exact), termination cause, wall time,
and, if it failed, the error type and message (a failing run never stops the sweep).

Rows are keyed by :attr:`RunSpec.run_id`, a stable hash of the run's parameters, so a
sweep is **resumable**: runs whose row in the output CSV has ``status == "ok"`` are
skipped; failed runs are retried.

Spec file (TOML)::

    [sweep]
    name = "ex1-setc-gain"
    base = "ex1-setc-a1"        # a scenario name or TOML path; or an inline [sweep.base] table
    engine = "sampled"          # optional: overrides the base scenario's engine
    Ts = 0.001                  # grid of the metrics (default 0.001 s)
    extras = []                 # optional "module:function" hooks, f(arc) -> dict of floats

    [grid]                      # cartesian product of overrides
    a = [0.5, 1.0, 2.0, 5.0]
    horizon = [2.0]

    [[runs]]                    # optional explicit runs, each crossed with the grid
    label = "a-weak"            # optional
    base = "ex2-setc-a1"        # optional: overrides [sweep].base for this run
    delta = 0.02

Override keys are those of :meth:`Scenario.with_overrides` (``coupling``, ``a``,
``a_min``, ``a_max``, ``eps``, ``remark4``, ``exclusion``, ``gamma_low``, ``delta``,
``horizon``, ``x0``, ``engine``, any engine option), plus

* ``command``: a command table (``{kind = "filtered_square_wave", period = 10.0}``);
* ``period``, ``tau``: shortcuts that rebuild a :class:`FilteredSquareWave` command,
  the missing one taken from the base command;
* ``x0_seed``: ``x0`` drawn uniformly from ``[-1, 1]^n`` with ``numpy.random.default_rng(x0_seed)``.

Examples
--------
>>> spec = SweepSpec.from_grid("ex1-setc-a1", {"a": [1.0, 2.0]}, engine="sampled")
>>> [r.overrides for r in spec.runs]
[{'a': 1.0}, {'a': 2.0}]
>>> spec.runs[0].run_id == RunSpec("ex1-setc-a1", {"a": 1.0}, engine="sampled").run_id
True
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import dataclasses
import hashlib
import importlib
import itertools
import json
import math
import os
import sys
import time
import tomllib
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hybrid_oc.command import FilteredSquareWave, command_from_dict
from hybrid_oc.errors import ConfigError, HybridOCError
from hybrid_oc.metrics import Metrics
from hybrid_oc.scenarios import Scenario, resolve, scenario_from_dict

__all__ = [
    "METRIC_COLUMNS",
    "RunSpec",
    "SweepResult",
    "SweepSpec",
    "build_scenario",
    "dask_executor",
    "load_spec",
    "main_sweep",
    "read_table",
    "run_one",
    "run_sweep",
    "scenario_spec",
]

#: Metric columns of every row, in order: the fields of :class:`~hybrid_oc.metrics.Metrics`
#: (``Ts`` and ``horizon`` excepted, which are run parameters).
METRIC_COLUMNS = tuple(f.name for f in dataclasses.fields(Metrics) if f.name not in ("Ts", "horizon"))
_HEAD = ("run_id", "label", "base", "engine", "Ts", "status", "error_type", "error_message")
_TAIL = ("termination", "t_final", "message", "wall_time")
_EXTRA_KEYS = {"command", "period", "tau", "x0_seed"}


# --------------------------------------------------------------------------- specs
def scenario_spec(scenario: Scenario) -> dict[str, Any]:
    """A JSON-ready scenario table that :func:`~hybrid_oc.scenarios.scenario_from_dict` reads back.

    Used to pass a :class:`Scenario` object as a sweep's base (and to hash it).
    """
    cmd = scenario.command.to_dict()
    if cmd.get("kind") == "callable":
        raise ConfigError("a scenario with a user callable command cannot be part of a sweep spec.")
    net = scenario.network.to_dict()
    return {
        "name": scenario.name,
        "delta": scenario.delta,
        "horizon": scenario.horizon,
        "x0": scenario.x0.tolist(),
        "network": {"n": net["n"], "edges": net["edges"], "leaders": net["leaders"]},
        "command": cmd,
        "coupling": scenario.coupling.to_dict(),
        "engine": {"kind": scenario.engine, **scenario.engine_options},
    }


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


def _canonical(obj: Any) -> str:
    return json.dumps(_jsonable(obj), sort_keys=True, separators=(",", ":"), allow_nan=True)


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: a base scenario, overrides, the engine and the metric grid.

    Parameters
    ----------
    base : str or dict or Scenario
        Scenario name, TOML path, inline scenario table, or a :class:`Scenario`
        (stored as its :func:`scenario_spec`).
    overrides : dict
        Keyword overrides (module docstring).
    engine : str, optional
        Engine; ``None`` keeps the scenario's (or the ``engine`` override's).
    Ts : float
        Sample time of the grid metrics.
    label : str, optional
        Free text, copied to the row; not part of :attr:`run_id`.
    """

    base: Any
    overrides: dict = field(default_factory=dict)
    engine: str | None = None
    Ts: float = 1e-3
    label: str = ""

    def __post_init__(self) -> None:
        base = self.base
        if isinstance(base, Scenario):
            base = scenario_spec(base)
        elif isinstance(base, Path):
            base = str(base)
        if not isinstance(base, str | dict):
            raise ConfigError(f"`base` must be a scenario name, path, table or Scenario (got {base!r}).")
        object.__setattr__(self, "base", _jsonable(base))
        if not isinstance(self.overrides, Mapping):
            raise ConfigError(f"`overrides` must be a mapping (got {self.overrides!r}).")
        object.__setattr__(self, "overrides", _jsonable(dict(self.overrides)))
        if not (isinstance(self.Ts, int | float) and math.isfinite(self.Ts) and self.Ts > 0):
            raise ConfigError(f"`Ts` must be > 0 and finite (got {self.Ts!r}).")
        object.__setattr__(self, "Ts", float(self.Ts))

    @property
    def run_id(self) -> str:
        """Stable hash (16 hex digits) of ``base``, ``overrides``, ``engine`` and ``Ts``."""
        key = {"base": self.base, "overrides": self.overrides, "engine": self.engine, "Ts": self.Ts}
        return hashlib.sha256(_canonical(key).encode()).hexdigest()[:16]

    def base_label(self) -> str:
        if isinstance(self.base, str):
            return self.base
        return str(self.base.get("name", "inline"))

    def to_dict(self) -> dict[str, Any]:
        return {
            "run_id": self.run_id,
            "label": self.label,
            "base": self.base,
            "overrides": self.overrides,
            "engine": self.engine,
            "Ts": self.Ts,
        }


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: runs, plus optional ``"module:function"`` extra-metric hooks.

    Each hook is called in the worker as ``f(arc)`` and must return a dict of scalars;
    its keys become columns ``x_<key>``.
    """

    runs: tuple[RunSpec, ...]
    name: str = "sweep"
    extras: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        runs = tuple(self.runs)
        if not runs:
            raise ConfigError("a sweep needs at least one run (empty grid and no `runs`).")
        ids = [r.run_id for r in runs]
        if len(set(ids)) != len(ids):
            dup = next(i for i in ids if ids.count(i) > 1)
            raise ConfigError(f"the sweep lists the same run twice (run_id {dup}); remove the duplicate.")
        object.__setattr__(self, "runs", runs)
        for ex in self.extras:
            if not isinstance(ex, str) or ":" not in ex:
                raise ConfigError(f"`extras` entries must be 'module:function' (got {ex!r}).")
        object.__setattr__(self, "extras", tuple(self.extras))

    @classmethod
    def from_grid(
        cls,
        base: Any,
        grid: Mapping[str, Sequence[Any]] | None = None,
        *,
        runs: Iterable[Mapping[str, Any]] | None = None,
        engine: str | None = None,
        Ts: float = 1e-3,
        name: str = "sweep",
        extras: Sequence[str] = (),
    ) -> SweepSpec:
        """Cartesian product of ``grid`` values, crossed with each explicit run.

        Each run mapping may hold ``base`` and ``label``; its other keys are overrides.
        """
        grid = dict(grid or {})
        for k, v in grid.items():
            if isinstance(v, str | bytes) or not isinstance(v, Sequence):
                raise ConfigError(f"grid values must be lists (got {k} = {v!r}).")
            if len(v) == 0:
                raise ConfigError(f"grid `{k}` is an empty list.")
        keys = list(grid)
        points = [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*grid.values())]
        run_list = [dict(r) for r in runs] if runs is not None else [{}]
        out = []
        for r in run_list:
            r_base = r.pop("base", base)
            label = str(r.pop("label", ""))
            if r_base is None:
                raise ConfigError("no base scenario: set `base` for the sweep or for each run.")
            for p in points:
                ov = {**r, **p}
                out.append(RunSpec(r_base, ov, engine=engine, Ts=Ts, label=label))
        return cls(tuple(out), name=name, extras=tuple(extras))


_SWEEP_KEYS = {"name", "base", "engine", "Ts", "extras"}


def load_spec(path: str | Path) -> SweepSpec:
    """Read a TOML sweep spec (format in the module docstring); errors name the field."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read sweep spec {str(path)!r}: {exc.strerror}.") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    unknown = set(data) - {"sweep", "grid", "runs"}
    if unknown:
        raise ConfigError(f"{path}: unknown table(s) {sorted(unknown)}; allowed: ['grid', 'runs', 'sweep'].")
    sw = data.get("sweep", {})
    bad = set(sw) - _SWEEP_KEYS
    if bad:
        raise ConfigError(
            f"{path}: unknown field(s) in [sweep]: {sorted(bad)}; allowed: {sorted(_SWEEP_KEYS)}."
        )
    base = sw.get("base")
    if isinstance(base, str) and base.endswith(".toml") and not Path(base).is_absolute():
        base = str((path.parent / base).resolve())
    runs = data.get("runs")
    if runs is not None and not isinstance(runs, list):
        raise ConfigError(f"{path}: `runs` must be an array of tables ([[runs]]).")
    try:
        return SweepSpec.from_grid(
            base,
            data.get("grid", {}),
            runs=runs,
            engine=sw.get("engine"),
            Ts=sw.get("Ts", 1e-3),
            name=str(sw.get("name", path.stem)),
            extras=tuple(sw.get("extras", ())),
        )
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


# --------------------------------------------------------------------------- one run
def build_scenario(run: RunSpec) -> Scenario:
    """The scenario of one run: base, then the sweep-only keys, then :meth:`Scenario.with_overrides`."""
    base = run.base
    sc = scenario_from_dict(dict(base), source="inline base") if isinstance(base, dict) else resolve(base)
    ov = dict(run.overrides)
    if "command" in ov:
        sc = dataclasses.replace(sc, command=command_from_dict(ov.pop("command"), where="command"))
    if "period" in ov or "tau" in ov:
        cur = sc.command
        period = ov.pop("period", getattr(cur, "period", 20.0))
        tau = ov.pop("tau", getattr(cur, "tau", 0.25))
        amp = getattr(cur, "amplitude", 1.0) if isinstance(cur, FilteredSquareWave) else 1.0
        sc = dataclasses.replace(sc, command=FilteredSquareWave(period=period, tau=tau, amplitude=amp))
    if "x0_seed" in ov:
        seed = ov.pop("x0_seed")
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise ConfigError(f"`x0_seed` must be an integer (got {seed!r}).")
        if "x0" in ov:
            raise ConfigError("give `x0` or `x0_seed`, not both.")
        ov["x0"] = np.random.default_rng(seed).uniform(-1.0, 1.0, sc.network.n)
    if run.engine is not None:
        ov.setdefault("engine", run.engine)
    return sc.with_overrides(**ov) if ov else sc


def _load_hook(spec: str) -> Callable[[Any], Mapping[str, Any]]:
    mod, _, fn = spec.partition(":")
    return getattr(importlib.import_module(mod), fn)


def _fmt(v: Any) -> Any:
    if isinstance(v, float | np.floating):
        return repr(float(v))
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, list | tuple | dict | np.ndarray):
        return _canonical(v)
    return v


def run_one(
    run: RunSpec,
    *,
    extras: Sequence[str] = (),
    arc_dir: str | None = None,
) -> dict[str, Any]:
    """Simulate one run and return its row (never raises for a failing run).

    Top-level, so that process pools and Dask can pickle it.
    """
    from hybrid_oc.simulate import simulate

    row: dict[str, Any] = {
        "run_id": run.run_id,
        "label": run.label,
        "base": run.base_label(),
        "engine": run.engine or "",
        "Ts": run.Ts,
        "status": "ok",
        "error_type": "",
        "error_message": "",
    }
    for k, v in run.overrides.items():
        row[f"p.{k}"] = _fmt(v)
    t0 = time.perf_counter()
    try:
        sc = build_scenario(run)
        row["engine"] = sc.engine
        arc = simulate(sc)
        m = arc.metrics(run.Ts)
        row.update(
            termination=arc.termination.name,
            t_final=arc.t_final,
            message=arc.message,
        )
        for k in METRIC_COLUMNS:
            row[k] = _fmt(getattr(m, k))
        for hook in extras:
            for k, v in dict(_load_hook(hook)(arc)).items():
                row[f"x.{k}"] = _fmt(v)
        if arc_dir is not None:
            Path(arc_dir).mkdir(parents=True, exist_ok=True)
            arc.save(Path(arc_dir) / f"{run.run_id}.npz")
        if not arc.success:
            row["status"] = "terminated"
    except Exception as exc:  # a failing run is a row, not a dead sweep
        row["status"] = "error"
        row["error_type"] = type(exc).__name__
        msg = str(exc) or repr(exc)
        if not isinstance(exc, HybridOCError | ValueError | TypeError):
            tb = traceback.extract_tb(exc.__traceback__)
            if tb:
                msg += f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})"
        row["error_message"] = msg
    row["wall_time"] = round(time.perf_counter() - t0, 3)
    return row


# --------------------------------------------------------------------------- table
def read_table(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a sweep CSV, numbers parsed (ints, floats; lists from JSON), last row per ``run_id`` wins."""
    path = Path(path)
    if not path.exists():
        return []
    rows: dict[str, dict[str, Any]] = {}
    with path.open(newline="") as f:
        for raw in csv.DictReader(f):
            rows[raw["run_id"]] = {k: _parse(v) for k, v in raw.items() if k is not None}
    return list(rows.values())


def _parse(v: str | None) -> Any:
    if v is None or v == "":
        return None if v is None else ""
    if v[0] in "[{":
        try:
            return json.loads(v)
        except json.JSONDecodeError:
            return v
    for conv in (int, float):
        try:
            return conv(v)
        except ValueError:
            pass
    if v in ("True", "False"):
        return v == "True"
    return v


def _raw_rows(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    if not path.exists():
        return [], []
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        rows = [dict(r) for r in reader]
        return list(reader.fieldnames or []), rows


def _header(runs: Sequence[RunSpec], extra_cols: Sequence[str] = ()) -> list[str]:
    params: list[str] = []
    for r in runs:
        for k in r.overrides:
            if f"p.{k}" not in params:
                params.append(f"p.{k}")
    return [*_HEAD, *params, *METRIC_COLUMNS, *_TAIL, *extra_cols]


def _write_csv(path: Path, header: list[str], rows: Iterable[Mapping[str, Any]]) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=header, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)
    os.replace(tmp, path)


@dataclass
class SweepResult:
    """Outcome of :func:`run_sweep`.

    Attributes
    ----------
    path : Path
        The CSV table.
    rows : list of dict
        One parsed row per run of the spec, in spec order.
    ran, skipped, failed : int
        Runs simulated now, runs found done in the CSV, rows with ``status == "error"``.
    wall_time : float
        Seconds spent in :func:`run_sweep`.
    """

    path: Path
    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    failed: int
    wall_time: float

    def ok(self) -> list[dict[str, Any]]:
        """Rows whose run succeeded."""
        return [r for r in self.rows if r["status"] == "ok"]

    def by_id(self) -> dict[str, dict[str, Any]]:
        return {r["run_id"]: r for r in self.rows}


class _Progress:
    """A one-line progress report on stderr (``\\r``-updated on a terminal)."""

    def __init__(self, total: int, skipped: int, name: str, enabled: bool) -> None:
        self.total, self.skipped, self.name, self.enabled = total, skipped, name, enabled
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()
        self.last = 0.0

    def update(self, row: Mapping[str, Any]) -> None:
        self.done += 1
        self.failed += row.get("status") == "error"
        if not self.enabled:
            return
        now = time.perf_counter()
        todo = self.total - self.skipped
        if not self.tty and now - self.last < 5.0 and self.done < todo:
            return
        self.last = now
        el = now - self.t0
        eta = el / self.done * (todo - self.done) if self.done else math.nan
        line = (
            f"[{self.name}] {self.done}/{todo} runs ({self.skipped} already done, {self.failed} failed) "
            f"elapsed {el:6.0f}s  eta {eta:6.0f}s"
        )
        print(("\r" + line) if self.tty else line, end="" if self.tty else "\n", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.enabled and self.tty:
            print(file=sys.stderr, flush=True)


def run_sweep(
    spec: SweepSpec | str | Path,
    out: str | Path,
    *,
    executor: cf.Executor | None = None,
    max_workers: int | None = None,
    save_arcs: bool = False,
    progress: bool | Callable[[int, int, dict], None] = True,
    resume: bool = True,
) -> SweepResult:
    """Run a sweep into the CSV ``out`` (a directory gets ``<spec name>.csv``).

    Parameters
    ----------
    spec : SweepSpec or path
        The runs (a TOML spec path is read with :func:`load_spec`).
    out : path
        Output CSV file, or a directory.
    executor : concurrent.futures.Executor, optional
        Where runs execute; default a :class:`ProcessPoolExecutor` with ``max_workers``
        workers (all cores). A given executor is not shut down.
    save_arcs : bool
        Write each arc to ``<csv stem>_arcs/<run_id>.npz``.
    progress : bool or callable
        Progress line on stderr, or ``progress(done, total, row)``.
    resume : bool
        Skip runs with an ``ok`` row already in the CSV.
    """
    t_start = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec)
    out = Path(out)
    if out.suffix != ".csv":
        out = out / f"{spec.name}.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    arc_dir = str(out.with_name(out.stem + "_arcs")) if save_arcs else None

    old_header, old_rows = _raw_rows(out) if resume else ([], [])
    latest = {r["run_id"]: r for r in old_rows}
    done = {rid for rid, r in latest.items() if r.get("status") in ("ok", "terminated")}
    header = _header(spec.runs)
    for col in old_header:
        if col not in header:
            header.append(col)
    _write_csv(out, header, latest.values())

    todo = [r for r in spec.runs if r.run_id not in done]
    skipped = len(spec.runs) - len(todo)
    report = _Progress(len(spec.runs), skipped, spec.name, progress is True)
    callback = progress if callable(progress) else None

    own = executor is None and len(todo) > 0
    if own:
        executor = cf.ProcessPoolExecutor(max_workers=max_workers or os.cpu_count())
    try:
        if todo:
            futures = {executor.submit(run_one, r, extras=spec.extras, arc_dir=arc_dir): r for r in todo}
            for fut in cf.as_completed(futures):
                run = futures[fut]
                try:
                    row = fut.result()
                except Exception as exc:  # worker died, unpicklable result, ...
                    row = {
                        "run_id": run.run_id,
                        "label": run.label,
                        "base": run.base_label(),
                        "Ts": run.Ts,
                        "status": "error",
                        "error_type": type(exc).__name__,
                        "error_message": str(exc) or repr(exc),
                    }
                new_cols = [k for k in row if k not in header]
                if new_cols:  # extra-metric columns appear with the first row that has them
                    header.extend(new_cols)
                    _write_csv(out, header, _raw_rows(out)[1])
                with out.open("a", newline="") as f:  # append: a crash loses no finished row
                    csv.DictWriter(f, fieldnames=header, extrasaction="ignore").writerow(row)
                report.update(row)
                if callback is not None:
                    callback(report.done, len(todo), row)
    finally:
        report.close()
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
    # Compact: one row per run_id (last wins), spec runs first in spec order.
    _, cur = _raw_rows(out)
    final = {r["run_id"]: r for r in cur}
    order = [r.run_id for r in spec.runs]
    known = set(order)
    rest = [rid for rid in final if rid not in known]
    _write_csv(out, header, [final[rid] for rid in order + rest if rid in final])
    parsed = {r["run_id"]: r for r in read_table(out)}
    rows = [parsed[rid] for rid in order if rid in parsed]
    failed = sum(r["status"] == "error" for r in rows)
    return SweepResult(out, rows, len(todo), skipped, failed, time.perf_counter() - t_start)


# --------------------------------------------------------------------------- dask, CLI
class dask_executor:
    """Context manager: a :class:`concurrent.futures.Executor` on a Dask cluster.

    >>> # with dask_executor("tcp://scheduler:8786") as ex: run_sweep(spec, "out", executor=ex)

    Dask is an optional extra: ``pip install hybrid-oc[dask]``.
    """

    def __init__(self, address: Any) -> None:
        try:
            from dask.distributed import Client
        except ImportError as exc:
            raise ConfigError(
                "a Dask scheduler was given but dask.distributed is not installed; "
                "install the extra: pip install hybrid-oc[dask]"
            ) from exc
        self.client = Client(address)
        self.executor = self.client.get_executor()

    def __enter__(self) -> cf.Executor:
        return self.executor

    def __exit__(self, *exc: Any) -> None:
        self.client.close()


def main_sweep(
    spec_path: str | Path,
    out_dir: str | Path,
    *,
    executor: cf.Executor | None = None,
    scheduler: str | None = None,
    save_arcs: bool = False,
    quiet: bool = False,
    workers: int | None = None,
) -> int:
    """CLI entry (``hybrid-oc sweep SPEC --out DIR``): returns the exit code.

    ``executor`` wins over ``scheduler`` (a Dask address), which wins over a local
    process pool of ``workers`` processes (default: all cores).

    0 when every run succeeded, 1 when some runs failed or terminated early (their rows
    say why), 2 for a bad spec or a missing Dask extra.
    """
    try:
        spec = load_spec(spec_path)
        if scheduler is not None and executor is None:
            with dask_executor(scheduler) as ex:
                res = run_sweep(spec, out_dir, executor=ex, save_arcs=save_arcs, progress=not quiet)
        else:
            res = run_sweep(
                spec, out_dir, executor=executor, max_workers=workers, save_arcs=save_arcs, progress=not quiet
            )
    except ConfigError as exc:
        print(f"hybrid-oc sweep: error: {exc}", file=sys.stderr)
        return 2
    bad = [r for r in res.rows if r["status"] != "ok"]
    if not quiet:
        print(
            f"{len(res.rows)} runs in {res.path} ({res.ran} run now, {res.skipped} already done, "
            f"{res.failed} failed, {len(bad) - res.failed} terminated early) in {res.wall_time:.1f} s",
            file=sys.stderr,
        )
        for r in bad[:5]:
            why = r["error_message"] or r.get("message", "")
            print(f"  {r['run_id']} {r['status']}: {r['error_type']} {why}", file=sys.stderr)
    return 1 if bad else 0
