"""Parameter sweeps: a grid or a list of runs in, a tidy table out.

A sweep is a list of :class:`RunSpec` (a base scenario plus overrides). Each run is
simulated in a worker of any :class:`concurrent.futures.Executor` (a local
:class:`~concurrent.futures.ProcessPoolExecutor` by default, or a Dask cluster through
``dask.distributed.Client(address).get_executor()``), and becomes one row of a CSV
table: the run's parameters, its metrics (grid and exact), termination cause, wall time,
and, if it failed, the error type and message (a failing run never stops the sweep).

Rows are keyed by :attr:`RunSpec.run_id`, a stable hash of what the run runs (a scenario
file by its contents, numbers by value), so a sweep is **resumable**: runs whose row in
the output CSV has ``status`` ``"ok"`` or ``"terminated"`` and every extra of the spec
are skipped; failed runs are retried.

**Workers.** The default pool keeps as many runs in flight as it has workers. A worker
that dies (a crash, ``os._exit``, the out-of-memory killer) breaks the pool and the runs
in flight with it: each of those is repeated alone, so only the run that kills its
worker becomes an ``error`` row, and the sweep goes on with a new pool. Ctrl-C (and
SIGTERM, in ``hybrid-oc sweep``) drops the runs not started and terminates the workers
(:mod:`hybrid_oc.pools`); the rows written stay and the same command resumes.

**Durability.** The CSV stays the one file of record (a format every tool reads, and
the committed report caches keep working), made crash-safe instead of moved into a
database: each finished row is appended, flushed and ``fsync``-ed before the next one
is written, and carries a ``row_sha`` column (a SHA-256 prefix of its other non-empty
cells), so a row cut by a crash or a kill is recognised. Rewrites of the whole file
(a new extra column, the final compaction) go to a temporary file that is fsynced and
renamed over the CSV, which is atomic. On resume every row is checked (complete
record, all fields present, checksum; for files written before the checksum existed:
a complete line with parseable metrics) and damaged rows are dropped and re-run. A
lock (``fcntl`` record lock on ``<csv>.lock``, released by the kernel when the process
dies, so a killed sweep never leaves a stale lock) stops a second sweep from writing
into the same CSV: it fails with :class:`~hybrid_oc.errors.OutputBusyError`.

**Validation.** The whole spec is checked before the first run: every run's scenario
is built (unknown override keys, bad values, unknown base scenarios and engines are
reported with the key and the run) and its metric grid checked.

**Trust.** ``extras`` name Python code (``"module:function"``) that is imported and run
in every worker. A spec *file* may list them only when the caller says it trusts the
file: ``hybrid-oc sweep --trust-extras`` / ``load_spec(path, trust_extras=True)``.
Extras given in Python (``SweepSpec(..., extras=...)``) are the caller's own code.

**Spreadsheet safety.** Free-text cells (``label``, ``base``, messages, string
parameters) that begin with ``=``, ``+``, ``-``, ``@``, a tab, a carriage return or an
apostrophe get a leading apostrophe (``'=1+1``), so a spreadsheet shows them as text
instead of evaluating a formula; :func:`read_table` and :func:`load_results` remove it.

Termination causes are the lower-case :class:`~hybrid_oc.result.TerminationCause`
values (``t_reached_end``, ...), as in ``result.json``; older tables that spelled them
``T_REACHED_END`` are read as the lower-case values.

Spec file (TOML)::

    [sweep]
    name = "ex1-setc-gain"
    base = "ex1-setc-a1"        # a scenario name or TOML path; or an inline [sweep.base] table
    engine = "sampled"          # optional: overrides the base scenario's engine
    Ts = 0.001                  # grid of the metrics (default 0.001 s)
    extras = []                 # optional "module:function" hooks, f(arc) -> dict of floats:
                                # trusted code, run only with --trust-extras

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
import functools
import hashlib
import importlib
import io
import itertools
import json
import math
import numbers
import os
import re
import socket
import sys
import tempfile
import threading
import time
import tomllib
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hybrid_oc.command import FilteredSquareWave, command_from_dict
from hybrid_oc.errors import ConfigError, HybridOCError, MissingExtraError, OutputBusyError, integer
from hybrid_oc.metrics import Metrics
from hybrid_oc.pools import OwnPool, interrupt_exit_code, max_local_workers, terminate_as_interrupt
from hybrid_oc.scenarios import ENGINES, Scenario, check_grid, read_text_file, resolve, scenario_from_dict

__all__ = [
    "METRIC_COLUMNS",
    "RunSpec",
    "SweepResult",
    "SweepSpec",
    "build_scenario",
    "dask_executor",
    "load_results",
    "load_spec",
    "main_sweep",
    "read_table",
    "run_one",
    "run_sweep",
    "scenario_spec",
    "validate_spec",
    "writable_dir",
]

#: Metric columns of every row, in order: the fields of :class:`~hybrid_oc.metrics.Metrics`
#: (``Ts`` and ``horizon`` excepted, which are run parameters).
METRIC_COLUMNS = tuple(f.name for f in dataclasses.fields(Metrics) if f.name not in ("Ts", "horizon"))
_HEAD = ("run_id", "label", "base", "engine", "Ts", "status", "error_type", "error_message")
_TAIL = ("termination", "t_final", "message", "wall_time", "extras")
_CHECK = "row_sha"
_FLOAT_METRICS = {"rmse", "effort", "peak_u", "rmse_exact", "effort_exact", "peak_u_dense"}
_EXTRA_KEYS = {"command", "period", "tau", "x0_seed"}
_STATUSES = ("ok", "terminated", "error")
_RUN_ID = re.compile(r"[0-9a-f]{16}")
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r", "'")


def _neutral(text: Any) -> Any:
    """A free-text cell that a spreadsheet will not evaluate: ``'=1+1`` for ``=1+1``."""
    if isinstance(text, str) and text.startswith(_FORMULA_START):
        return "'" + text
    return text


def _legacy_causes() -> dict[str, str]:
    from hybrid_oc.result import TerminationCause

    return {c.name: c.value for c in TerminationCause}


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


def _id_value(value: Any) -> Any:
    """``value`` as it enters a run id: an integral float as the integer (``1.0`` and ``1``
    are one run), containers element by element."""
    if isinstance(value, Mapping):
        return {k: _id_value(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_id_value(v) for v in value]
    if isinstance(value, float) and value.is_integer() and abs(value) < 2**53:
        return int(value)
    return value


def _is_file_base(base: Any) -> bool:
    """Whether a run's base names a scenario file (``.toml``), not a named scenario."""
    return isinstance(base, str) and base.endswith(".toml")


def _base_key(base: Any) -> Any:
    """The base as it enters a run id: a scenario file by its contents (editing the file
    makes new runs; moving it does not), anything else as given."""
    if _is_file_base(base):
        try:
            data = Path(base).read_bytes()
        except OSError:  # a missing file: the run fails on it, keyed by its path
            return base
        return {"toml_sha256": hashlib.sha256(data).hexdigest()}
    return _id_value(base)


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
        if isinstance(self.Ts, bool) or not (
            isinstance(self.Ts, numbers.Real) and math.isfinite(self.Ts) and self.Ts > 0
        ):
            raise ConfigError(f"`Ts` must be > 0 and finite (got {self.Ts!r}).")
        object.__setattr__(self, "Ts", float(self.Ts))
        if self.engine is not None and (not isinstance(self.engine, str) or self.engine not in ENGINES):
            raise ConfigError(f"`engine` must be one of {list(ENGINES)} (got {self.engine!r}).")
        if not isinstance(self.label, str):
            raise ConfigError(f"`label` must be a string (got {self.label!r}).")
        for k in self.overrides:
            if not isinstance(k, str):
                raise ConfigError(f"override keys must be strings (got {k!r}).")

    @functools.cached_property
    def run_id(self) -> str:
        """Stable hash (16 hex digits) of ``base`` (a scenario file: its contents, read
        once per spec), ``overrides``, ``engine`` and ``Ts``; numbers by value (``1`` and
        ``1.0`` alike)."""
        key = {
            "base": _base_key(self.base),
            "overrides": _id_value(self.overrides),
            "engine": self.engine,
            "Ts": _id_value(self.Ts),
        }
        return hashlib.sha256(_canonical(key).encode()).hexdigest()[:16]

    @property
    def legacy_run_id(self) -> str:
        """The id tables written before 2026-12-15 used (the base's path, numbers as
        written): :func:`run_sweep` re-keys such rows on resume (a TOML base's are run
        again, since the file may have changed)."""
        key = {"base": self.base, "overrides": self.overrides, "engine": self.engine, "Ts": self.Ts}
        return hashlib.sha256(_canonical(key).encode()).hexdigest()[:16]

    @property
    def base_is_file(self) -> bool:
        return _is_file_base(self.base)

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
    its keys become columns ``x.<key>``. Hooks are code: a spec *file* may name them
    only with ``trust_extras=True`` (:func:`load_spec`).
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
        if not isinstance(self.name, str) or not self.name.strip() or any(c in self.name for c in "/\\\0"):
            raise ConfigError(
                f"`name` must be a non-empty string without path separators (got {self.name!r})."
            )
        if isinstance(self.extras, str) or not isinstance(self.extras, Sequence):
            raise ConfigError(f"`extras` must be a list of 'module:function' strings (got {self.extras!r}).")
        for ex in self.extras:
            if not isinstance(ex, str) or not re.fullmatch(r"[A-Za-z_][\w.]*:[A-Za-z_]\w*", ex):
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
        if grid is not None and not isinstance(grid, Mapping):
            raise ConfigError(f"`grid` must be a table of lists (got {grid!r:.200}).")
        grid = dict(grid or {})
        for k, v in grid.items():
            if isinstance(v, str | bytes) or not isinstance(v, Sequence):
                raise ConfigError(f"grid values must be lists (got {k} = {v!r}).")
            if len(v) == 0:
                raise ConfigError(f"grid `{k}` is an empty list.")
        keys = list(grid)
        points = [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*grid.values())]
        if runs is not None and any(not isinstance(r, Mapping) for r in runs):
            raise ConfigError("`runs` must be a list of tables ([[runs]]).")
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


def load_spec(path: str | Path, *, trust_extras: bool = False) -> SweepSpec:
    """Read a TOML sweep spec (format in the module docstring); errors name the field.

    ``extras`` in the file are code that every run imports and calls: they are refused
    unless ``trust_extras`` is true (the CLI's ``--trust-extras``).
    """
    path = Path(path)
    text = read_text_file(path, what="sweep spec")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    unknown = set(data) - {"sweep", "grid", "runs"}
    if unknown:
        raise ConfigError(f"{path}: unknown table(s) {sorted(unknown)}; allowed: ['grid', 'runs', 'sweep'].")
    sw = data.get("sweep", {})
    if not isinstance(sw, dict):
        raise ConfigError(f"{path}: `sweep` must be a table ([sweep]).")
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
    if runs is not None:
        for r in runs:
            rb = r.get("base") if isinstance(r, dict) else None
            if isinstance(rb, str) and rb.endswith(".toml") and not Path(rb).is_absolute():
                r["base"] = str((path.parent / rb).resolve())
    grid = data.get("grid", {})
    if not isinstance(grid, dict):
        raise ConfigError(f"{path}: `grid` must be a table ([grid]).")
    extras = sw.get("extras", [])
    if not isinstance(extras, list):
        raise ConfigError(
            f"{path}: `sweep.extras` must be a list of 'module:function' strings (got {extras!r})."
        )
    if extras and not trust_extras:
        raise ConfigError(
            f"{path}: `sweep.extras` names code to import and run ({', '.join(map(repr, extras))}); "
            "run it only if you trust this spec: pass --trust-extras (load_spec(..., trust_extras=True))."
        )
    name = sw.get("name", path.stem)
    if not isinstance(name, str):
        raise ConfigError(f"{path}: `sweep.name` must be a string (got {name!r}).")
    Ts = sw.get("Ts", 1e-3)
    if isinstance(Ts, bool) or not isinstance(Ts, int | float):
        raise ConfigError(f"{path}: `sweep.Ts` must be a number (got {Ts!r}).")
    try:
        return SweepSpec.from_grid(
            base,
            grid,
            runs=runs,
            engine=sw.get("engine"),
            Ts=Ts,
            name=name,
            extras=tuple(extras),
        )
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def validate_spec(spec: SweepSpec, *, check_extras: bool = True) -> None:
    """Check every run of ``spec`` before any runs: raises :class:`ConfigError` naming the key.

    Builds each run's scenario (base, override keys and values, engine and its options)
    and checks its metric grid; with ``check_extras``, imports each extra and checks that
    it is callable (extras are trusted code by then).
    """
    problems: list[str] = []
    for k, run in enumerate(spec.runs, start=1):
        try:
            sc = build_scenario(run)
            check_grid(sc.horizon, run.Ts, name="Ts")
        except Exception as exc:
            if not isinstance(exc, ConfigError):
                exc = ConfigError(f"{type(exc).__name__}: {exc}")
            where = f"run {k} of {len(spec.runs)}"
            if run.label:
                where += f" (label {run.label!r})"
            if run.overrides:
                where += f" {_canonical(run.overrides)[:120]}"
            problems.append(f"{where}: {exc}")
            if len(problems) >= 3:
                break
    if problems:
        more = " (stopped at the first 3 bad runs)" if len(problems) >= 3 else ""
        raise ConfigError(
            "the sweep spec is invalid, no run was started" + more + ":\n  " + "\n  ".join(problems)
        )
    if check_extras:
        for hook in spec.extras:
            try:
                fn = _load_hook(hook)
            except Exception as exc:
                raise ConfigError(
                    f"`extras` entry {hook!r} cannot be loaded: {type(exc).__name__}: {exc}"
                ) from None
            if not callable(fn):
                raise ConfigError(f"`extras` entry {hook!r} is not callable.")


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
        if not isinstance(cur, FilteredSquareWave):
            raise ConfigError(
                f"`period`/`tau` rebuild a filtered square wave, but the base's command is "
                f"{cur.to_dict().get('kind', type(cur).__name__)!r}; give a whole `command` table instead."
            )
        period = ov.pop("period", getattr(cur, "period", 20.0))
        tau = ov.pop("tau", getattr(cur, "tau", 0.25))
        amp = getattr(cur, "amplitude", 1.0) if isinstance(cur, FilteredSquareWave) else 1.0
        sc = dataclasses.replace(sc, command=FilteredSquareWave(period=period, tau=tau, amplitude=amp))
    if "x0_seed" in ov:
        seed = ov.pop("x0_seed")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigError(f"`x0_seed` must be an integer >= 0 (got {seed!r}).")
        if "x0" in ov:
            raise ConfigError("give `x0` or `x0_seed`, not both.")
        ov["x0"] = np.random.default_rng(seed).uniform(-1.0, 1.0, sc.network.n)
    if run.engine is not None:
        ov.setdefault("engine", run.engine)
    return sc.with_overrides(**ov) if ov else sc


def _load_hook(spec: str) -> Callable[[Any], Mapping[str, Any]]:
    mod, _, fn = spec.partition(":")
    try:
        return getattr(importlib.import_module(mod), fn)
    except AttributeError:
        raise ConfigError(f"`extras` entry {spec!r}: module {mod!r} has no attribute {fn!r}.") from None


def _fmt(v: Any) -> Any:
    if isinstance(v, str):
        return _neutral(v)
    if isinstance(v, bool | np.bool_):
        return str(bool(v))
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

    row = _run_row(run, "ok", "", "")
    t0 = time.perf_counter()
    try:
        sc = build_scenario(run)
        row["engine"] = sc.engine
        arc = simulate(sc)
        row.update(
            termination=arc.termination.value,
            t_final=arc.t_final,
            message=_neutral(arc.message),
        )
        try:
            m = arc.metrics(run.Ts)
        except Exception as exc:  # a run stopped before the first sample: keep its termination
            if arc.success:
                raise
            m = None
            row["error_type"] = type(exc).__name__
            row["error_message"] = _neutral(f"metrics not computed: {exc}")
        for k in METRIC_COLUMNS if m is not None else ():
            row[k] = _fmt(getattr(m, k))
        for hook in extras:
            for k, v in dict(_load_hook(hook)(arc)).items():
                row[f"x.{k}"] = _fmt(v)
        if extras:
            row["extras"] = _neutral(";".join(extras))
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
        row["error_message"] = _neutral(msg)
    row["wall_time"] = round(time.perf_counter() - t0, 3)
    return row


# --------------------------------------------------------------------------- table
def _checksum(row: Mapping[str, Any]) -> str:
    """SHA-256 prefix of a row's non-empty cells (as written), independent of column order."""
    items = sorted((str(k), _cell(v)) for k, v in row.items() if k != _CHECK and k is not None)
    text = "\x1f".join(f"{k}\x1e{v}" for k, v in items if v != "")
    return hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()[:16]


def _cell(v: Any) -> str:
    return "" if v is None else str(v)


def _legacy_row_ok(r: Mapping[str, str]) -> bool:
    """Structural check of a row written before ``row_sha`` existed."""
    if r.get("status") not in _STATUSES:
        return False
    if r.get("status") == "error":
        return bool(r.get("error_type"))
    try:
        for k in METRIC_COLUMNS:
            v = r.get(k) or ""
            if k == "events_per_node":
                if not isinstance(json.loads(v), list):
                    return False
            elif k == "events":
                int(v)
            elif k in _FLOAT_METRICS:
                float(v)
        float(r.get("wall_time") or "")
        float(r.get("t_final") or "")
    except (ValueError, TypeError):
        return False
    return bool(r.get("termination"))


def _scan(path: Path) -> tuple[list[str], list[dict[str, str]], int]:
    """``(header, valid rows, damaged count)`` of a sweep CSV; damaged rows are left out.

    A row is valid when it is a complete record (the file's last record must end with a
    newline), has exactly the header's fields, a well-formed ``run_id`` and ``status``,
    and a matching ``row_sha`` (or, in files without that column, parseable metrics).
    """
    if not path.exists():
        return [], [], 0
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read the sweep table {str(path)!r}: {exc.strerror or exc}.") from None
    text = data.decode("utf-8", errors="surrogateescape")
    damaged = 0
    if text and not text.endswith("\n"):  # the last record was cut: drop it
        cut = text.rfind("\n")
        text = text[: cut + 1] if cut >= 0 else ""
        damaged += 1
    records = list(csv.reader(io.StringIO(text, newline="")))
    if not records:
        return [], [], damaged
    header = records[0]
    if "run_id" not in header or "status" not in header or len(set(header)) != len(header):
        raise ConfigError(
            f"{path} is not a hybrid-oc sweep table (header {header[:6]!r}...); choose another --out "
            "or remove the file."
        )
    causes = _legacy_causes()
    has_check = _CHECK in header
    rows = []
    for rec in records[1:]:
        if len(rec) != len(header):
            damaged += 1
            continue
        r = dict(zip(header, rec, strict=True))
        if not _RUN_ID.fullmatch(r["run_id"]) or r["status"] not in _STATUSES:
            damaged += 1
            continue
        if has_check:
            if r[_CHECK] != _checksum(r):
                damaged += 1
                continue
        elif not _legacy_row_ok(r):
            damaged += 1
            continue
        if r.get("termination") in causes:  # one spelling: the enum's value
            r["termination"] = causes[r["termination"]]
        rows.append(r)
    return header, rows, damaged


def read_table(path: str | Path) -> list[dict[str, Any]]:
    """Valid rows of a sweep CSV, numbers parsed (ints, floats; lists from JSON), last row per ``run_id`` wins.

    Damaged rows (cut by a crash, failing their checksum) are left out; text cells lose
    the apostrophe that neutralises spreadsheet formulas (module docstring).
    """
    _, raw, _ = _scan(Path(path))
    rows: dict[str, dict[str, Any]] = {}
    for r in raw:
        rows[r["run_id"]] = {k: _text(v) if k in _TEXT else _parse(v) for k, v in r.items() if k != _CHECK}
    return list(rows.values())


#: Columns that hold text whatever it looks like (a run id of 16 digits, a label "1.0").
_TEXT = frozenset({"run_id", "label", "base", "engine", "status", "error_type", "error_message",
                   "termination", "message", "extras"})  # fmt: skip


def _text(v: str | None) -> str | None:
    return v[1:] if v and v[0] == "'" else v


def load_results(path: str | Path):
    """A sweep CSV as a :class:`pandas.DataFrame`, one row per run (needs ``hybrid-oc[pandas]``).

    Columns as in the CSV (``p.*`` parameters, metrics, ``x.*`` extras); ``events_per_node``
    holds lists, empty cells are missing values.
    """
    pd = _pandas()
    rows = read_table(path)
    df = pd.DataFrame(rows)
    return df.replace("", None) if len(df) else df


def _pandas():
    try:
        import pandas
    except ImportError:
        raise MissingExtraError(
            "pandas is not installed; DataFrame export needs the extra: pip install 'hybrid-oc[pandas]'"
        ) from None
    return pandas


def _parse(v: str | None) -> Any:
    if v is None or v == "":
        return None if v is None else ""
    if v[0] == "'":  # a neutralised text cell
        return v[1:]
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


def _header(runs: Sequence[RunSpec], extra_cols: Sequence[str] = ()) -> list[str]:
    params: list[str] = []
    for r in runs:
        for k in r.overrides:
            if f"p.{k}" not in params:
                params.append(f"p.{k}")
    return [*_HEAD, *params, *METRIC_COLUMNS, *_TAIL, *extra_cols]


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def _line(header: Sequence[str], row: Mapping[str, Any]) -> str:
    buf = io.StringIO()
    full = {k: _cell(row.get(k)) for k in header if k != _CHECK}
    full[_CHECK] = _checksum(full)
    csv.DictWriter(buf, fieldnames=list(header), extrasaction="ignore").writerow(full)
    return buf.getvalue()


def _write_csv(path: Path, header: list[str], rows: Iterable[Mapping[str, Any]]) -> None:
    """Atomic rewrite: a temporary file, fsynced, renamed over ``path``."""
    if _CHECK in header:
        header = [h for h in header if h != _CHECK]
    header = [*header, _CHECK]
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="", encoding="utf-8", errors="surrogateescape") as f:
        csv.writer(f).writerow(header)
        for r in rows:
            f.write(_line(header, r))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _append(path: Path, header: Sequence[str], row: Mapping[str, Any]) -> None:
    """Append one row durably (write, flush, fsync) before the caller goes on."""
    with path.open("a", newline="", encoding="utf-8", errors="surrogateescape") as f:
        f.write(_line(header, row))
        f.flush()
        os.fsync(f.fileno())


def writable_dir(path: str | Path, *, name: str = "--out", files: Sequence[str] = ()) -> Path:
    """Create directory ``path`` if needed and check that files can be written in it.

    ``files`` will be written into it: none may be a directory. Raises
    :class:`ConfigError` naming ``name`` (an existing file, a path below a file, a
    read-only or missing place).
    """
    path = Path(path)
    if str(path).strip() == "":
        raise ConfigError(f"`{name}` must not be empty.")
    if path.exists() and not path.is_dir():
        raise ConfigError(
            f"`{name}` {str(path)!r} is an existing file, not a directory; choose another path."
        )
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(
            f"`{name}` {str(path)!r}: cannot create the directory ({exc.strerror or exc})."
        ) from None
    try:
        with tempfile.NamedTemporaryFile(dir=path, prefix=".hybrid-oc-probe-"):
            pass
    except OSError as exc:
        raise ConfigError(f"`{name}` {str(path)!r} is not writable ({exc.strerror or exc}).") from None
    for f in files:
        if (path / f).is_dir():
            raise ConfigError(f"`{name}` {str(path)!r}: {f!r} inside it is a directory; cannot write {f}.")
    return path


class _Lock:
    """Exclusive lock on ``<csv>.lock``: a POSIX record lock (``fcntl.lockf``).

    The kernel drops it when the process ends, however it ends, so a killed sweep leaves
    no stale lock; record locks are not inherited by forked pool workers. An in-process
    registry catches a second sweep into the same CSV from the same process.
    """

    _held: set[str] = set()  # noqa: RUF012 - process-wide registry
    _mutex = threading.Lock()

    def __init__(self, csv_path: Path) -> None:
        self.path = csv_path.with_name(csv_path.name + ".lock")
        self.key = str(self.path.resolve())
        self.fd: int | None = None

    def _busy(self, detail: str) -> OutputBusyError:
        try:
            who = self.path.read_text().strip()
        except OSError:
            who = ""
        return OutputBusyError(
            f"another sweep is writing {str(self.path.with_suffix(''))!r} ({who or detail}); wait for it "
            f"to finish or choose another --out (the lock is {str(self.path)!r})."
        )

    def __enter__(self) -> _Lock:
        with self._mutex:
            if self.key in self._held:
                raise self._busy("in this process")
            try:
                import fcntl
            except ImportError:  # pragma: no cover - not POSIX: no lock
                fcntl = None
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise ConfigError(
                    f"cannot create the lock file {str(self.path)!r}: {exc.strerror}."
                ) from None
            if fcntl is not None:
                try:
                    fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError:
                    os.close(fd)
                    raise self._busy("another process") from None
            os.ftruncate(fd, 0)
            os.write(
                fd,
                f"pid {os.getpid()} on {socket.gethostname()} since {time.strftime('%Y-%m-%dT%H:%M:%S')}\n".encode(),
            )
            self.fd = fd
            self._held.add(self.key)
        return self

    def __exit__(self, *exc: Any) -> None:
        with self._mutex:
            self._held.discard(self.key)
            if self.fd is not None:
                try:
                    os.ftruncate(self.fd, 0)
                finally:
                    os.close(self.fd)  # closing releases the record lock
                self.fd = None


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
    damaged : int
        Rows found damaged in the CSV when the sweep started (dropped; their runs re-run).
    """

    path: Path
    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    failed: int
    wall_time: float
    damaged: int = 0

    def ok(self) -> list[dict[str, Any]]:
        """Rows whose run succeeded."""
        return [r for r in self.rows if r["status"] == "ok"]

    def by_id(self) -> dict[str, dict[str, Any]]:
        return {r["run_id"]: r for r in self.rows}

    def to_pandas(self):
        """The rows as a :class:`pandas.DataFrame` (needs ``hybrid-oc[pandas]``)."""
        pd = _pandas()
        df = pd.DataFrame(self.rows)
        return df.replace("", None) if len(df) else df


class _Progress:
    """Progress lines on stderr (``\\r``-updated on a terminal, a line every 5 s otherwise)
    and in ``<csv stem>.progress.log`` beside the table."""

    def __init__(self, total: int, skipped: int, name: str, enabled: bool, log: Path | None = None) -> None:
        self.total, self.skipped, self.name, self.enabled = total, skipped, name, enabled
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()
        self.last = 0.0
        self.log = None
        if log is not None:
            try:
                self.log = log.open("a", buffering=1)
                self.log.write(
                    f"# {time.strftime('%Y-%m-%dT%H:%M:%S')} sweep {name}: {total} runs, {skipped} already done\n"
                )
            except OSError:
                self.log = None

    def update(self, row: Mapping[str, Any]) -> None:
        self.done += 1
        self.failed += row.get("status") == "error"
        now = time.perf_counter()
        todo = self.total - self.skipped
        el = now - self.t0
        eta = el / self.done * (todo - self.done) if self.done else math.nan
        line = (
            f"[{self.name}] {self.done}/{todo} runs ({self.skipped} already done, {self.failed} failed) "
            f"elapsed {el:6.0f}s  eta {eta:6.0f}s"
        )
        if self.log is not None:
            self.log.write(f"{line}  last {row.get('run_id')} {row.get('status')}\n")
        if not self.enabled:
            return
        if not self.tty and now - self.last < 5.0 and self.done < todo:
            return
        self.last = now
        print(("\r" + line) if self.tty else line, end="" if self.tty else "\n", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.enabled and self.tty:
            print(file=sys.stderr, flush=True)
        if self.log is not None:
            self.log.write(f"# end: {self.done} runs done, {self.failed} failed\n")
            self.log.close()
            self.log = None


def _workers(value: Any) -> int | None:
    if value is None:
        return None
    return integer("workers", value, minimum=1, maximum=max_local_workers())


def _csv_path(out: Path, spec: SweepSpec) -> Path:
    if out.suffix == ".csv":
        if out.is_dir():
            raise ConfigError(f"`out` {str(out)!r} is a directory named like a CSV file; give a file path.")
        writable_dir(out.parent, name="out")
        return out
    writable_dir(out, name="out")
    path = out / f"{spec.name}.csv"
    if path.is_dir():
        raise ConfigError(f"`out` {str(out)!r}: {path.name!r} inside it is a directory.")
    return path


def run_sweep(
    spec: SweepSpec | str | Path,
    out: str | Path,
    *,
    executor: cf.Executor | None = None,
    max_workers: int | None = None,
    save_arcs: bool = False,
    progress: bool | Callable[[int, int, dict], None] = True,
    resume: bool = True,
    trust_extras: bool = False,
    validate: bool = True,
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
    max_workers : int, optional
        Size of the default process pool, ``>= 1``.
    save_arcs : bool
        Write each arc to ``<csv stem>_arcs/<run_id>.npz``.
    progress : bool or callable
        Progress line on stderr, or ``progress(done, total, row)``. Either way progress
        lines go to ``<csv stem>.progress.log``.
    resume : bool
        Skip runs with a valid ``ok``/``terminated`` row already in the CSV that has every
        extra of the spec; ``False`` removes the spec's own rows and runs them all again.
        Rows of runs not in the spec stay in the table either way.
    trust_extras : bool
        Let a spec *file* run the code its ``extras`` name (:func:`load_spec`).
    validate : bool
        Check the whole spec before the first run (:func:`validate_spec`); with ``False``
        a bad run becomes an ``error`` row instead.

    Raises
    ------
    ConfigError
        A bad spec, ``max_workers`` or ``out``, before anything runs.
    OutputBusyError
        Another sweep is writing into the same CSV.
    """
    t_start = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec, trust_extras=trust_extras)
    max_workers = _workers(max_workers)
    if validate:
        validate_spec(spec)
    out = _csv_path(Path(out), spec)
    # absolute: the workers (a Dask cluster's) may run in another directory
    arc_dir = str(out.with_name(out.stem + "_arcs").resolve()) if save_arcs else None
    with _Lock(out):
        return _run_locked(spec, out, executor, max_workers, arc_dir, progress, resume, t_start)


def _run_locked(
    spec: SweepSpec,
    out: Path,
    executor: cf.Executor | None,
    max_workers: int | None,
    arc_dir: str | None,
    progress: bool | Callable[[int, int, dict], None],
    resume: bool,
    t_start: float,
) -> SweepResult:
    stale = out.with_name(out.name + ".tmp")
    if stale.exists():  # a rewrite cut by a crash; the CSV itself is intact
        stale.unlink()
    # rows of other runs in the table are kept whatever ``resume`` says (no data lost);
    # resume=False drops this spec's own rows first (its runs are all run again)
    old_header, old_rows, damaged = _scan(out)
    latest = {r["run_id"]: r for r in old_rows}
    for run in spec.runs:  # rows keyed as before 2026-12-15
        old = run.legacy_run_id
        if old != run.run_id and old in latest:
            row = latest.pop(old)
            if run.run_id not in latest and not run.base_is_file:
                latest[run.run_id] = {**row, "run_id": run.run_id}
    if not resume:
        for run in spec.runs:
            latest.pop(run.run_id, None)
    done = {rid for rid, r in latest.items() if resume and _row_done(r, spec.extras)}
    if arc_dir is not None:  # --save-arcs: a row done without its arc file is run again for it
        done = {rid for rid in done if (Path(arc_dir) / f"{rid}.npz").exists()}
    header = _header(spec.runs)
    for col in old_header:
        if col not in header and col != _CHECK:
            header.append(col)
    _write_csv(out, header, latest.values())
    header = [*header, _CHECK]

    todo = [r for r in spec.runs if r.run_id not in done]
    skipped = len(spec.runs) - len(todo)
    log = out.with_name(out.stem + ".progress.log")
    report = _Progress(len(spec.runs), skipped, spec.name, progress is True, log=log)
    if damaged and report.log is not None:
        report.log.write(f"# {damaged} damaged row(s) dropped; their runs are re-run\n")
    if damaged and progress is True:
        print(f"[{spec.name}] {damaged} damaged row(s) in {out} dropped; re-running them", file=sys.stderr)
    callback = progress if callable(progress) else None

    def record(row: dict[str, Any]) -> None:
        nonlocal header
        new_cols = [k for k in row if k not in header]
        if new_cols:  # extra-metric columns appear with the first row that has them
            header = [*header[:-1], *new_cols, _CHECK]
            _write_csv(out, header, _scan(out)[1])
        _append(out, header, row)  # durable before the next row
        report.update(row)
        if callback is not None:
            callback(report.done, len(todo), row)

    try:
        if todo and executor is not None:
            _run_on(executor, todo, spec.extras, arc_dir, record)
        elif todo:
            # no more workers than runs: a worker costs a process whether it runs or not
            _run_on_pool(min(max_workers or os.cpu_count() or 1, max(len(todo), 1)), todo, spec.extras, arc_dir, record)
    finally:
        report.close()
    # Compact: one row per run_id (last wins), spec runs first in spec order.
    _, cur, _ = _scan(out)
    final = {r["run_id"]: r for r in cur}
    order = [r.run_id for r in spec.runs]
    known = set(order)
    rest = [rid for rid in final if rid not in known]
    _write_csv(out, header, [final[rid] for rid in order + rest if rid in final])
    parsed = {r["run_id"]: r for r in read_table(out)}
    rows = [parsed[rid] for rid in order if rid in parsed]
    failed = sum(r["status"] == "error" for r in rows)
    return SweepResult(out, rows, len(todo), skipped, failed, time.perf_counter() - t_start, damaged)


def _row_done(row: Mapping[str, str], extras: Sequence[str]) -> bool:
    """Whether a row read back from the table is finished for a spec with ``extras``:
    status ``ok``/``terminated`` and every extra computed. Rows written before the
    ``extras`` column existed count as having their extras if they have any ``x.*`` cell."""
    if row.get("status") not in ("ok", "terminated"):
        return False
    if not extras:
        return True
    have = row.get("extras")
    if not have:
        return any(k.startswith("x.") and v for k, v in row.items() if isinstance(k, str))
    return set(extras) <= set(have.split(";"))


def _run_row(run: RunSpec, status: str, error_type: str, error_message: str) -> dict[str, Any]:
    """The head of a run's row: its id, label, base, engine, grid, status and parameters."""
    row: dict[str, Any] = {
        "run_id": run.run_id,
        "label": _neutral(run.label),
        "base": _neutral(run.base_label()),
        "engine": run.engine or "",
        "Ts": run.Ts,
        "status": status,
        "error_type": error_type,
        "error_message": _neutral(error_message),
    }
    for k, v in run.overrides.items():
        row[f"p.{k}"] = _fmt(v)
    return row


def _failed_row(run: RunSpec, exc: BaseException, message: str | None = None) -> dict[str, Any]:
    """The ``error`` row of a run whose worker gave no row (died, unpicklable result, ...)."""
    return _run_row(run, "error", type(exc).__name__, message or str(exc) or repr(exc))


def _run_on(executor: cf.Executor, todo: Sequence[RunSpec], extras: Sequence[str], arc_dir: str | None,
            record: Callable[[dict[str, Any]], None]) -> None:  # fmt: skip
    """Every run of ``todo`` on a caller's executor (a Dask cluster retries lost workers itself)."""
    futures = {executor.submit(run_one, r, extras=extras, arc_dir=arc_dir): r for r in todo}
    try:
        for fut in cf.as_completed(futures):
            try:
                row = fut.result()
            except Exception as exc:  # worker died, unpicklable result, ...
                row = _failed_row(futures[fut], exc)
            record(row)
    except BaseException:  # interrupted: drop what has not started
        for fut in futures:
            fut.cancel()
        raise


def _run_on_pool(workers: int, todo: Sequence[RunSpec], extras: Sequence[str], arc_dir: str | None,
                 record: Callable[[dict[str, Any]], None]) -> None:  # fmt: skip
    """Every run of ``todo`` on an own process pool, at most ``workers`` in flight.

    A worker that dies (a crash, ``os._exit``, the OOM killer) breaks the whole pool and
    every run in flight with it. Those runs are suspects: each is run again alone in a
    fresh one-process pool, so only the run that kills its worker becomes an ``error``
    row (``BrokenProcessPool``, with the worker's exit code); the sweep goes on with a
    new pool. On an interruption (Ctrl-C, or SIGTERM from ``hybrid-oc sweep``) runs not
    started are dropped and the workers are terminated: the rows written so far are the
    sweep's result and a resume runs the rest.
    """
    pending = list(todo)[::-1]  # pop() takes them in spec order
    pool: OwnPool | None = None
    try:
        while pending:
            pool = OwnPool(workers)
            live: dict[cf.Future, RunSpec] = {}
            broken: list[RunSpec] = []
            dead = False  # the pool broke before a submission: no more runs go to it
            while pending or live:
                while pending and len(live) < workers and not broken and not dead:
                    run = pending.pop()
                    try:
                        live[pool.submit(run_one, run, extras=extras, arc_dir=arc_dir)] = run
                    except cf.process.BrokenProcessPool:  # it never ran: back in the queue
                        pending.append(run)
                        dead = True
                if not live:
                    break
                done, _ = cf.wait(live, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    run = live.pop(fut)
                    try:
                        record(fut.result())
                    except cf.process.BrokenProcessPool:
                        broken.append(run)
                    except Exception as exc:  # an unpicklable result, ...
                        record(_failed_row(run, exc))
            pool.close()
            pool = None
            for run in broken:  # each suspect alone: only the one that kills its worker fails
                _run_isolated(run, extras, arc_dir, record)
    except BaseException:
        if pool is not None:
            pool.stop()
        raise


def _run_isolated(run: RunSpec, extras: Sequence[str], arc_dir: str | None,
                  record: Callable[[dict[str, Any]], None]) -> None:  # fmt: skip
    pool = OwnPool(1)
    try:
        fut = pool.submit(run_one, run, extras=extras, arc_dir=arc_dir)
        try:
            row = fut.result()
        except cf.process.BrokenProcessPool as exc:
            row = _failed_row(
                run, exc, "the worker process running this run died (a crash, os._exit, or the "
                "out-of-memory killer); it died again when the run was repeated alone",
            )
        except Exception as exc:
            row = _failed_row(run, exc)
        record(row)
        pool.close()
    except BaseException:
        pool.stop()
        raise


# --------------------------------------------------------------------------- dask, CLI
class dask_executor:
    """Context manager: a :class:`concurrent.futures.Executor` on a Dask cluster.

    >>> # with dask_executor("tcp://scheduler:8786") as ex: run_sweep(spec, "out", executor=ex)

    Dask is an optional extra: ``pip install hybrid-oc[dask]``. An unreachable scheduler
    raises :class:`ConfigError` after ``timeout`` seconds.
    """

    def __init__(self, address: Any, *, timeout: float = 10.0) -> None:
        if not isinstance(address, str) or not address.strip():
            raise ConfigError(f"`scheduler` must be an address such as 'tcp://host:8786' (got {address!r}).")
        try:
            from dask.distributed import Client
        except ImportError as exc:
            raise ConfigError(
                "a Dask scheduler was given but dask.distributed is not installed; "
                "install the extra: pip install hybrid-oc[dask]"
            ) from exc
        try:
            self.client = Client(address, timeout=timeout)
        except Exception as exc:  # OSError, TimeoutError, ValueError for a malformed address, ...
            raise ConfigError(
                f"`scheduler` {address!r}: cannot connect to the Dask scheduler within {timeout:g} s "
                f"({type(exc).__name__}: {exc})."
            ) from None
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
    scheduler_timeout: float = 10.0,
    save_arcs: bool = False,
    quiet: bool = False,
    workers: int | None = None,
    trust_extras: bool = False,
) -> int:
    """CLI entry (``hybrid-oc sweep SPEC --out DIR``): returns the exit code.

    ``executor`` wins over ``scheduler`` (a Dask address), which wins over a local
    process pool of ``workers`` processes (default: all cores).

    0 when every run succeeded; 2 for a bad spec, ``workers``, ``--out``, extras without
    ``trust_extras``, an unreachable scheduler or a missing Dask extra (nothing runs);
    3 when some runs failed or terminated early (their rows say why); 5 when another
    sweep holds the lock on the output; 130 (Ctrl-C) or 143 (SIGTERM) when interrupted:
    the rows of finished runs are kept and the same command resumes.
    """
    try:
        with terminate_as_interrupt():
            workers = _workers(workers)
            spec = load_spec(spec_path, trust_extras=trust_extras)
            validate_spec(spec)
            if scheduler is not None and executor is None:
                with dask_executor(scheduler, timeout=scheduler_timeout) as ex:
                    _csv_path(Path(out_dir), spec)  # after connecting: a refused run writes nothing
                    res = run_sweep(
                        spec, out_dir, executor=ex, save_arcs=save_arcs, progress=not quiet, validate=False
                    )
            else:
                _csv_path(Path(out_dir), spec)
                res = run_sweep(
                    spec, out_dir, executor=executor, max_workers=workers, save_arcs=save_arcs,
                    progress=not quiet, validate=False,
                )  # fmt: skip
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: the rows written are kept
        print(
            "hybrid-oc sweep: interrupted; the finished runs' rows are in the table, and the same "
            "command resumes the rest (runs in flight are run again).",
            file=sys.stderr,
        )
        return interrupt_exit_code(exc)
    except OutputBusyError as exc:
        print(f"hybrid-oc sweep: error: {exc}", file=sys.stderr)
        return 5
    except ConfigError as exc:
        print(f"hybrid-oc sweep: error: {exc}", file=sys.stderr)
        return 2
    bad = [r for r in res.rows if r["status"] != "ok"]
    if not quiet:
        print(
            f"{len(res.rows)} runs in {res.path} ({res.ran} run now, {res.skipped} already done, "
            f"{res.failed} failed, {len(bad) - res.failed} terminated early"
            + (f", {res.damaged} damaged rows re-run" if res.damaged else "")
            + f") in {res.wall_time:.1f} s",
            file=sys.stderr,
        )
        for r in bad[:5]:
            why = r["error_message"] or r.get("message", "")
            print(f"  {r['run_id']} {r['status']}: {r['error_type']} {why}", file=sys.stderr)
    return 3 if bad else 0
