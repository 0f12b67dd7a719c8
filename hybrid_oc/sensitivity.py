"""Sensitivity of a scenario's results to its initial state (and, sampled, to ``Ts`` and the tie reading).

``hybrid-oc sensitivity NAME_OR_FILE [--perturb 1e-6] [--samples 20] [--engine E]
[--seed 0] --out DIR`` (also ``python -m hybrid_oc.sensitivity ...``) runs

* the **nominal** arc (the scenario's ``x0``) and its conditioning verdict
  (:func:`hybrid_oc.conditioning.assess`);
* ``samples`` **perturbed** arcs from ``x0 + perturb U[-1, 1]^n`` (seeded): the
  distribution of each metric (``rmse``, ``effort``, ``events``, ``peak_u``,
  ``rmse_exact``, ``effort_exact``): nominal, min, max, 5/50/95 % quantiles, std;
* for the **sampled** engine, the nominal ``x0`` at each sample time of
  :data:`SAMPLED_TS` (1, 0.5 and 0.25 ms: forward Euler of the weight filters is stable
  for ``Ts < 4 ms`` and each divides a horizon that is a whole number of ms), and with
  threshold ties read as violated instead of holding (``tie_reading="violate"``,
  :class:`~hybrid_oc.engines.sampled.SampledOptions`); further option variants can be
  given (``variants={"remark4": ["max", "mirror"]}``);
* the **predictability horizon**: for each perturbation size ``p`` of
  ``horizons_perturb`` (1e-12 ... 1e-3), ``horizon_samples`` perturbed arcs, and the
  earliest time at which the event sequence departs from the nominal one (below); its
  median over the samples, and the exponential rate ``lambda`` of a least-squares fit
  ``H(p) = a - log(p) / lambda`` over the sizes whose median departs before the end of
  the run (``H = (log C - log p) / lambda`` with ``C = exp(a lambda)``, the size of
  deviation at which the sequence departs), with its coefficient of determination.

Departure from the nominal event sequence: per node, the ``k``-th event times of the
two arcs are compared in order; the node departs at the first ``k`` whose times differ
by more than ``departure_tol`` (default 1 % of the nominal mean inter-event time per
node, ``T n / events``), or at the first event one arc has and the other has not; the
arc departs at the earliest node departure. An arc that never departs is *censored* at
its end time. From initial states on the ``delta`` lattice (the paper's) the nominal
arc meets exact threshold ties (docs/readings.md, section Ties and simultaneous
events); any perturbation breaks them, so the horizon there is the time of the first
consequential tie whatever ``p``: the predictability figure shows it.

Metrics are the paper's on the 1 ms grid (:meth:`HybridArc.metrics`, ``metrics_Ts``)
for every engine and every ``Ts``; ``metrics="fast"`` computes only the grid RMSE (from
``xs`` and ``c``, no dense state), the exact integrals (``rmse_exact``,
``effort_exact``) and the event counts (``effort`` and ``peak_u`` are then ``null``).

Every member that fails (an exception, or a run that ends before the horizon) is
recorded with its termination cause or error; ``DIR/sensitivity.json`` is always
written. Figures: ``DIR/sensitivity_metrics.png`` (strip plots per metric and family,
nominal marked) and ``DIR/predictability.png`` (horizon against ``p``, log scale).

Termination: ``sensitivity.json`` holds ``termination`` = ``{"cause": "complete" |
"interrupted", "signal": null | "SIGINT" | "SIGTERM", "partial", "nominal_done",
"members_done", "members_total", "by_family": {family: {"done", "total"}}}``. Ctrl-C
(SIGINT) or SIGTERM stops the ensemble at once (the process pool too): the members that
finished are kept, and the file has its usual structure over them (``members``,
``distributions``, ``predictability`` computed from the finished members only,
``termination.partial`` true, a note saying so), without figures; the exit code is
130 / 143. :func:`run_sensitivity` raises :class:`SensitivityInterrupted` (a
:class:`KeyboardInterrupt`) whose ``result`` is that partial result. Progress lines never
stop a run: a closed stderr (``2>&1 | head``) only ends them.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import json
import math
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from hybrid_oc.errors import ConfigError, HybridOCError, real_number
from hybrid_oc.pools import OwnPool, Terminated, interrupt_exit_code, interrupt_in, max_local_workers

__all__ = [
    "DEFAULT_HORIZONS_PERTURB",
    "METRICS",
    "SAMPLED_TS",
    "SensitivityInterrupted",
    "SensitivityResult",
    "add_parser",
    "departure_time",
    "main_sensitivity",
    "run_sensitivity",
]

SCHEMA = "hybrid-oc-sensitivity/1"
#: Metrics whose distributions are reported.
METRICS = ("rmse", "effort", "events", "peak_u", "rmse_exact", "effort_exact")
#: Sample times of the sampled engine's ``Ts`` family [s].
SAMPLED_TS = (1e-3, 5e-4, 2.5e-4)
#: Perturbation sizes of the predictability horizon.
DEFAULT_HORIZONS_PERTURB = (1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-3)
_QUANTILES = (0.05, 0.5, 0.95)
#: Smallest coefficient of determination of the fit ``H = a + b log p`` (over at least
#: three sizes) for which the rate ``lambda`` is called exponential.
EXPONENTIAL_R2 = 0.8


# --------------------------------------------------------------------------- interruptions
class SensitivityInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM: then also a :class:`~hybrid_oc.pools.Terminated`) during
    :func:`run_sensitivity`; ``result`` is the :class:`SensitivityResult` of the members
    that finished (``result.termination`` says how many of how many)."""

    signum = int(signal.SIGINT)

    def __init__(self, result: SensitivityResult) -> None:
        t = result.termination
        super().__init__(
            f"interrupted by {t.get('signal')} after {t.get('members_done')} of {t.get('members_total')} members"
        )
        self.result = result

    @staticmethod
    def of(result: SensitivityResult, cause: BaseException) -> SensitivityInterrupted:
        """The exception for ``result``, a :class:`Terminated` too when ``cause`` is one."""
        return (_SensitivityTerminated if isinstance(cause, Terminated) else SensitivityInterrupted)(result)


class _SensitivityTerminated(SensitivityInterrupted, Terminated):
    signum = int(signal.SIGTERM)


def _signal_name(exc: BaseException) -> str:
    return "SIGTERM" if isinstance(exc, Terminated) else "SIGINT"


#: Set while an interrupted ensemble keeps what it has (harvests, stops its pool,
#: assembles and writes the partial result): :func:`_signals_once` ignores signals then.
_LAST_WORDS = [0]


@contextlib.contextmanager
def _last_words() -> Iterator[None]:
    _LAST_WORDS[0] += 1
    try:
        yield
    finally:
        _LAST_WORDS[0] -= 1


@contextlib.contextmanager
def _signals_once() -> Iterator[None]:
    """Within the block (main thread only), SIGINT raises :class:`KeyboardInterrupt` and
    SIGTERM :class:`~hybrid_oc.pools.Terminated`, except while the finished members are
    being kept (:func:`_last_words`): a repeated signal must not cost them. A SIGINT
    ignored at start-up (``nohup``, a background job of a script) stays ignored."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        if _LAST_WORDS[0]:
            return
        raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()

    saved: dict[int, Any] = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        if sig == signal.SIGINT and signal.getsignal(sig) is signal.SIG_IGN:
            continue
        saved[sig] = signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, old in saved.items():
            signal.signal(sig, old if old is not None else signal.SIG_DFL)


def _devnull(stream: Any) -> None:
    """Point ``stream``'s file descriptor at /dev/null (its reader is gone): later writes
    and the interpreter's final flush stay quiet (as ``hybrid-oc`` does for stdout)."""
    try:
        fd = stream.fileno()
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, fd)
        finally:
            os.close(null)
    except (OSError, ValueError, AttributeError):  # not a real file (a test's capture)
        pass


def _write(name: str, text: str) -> bool:
    """Write ``text`` to ``sys.<name>``; ``False`` (and the stream silenced) when it is
    closed: a closed pipe is not a reason to stop, nor an error of the run."""
    stream = getattr(sys, name)
    try:
        stream.write(text)
        stream.flush()
        return True
    except (OSError, ValueError):
        _devnull(stream)
        return False


# --------------------------------------------------------------------------- one member
def _resolve(scenario: Any):
    from hybrid_oc.scenarios import resolve

    return resolve(scenario)


def _fast_metrics(arc: Any, Ts: float) -> dict[str, Any]:
    """Grid RMSE from ``xs`` and ``c`` (no dense state), exact integrals, events."""
    from hybrid_oc.metrics import exact_from_integrals, grid

    tk = grid(arc.t_final, Ts)
    sq = np.zeros(arc.network.n)
    for lo in range(0, tk.size, 8192):
        t = tk[lo : lo + 8192]
        sq += np.sum((arc.xs(t) - arc.c(t)[:, None]) ** 2, axis=0)
    rmse = float(np.mean(np.sqrt(sq / max(tk.size, 1))))
    if arc.integrals:
        rmse_x, effort_x = exact_from_integrals(
            np.asarray(arc.integrals["sq_err"]), float(arc.integrals["effort"]), arc.t_final
        )
    else:
        rmse_x = effort_x = math.nan
    counts = arc.counts()
    return {
        "rmse": rmse,
        "effort": math.nan,
        "events": int(counts.sum()),
        "peak_u": math.nan,
        "rmse_exact": rmse_x,
        "effort_exact": effort_x,
        "events_per_node": [int(v) for v in counts],
    }


def _run_member(task: dict[str, Any]) -> dict[str, Any]:
    """Run one member (top level: picklable for a process pool). Never raises."""
    from hybrid_oc.simulate import simulate

    out: dict[str, Any] = {"termination": None, "message": None, "error": None, "metrics": None}
    t0 = time.perf_counter()
    try:
        arc = simulate(task["scenario"], engine=task["engine"], **task["overrides"])
        out["termination"] = arc.termination.value
        out["message"] = arc.message
        out["t_final"] = float(arc.t_final)
        out["event_time"] = np.asarray(arc.events.time, float)
        out["event_node"] = np.asarray(arc.events.node, np.int64)
        mode = task.get("metrics")
        if mode == "full":
            out["metrics"] = arc.metrics(task["metrics_Ts"]).to_dict()
        elif mode == "fast":
            out["metrics"] = _fast_metrics(arc, task["metrics_Ts"])
        if task.get("conditioning"):
            from hybrid_oc.conditioning import assess

            out["conditioning"] = assess(arc).to_dict()
    except Exception as exc:  # recorded, not raised: every run ends with sensitivity.json
        intr = interrupt_in(exc)
        if intr is not None:  # a signal that reached Python inside compiled code
            raise intr from None
        out["error"] = f"{type(exc).__name__}: {exc}"
        if not isinstance(exc, HybridOCError):
            out["traceback"] = traceback.format_exc(limit=6)
    out["wall_time"] = time.perf_counter() - t0
    return out


# --------------------------------------------------------------------------- departure
def departure_time(
    times_a: np.ndarray,
    nodes_a: np.ndarray,
    times_b: np.ndarray,
    nodes_b: np.ndarray,
    n: int,
    tol: float,
    t_end: float,
) -> tuple[float, bool]:
    """Earliest time at which two event sequences depart (module docstring).

    Parameters
    ----------
    times_a, nodes_a, times_b, nodes_b : ndarray
        Event times and nodes of the two arcs.
    n : int
        Number of nodes.
    tol : float
        Largest difference of two ``k``-th event times that still counts as the same event.
    t_end : float
        Common end of the two arcs: events at or after it are ignored.

    Returns
    -------
    (time, censored) : (float, bool)
        ``(t_end, True)`` when the sequences never depart before ``t_end``.

    Examples
    --------
    >>> import numpy as np
    >>> t, i = np.array([1.0, 2.0, 3.0]), np.array([0, 1, 0])
    >>> departure_time(t, i, t + [0, 0, 0.5], i, 2, 1e-6, 10.0)
    (3.0, False)
    >>> departure_time(t, i, t, i, 2, 1e-6, 10.0)
    (10.0, True)
    """
    best = math.inf
    for i in range(n):
        a = times_a[(nodes_a == i) & (times_a < t_end)]
        b = times_b[(nodes_b == i) & (times_b < t_end)]
        c = min(a.size, b.size)
        bad = np.flatnonzero(np.abs(a[:c] - b[:c]) > tol)
        if bad.size:
            k = int(bad[0])
            best = min(best, float(min(a[k], b[k])))
        elif a.size != b.size:
            best = min(best, float((a if a.size > c else b)[c]))
    if math.isinf(best):
        return float(t_end), True
    return best, False


# --------------------------------------------------------------------------- statistics
def _stats(values: Sequence[float], nominal: float | None) -> dict[str, Any]:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], float)
    out: dict[str, Any] = {"nominal": _num(nominal), "n": int(v.size)}
    if v.size == 0:
        out.update({k: None for k in ("min", "max", "mean", "std", "q05", "q50", "q95", "spread")})
        return out
    q = np.quantile(v, _QUANTILES)
    out.update({
        "min": float(v.min()),
        "max": float(v.max()),
        "mean": float(v.mean()),
        "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
        "q05": float(q[0]),
        "q50": float(q[1]),
        "q95": float(q[2]),
        "spread": float(v.max() - v.min()),
    })  # fmt: skip
    return out


def _num(v: Any) -> Any:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _fit_rate(sizes: np.ndarray, horizons: np.ndarray) -> dict[str, Any]:
    """Least squares ``H = a + b log p``; ``lambda = -1 / b``."""
    out: dict[str, Any] = {"lambda": None, "intercept": None, "slope": None, "r2": None,
                           "log_C": None, "n_points": int(sizes.size), "sizes": sizes.tolist()}  # fmt: skip
    if sizes.size < 2 or np.ptp(np.log(sizes)) == 0:
        out["note"] = "fewer than two perturbation sizes depart before the end: no rate"
        return out
    X = np.log(sizes)
    b, a = np.polyfit(X, horizons, 1)
    pred = a + b * X
    ss_res = float(np.sum((horizons - pred) ** 2))
    ss_tot = float(np.sum((horizons - horizons.mean()) ** 2))
    out.update(
        {"intercept": float(a), "slope": float(b), "r2": (1.0 - ss_res / ss_tot) if ss_tot > 0 else None}
    )
    r2 = out["r2"]
    if b < 0:
        lam = -1.0 / b
        out["lambda"] = float(lam)
        out["log_C"] = float(a * lam)
    else:
        out["note"] = "the horizon does not shrink with the perturbation: no exponential rate"
    out["exponential"] = bool(b < 0 and sizes.size >= 3 and r2 is not None and r2 >= EXPONENTIAL_R2)
    if b < 0 and sizes.size < 3:
        out["note"] = f"only {sizes.size} sizes depart before the end: too few to call a rate exponential"
    elif b < 0 and not out["exponential"]:
        out["note"] = (
            f"no exponential regime (r2 = {r2 if r2 is None else round(r2, 3)} over {sizes.size} sizes): "
            "the horizon is set by discrete events (ties), not by a growth rate"
        )
    return out


# --------------------------------------------------------------------------- result
@dataclass(eq=False)
class SensitivityResult:
    """Result of :func:`run_sensitivity` (JSON through :meth:`to_dict` / :meth:`save`).

    Attributes
    ----------
    scenario : str
        Scenario name.
    engine : str
        Engine used.
    settings : dict
        ``perturb``, ``samples``, ``seed``, ``horizons_perturb``, ``horizon_samples``,
        ``departure_tol``, ``metrics_Ts``, ``metrics``, ``variants``, ``horizon``.
    nominal : dict
        The nominal member (metrics, termination, conditioning verdict).
    members : list of dict
        Every other member: ``family`` (``"x0"``, ``"Ts"``, ``"variant:<key>"``,
        ``"horizon"``), ``label``, ``perturb``, ``overrides``, ``metrics``,
        ``termination``, ``error``, ``departure`` (time, censored) and ``wall_time``.
    distributions : dict
        ``{family: {metric: stats}}`` with stats ``nominal``, ``n``, ``min``, ``max``,
        ``mean``, ``std``, ``q05``, ``q50``, ``q95``, ``spread``.
    predictability : dict
        ``sizes``, per size the sample horizons, their median and censoring, and ``fit``
        (``lambda``, ``intercept``, ``slope``, ``r2``, ``log_C``).
    notes : list of str
        What was skipped and why.
    wall_time : float
        Seconds.
    termination : dict
        ``cause`` (``"complete"`` or ``"interrupted"``), ``signal``, ``partial``,
        ``nominal_done``, ``members_done``, ``members_total`` and ``by_family``
        (module docstring); empty in files written before it existed.
    """

    scenario: str
    engine: str
    settings: dict
    nominal: dict
    members: list = field(default_factory=list)
    distributions: dict = field(default_factory=dict)
    predictability: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    wall_time: float = 0.0
    termination: dict = field(default_factory=dict)

    @property
    def failed(self) -> list[dict]:
        """Members (and the nominal run) that raised or ended before the horizon (a
        nominal run cut short by an interruption is not one: ``termination`` says so)."""
        every = [self.nominal, *self.members]
        return [
            m
            for m in every
            if m.get("finished", True) and (m.get("error") or m.get("termination") not in ("t_reached_end",))
        ]

    @property
    def interrupted(self) -> bool:
        """Whether an interruption (Ctrl-C, SIGTERM) ended the run (``termination``)."""
        return self.termination.get("cause") == "interrupted"

    def spread(self, metric: str, family: str = "x0") -> float | None:
        """``max - min`` of ``metric`` over ``family`` (``None`` without data)."""
        return self.distributions.get(family, {}).get(metric, {}).get("spread")

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "scenario": self.scenario,
            "engine": self.engine,
            "settings": self.settings,
            "nominal": self.nominal,
            "distributions": self.distributions,
            "predictability": self.predictability,
            "members": self.members,
            "notes": self.notes,
            "wall_time": self.wall_time,
            "termination": self.termination,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SensitivityResult:
        if d.get("schema") != SCHEMA:
            raise ConfigError(f"`schema` must be {SCHEMA!r} (got {d.get('schema')!r}).")
        return cls(
            scenario=d["scenario"],
            engine=d["engine"],
            settings=dict(d["settings"]),
            nominal=dict(d["nominal"]),
            members=list(d.get("members", [])),
            distributions=dict(d.get("distributions", {})),
            predictability=dict(d.get("predictability", {})),
            notes=list(d.get("notes", [])),
            wall_time=float(d.get("wall_time", 0.0)),
            termination=dict(d.get("termination") or {}),
        )

    def save(self, out: str | Path, *, figures: bool = True) -> Path:
        """Write ``out/sensitivity.json`` (and the two figures); returns the JSON path.

        The JSON is written first, and atomically (a kill leaves the old file or the new).
        """
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        path = out / "sensitivity.json"
        self._write_json(path)
        if figures:
            try:
                plot_metrics(self, out / "sensitivity_metrics.png")
                plot_predictability(self, out / "predictability.png")
            except Exception as exc:  # a figure must not cost the JSON
                intr = interrupt_in(exc)
                if intr is not None:  # an interruption, not a failed figure
                    raise intr from None
                self.notes.append(f"figures failed: {type(exc).__name__}: {exc}")
                self._write_json(path)
        return path

    def _write_json(self, path: Path) -> None:
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(_jsonable(self.to_dict()), indent=1, allow_nan=False))
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str | Path) -> SensitivityResult:
        """Read a ``sensitivity.json``."""
        try:
            return cls.from_dict(json.loads(Path(path).read_text()))
        except (OSError, json.JSONDecodeError) as exc:
            raise ConfigError(f"`path` {str(path)!r} is not a readable sensitivity.json: {exc}") from None

    def summary(self) -> str:
        """A short table: metric distributions and the predictability rate."""
        lines = [f"sensitivity   {self.scenario}   engine = {self.engine}   "
                 f"perturb = {self.settings.get('perturb'):g}, samples = {self.settings.get('samples')}"]  # fmt: skip
        term = self.termination
        if self.interrupted:
            lines.append(
                f"INTERRUPTED ({term.get('signal')}): {term.get('members_done')} of {term.get('members_total')} "
                f"members finished{'' if term.get('nominal_done', True) else ', the nominal run did not'}"
                + (
                    "; partial: everything below is over the finished members only"
                    if term.get("partial")
                    else ""
                )
            )
        cond = self.nominal.get("conditioning")
        if cond:
            lines.append(f"nominal conditioning: {cond.get('verdict')}")
        for fam, dist in self.distributions.items():
            lines.append(f"[{fam}] {'metric':<13}{'nominal':>10}{'min':>10}{'q50':>10}{'max':>10}{'std':>10}")
            for m in METRICS:
                s = dist.get(m)
                if not s:
                    continue
                lines.append(
                    f"{'':>{len(fam) + 3}}{m:<13}"
                    + "".join(_cell(s.get(k)) for k in ("nominal", "min", "q50", "max", "std"))
                )
        fit = self.predictability.get("fit", {})
        if self.predictability.get("sizes"):
            meds = ", ".join(
                f"{p:g}: {h:.3g}{'+' if c else ''}"
                for p, h, c in zip(self.predictability["sizes"], self.predictability["median"],
                                   self.predictability["censored"], strict=True)
            )  # fmt: skip
            lines.append(f"predictability horizon [s] (+ = never departs): {meds}")
            lam = fit.get("lambda")
            if fit.get("exponential"):
                lines.append(f"exponential rate: lambda = {lam:.3g} /s (r2 = {fit['r2']:.3f})")
            else:
                lines.append(f"exponential rate: none ({fit.get('note', 'n/a')})")
        if self.failed:
            lines.append(f"failed or ended early: {len(self.failed)} run(s)")
        for note in self.notes:
            lines.append(f"note: {note}")
        return "\n".join(lines)


def _cell(v: Any) -> str:
    return f"{'-':>10}" if v is None else f"{v:>10.4g}"


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return obj


# --------------------------------------------------------------------------- driver
def _check_int(name: str, value: Any, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < lo:
        raise ConfigError(f"`{name}` must be an integer >= {lo} (got {value!r}).")
    return int(value)


def _engine_fields(engine: str) -> set[str]:
    from hybrid_oc.engines import get_engine

    return {f.name for f in fields(get_engine(engine)[1])}


def run_sensitivity(
    scenario: Any,
    *,
    perturb: float = 1e-6,
    samples: int = 20,
    engine: str | None = None,
    seed: int = 0,
    horizons_perturb: Sequence[float] | None = DEFAULT_HORIZONS_PERTURB,
    horizon_samples: int = 3,
    departure_tol: float | None = None,
    variants: Mapping[str, Sequence[Any]] | None = None,
    metrics: str = "full",
    metrics_Ts: float = 1e-3,
    workers: int | None = None,
    progress: bool = False,
    **overrides: Any,
) -> SensitivityResult:
    """Metric distributions over perturbed ``x0`` and the predictability horizon.

    Parameters
    ----------
    scenario : Scenario or str or path
        A scenario, a name (``"ex1-petc-0.3-18"``) or a TOML file.
    perturb : float
        Size of the ``x0`` perturbations of the metric distributions (``> 0``):
        ``x0 + perturb U[-1, 1]^n``.
    samples : int
        Perturbed members (``>= 1``).
    engine : {"continuous", "sampled", "exact"}, optional
        Engine (default: the scenario's).
    seed : int
        Seed of the perturbations (``numpy.random.default_rng([seed, family])``).
    horizons_perturb : sequence of float, optional
        Perturbation sizes of the predictability horizon (``None`` or empty: skipped).
    horizon_samples : int
        Perturbed arcs per size (the horizon is their median).
    departure_tol : float, optional
        Event-time tolerance of :func:`departure_time` [s]; default 1 % of the nominal
        mean inter-event time per node.
    variants : mapping, optional
        Extra option values to run at the nominal ``x0``, one family per key (e.g.
        ``{"remark4": ["max", "mirror"]}``). The sampled engine adds
        ``{"Ts": SAMPLED_TS}`` (those dividing the horizon) unless ``"Ts"`` is given, and
        ``{"tie_reading": ["violate"]}`` (threshold ties read as violated) unless given.
    metrics : {"full", "fast"}
        Every metric, or only those that need no dense state (module docstring).
    metrics_Ts : float
        Grid of the paper's metrics [s].
    workers : int, optional
        Process-pool size; ``None`` or 1: serial.
    progress : bool
        One line per finished member on stderr.
    **overrides
        Scenario overrides (``horizon``, ``delta``, engine options ...), as for
        :func:`hybrid_oc.simulate`.

    Returns
    -------
    SensitivityResult

    Raises
    ------
    ConfigError
        For a bad argument (the message names it) or an unknown scenario.
    """
    t_start = time.perf_counter()
    perturb = real_number("perturb", perturb, positive=True)
    samples = _check_int("samples", samples, 1)
    horizon_samples = _check_int("horizon_samples", horizon_samples, 1)
    seed = _check_int("seed", seed, 0)
    metrics_Ts = real_number("metrics_Ts", metrics_Ts, positive=True)
    if workers is not None:
        workers = _check_int("workers", workers, 1)
        if workers > max_local_workers():
            raise ConfigError(f"`workers` must be an integer <= {max_local_workers()} (got {workers!r}).")
    if metrics not in ("full", "fast"):
        raise ConfigError(f"`metrics` must be 'full' or 'fast' (got {metrics!r}).")
    sizes = [real_number("horizons_perturb", p, positive=True) for p in (horizons_perturb or ())]
    if departure_tol is not None:
        departure_tol = real_number("departure_tol", departure_tol, positive=True)
    sc = _resolve(scenario)
    engine = engine or sc.engine
    from hybrid_oc.scenarios import ENGINES

    if engine not in ENGINES:
        raise ConfigError(f"`engine` must be one of {list(ENGINES)} (got {engine!r}).")
    base = dict(overrides)
    sc = sc.with_overrides(engine=engine, **base) if base else sc.with_overrides(engine=engine)
    mode = metrics
    notes: list[str] = []
    if mode == "fast":
        notes.append("metrics 'fast': grid effort and peak_u not computed")
    variants = {k: list(v) for k, v in (variants or {}).items()}
    if engine == "sampled" and "Ts" not in variants:
        ok = [Ts for Ts in SAMPLED_TS if math.isclose(round(sc.horizon / Ts) * Ts, sc.horizon, rel_tol=1e-9)]
        variants["Ts"] = ok
    if engine == "sampled" and "tie_reading" not in variants:
        # the nominal run reads ties as holding (SampledOptions.tie_reading)
        variants["tie_reading"] = ["violate"]
    eng_fields = _engine_fields(engine)
    x0 = np.asarray(sc.x0, float)
    n = x0.size

    def task(ov: dict[str, Any], *, with_metrics: bool, conditioning: bool = False) -> dict[str, Any]:
        ov = dict(ov)
        if not with_metrics and "store" in eng_fields:
            ov.setdefault("store", False)  # no dense output needed for event times
        return {
            "scenario": sc,
            "engine": engine,
            "overrides": ov,
            "metrics": mode if with_metrics else None,
            "metrics_Ts": metrics_Ts,
            "conditioning": conditioning,
        }

    specs: list[tuple[dict, dict]] = []
    rng = np.random.default_rng([seed, 0])
    for s in range(samples):
        xp = x0 + perturb * rng.uniform(-1.0, 1.0, n)
        meta = {"family": "x0", "label": f"x0 #{s}", "perturb": perturb, "overrides": {"x0": xp.tolist()}}
        specs.append((meta, task({"x0": xp}, with_metrics=True)))
    for key, values in variants.items():
        fam = "Ts" if key == "Ts" else f"variant:{key}"
        for v in values:
            meta = {"family": fam, "label": f"{key}={v}", "perturb": 0.0, "overrides": {key: v}}
            specs.append((meta, task({key: v}, with_metrics=True)))
    rng_h = np.random.default_rng([seed, 1])
    for p in sizes:
        for s in range(horizon_samples):
            xp = x0 + p * rng_h.uniform(-1.0, 1.0, n)
            meta = {
                "family": "horizon",
                "label": f"p={p:g} #{s}",
                "perturb": p,
                "overrides": {"x0": xp.tolist()},
            }
            specs.append((meta, task({"x0": xp}, with_metrics=False)))

    # nominal first, in this process; the members then fill `results` as they finish, so
    # that an interruption (Ctrl-C, SIGTERM) keeps every member that finished before it
    report = _Progress(progress)
    nom: dict[str, Any] | None = None
    results: list[dict | None] = [None] * len(specs)
    interrupt: KeyboardInterrupt | None = None
    try:
        nom = _run_member(task({}, with_metrics=True, conditioning=True))
        report(_record(nom, family="nominal", label="nominal", perturb=0.0, overrides={}))
        _execute([t for _, t in specs], workers, notes, report, [m for m, _ in specs], results)
    except KeyboardInterrupt as exc:
        interrupt = exc
    with _last_words() if interrupt is not None else contextlib.nullcontext():
        result = _assemble(
            sc, engine, specs, nom, results, notes, interrupt,
            n=n, sizes=sizes, departure_tol=departure_tol,
            settings={
                "perturb": perturb,
                "samples": samples,
                "seed": seed,
                "horizons_perturb": sizes,
                "horizon_samples": horizon_samples,
                "departure_tol": None,  # set by _assemble
                "metrics": mode,
                "metrics_Ts": metrics_Ts,
                "variants": variants,
                "horizon": sc.horizon,
                "overrides": {k: v for k, v in base.items() if k != "x0"},
                "x0": x0.tolist(),
            },
        )  # fmt: skip
        result.wall_time = time.perf_counter() - t_start
    if interrupt is not None:
        raise SensitivityInterrupted.of(result, interrupt) from interrupt
    return result


def _assemble(
    sc: Any,
    engine: str,
    specs: list[tuple[dict, dict]],
    nom: dict[str, Any] | None,
    results: list[dict | None],
    notes: list[str],
    interrupt: BaseException | None,
    *,
    n: int,
    sizes: list[float],
    departure_tol: float | None,
    settings: dict[str, Any],
) -> SensitivityResult:
    """The result over the members that finished (all of them unless ``interrupt``)."""
    by_family: dict[str, dict[str, int]] = {}
    for (meta, _), r in zip(specs, results, strict=True):
        count = by_family.setdefault(meta["family"], {"done": 0, "total": 0})
        count["total"] += 1
        count["done"] += r is not None
    done = [(meta, r) for (meta, _), r in zip(specs, results, strict=True) if r is not None]
    termination: dict[str, Any] = {
        "cause": "complete" if interrupt is None else "interrupted",
        "signal": None if interrupt is None else _signal_name(interrupt),
        "partial": nom is None or len(done) < len(specs),
        "nominal_done": nom is not None,
        "members_done": len(done),
        "members_total": len(specs),
        "by_family": by_family,
    }
    if interrupt is not None:
        termination["message"] = (
            f"Interrupted by {termination['signal']} after {len(done)} of {len(specs)} members"
            + ("" if nom is not None else " (the nominal run did not finish)")
            + (": members, distributions and predictability are over the finished members only."
               if termination["partial"] else ": every member had finished.")
        )  # fmt: skip
        notes.append(termination["message"])
    if nom is None:
        nominal = _record({}, family="nominal", label="nominal", perturb=0.0, overrides={})
        nominal.update({"finished": False, "message": "not finished: the run was interrupted"})
        nom = {}
    else:
        nominal = _record(nom, family="nominal", label="nominal", perturb=0.0, overrides={})
    members = [_record(r, **meta) for meta, r in done]

    # departures from the nominal event sequence
    if nom.get("event_time") is not None:
        ev_count = max(len(nom["event_time"]), 1)
        tol = departure_tol if departure_tol is not None else 0.01 * nom["t_final"] * n / ev_count
        for (_, r), rec in zip(done, members, strict=True):
            if r.get("event_time") is None:
                continue
            t_end = min(nom["t_final"], r["t_final"])
            dep, cens = departure_time(
                nom["event_time"], nom["event_node"], r["event_time"], r["event_node"], n, tol, t_end
            )
            rec["departure"] = {"time": dep, "censored": cens}
    else:
        tol = departure_tol
        notes.append(
            f"nominal run {'failed' if nominal.get('finished', True) else 'did not finish'}: "
            "no departures / predictability horizon"
        )

    distributions: dict[str, Any] = {}
    nom_metrics = nominal.get("metrics") or {}
    for fam in dict.fromkeys(meta["family"] for meta, _ in specs if meta["family"] != "horizon"):
        group = [m for m in members if m["family"] == fam]
        distributions[fam] = {
            k: _stats([(m.get("metrics") or {}).get(k) for m in group], nom_metrics.get(k)) for k in METRICS
        }
        deps = [
            m["departure"]["time"] for m in group if m.get("departure") and not m["departure"]["censored"]
        ]
        distributions[fam]["departure"] = {"departed": len(deps), "of": len(group),
                                           "earliest": min(deps) if deps else None}  # fmt: skip

    pred: dict[str, Any] = {"departure_tol": tol, "sizes": [], "horizons": [], "median": [], "censored": []}
    if sizes and nom.get("event_time") is not None:
        for p in sizes:
            group = [
                m for m in members if m["family"] == "horizon" and m["perturb"] == p and m.get("departure")
            ]
            hs = [m["departure"]["time"] for m in group]
            cs = [m["departure"]["censored"] for m in group]
            if not hs:
                continue
            med = float(np.median(hs))
            pred["sizes"].append(p)
            pred["horizons"].append(hs)
            pred["median"].append(med)
            pred["censored"].append(bool(np.median(cs) >= 0.5 and med >= min(nom["t_final"], sc.horizon)))
        use = [k for k, c in enumerate(pred["censored"]) if not c]
        pred["fit"] = _fit_rate(
            np.asarray([pred["sizes"][k] for k in use]), np.asarray([pred["median"][k] for k in use])
        )
        cond = nominal.get("conditioning") or {}
        if cond.get("first_ill_posed_time") is not None:
            pred["first_ill_posed_time"] = cond["first_ill_posed_time"]
    return SensitivityResult(
        scenario=sc.name,
        engine=engine,
        settings={**settings, "departure_tol": tol},
        nominal=nominal,
        members=members,
        distributions=distributions,
        predictability=pred,
        notes=notes,
        termination=termination,
    )


def _record(r: dict[str, Any], *, family: str, label: str, perturb: float, overrides: dict) -> dict[str, Any]:
    rec = {
        "family": family,
        "label": label,
        "perturb": perturb,
        "overrides": overrides,
        "termination": r.get("termination"),
        "message": r.get("message"),
        "t_final": r.get("t_final"),
        "events": None if r.get("event_time") is None else len(r["event_time"]),
        "metrics": r.get("metrics"),
        "error": r.get("error"),
        "wall_time": r.get("wall_time"),
    }
    if r.get("traceback"):
        rec["traceback"] = r["traceback"]
    if r.get("conditioning"):
        rec["conditioning"] = r["conditioning"]
    return rec


def _report(rec: dict[str, Any]) -> bool:
    """One progress line on stderr; ``False`` when stderr is closed (:func:`_write`)."""
    m = rec.get("metrics") or {}
    what = rec.get("error") or rec.get("termination") or "-"
    rmse = m.get("rmse")
    return _write(
        "stderr",
        f"  {rec['label']:<22} {what:<16} events {rec.get('events')}  "
        f"rmse {'-' if rmse is None else format(rmse, '.4f')}  ({rec.get('wall_time') or 0:.1f} s)\n",
    )


class _Progress:
    """Progress lines (:func:`_report`) until stderr closes: a closed progress stream
    (``2>&1 | head``) ends the lines, never the run."""

    def __init__(self, on: bool) -> None:
        self.on = bool(on)

    def __call__(self, rec: dict[str, Any]) -> None:
        if self.on:
            self.on = _report(rec) is not False


def _execute(
    tasks: list[dict],
    workers: int | None,
    notes: list[str],
    report: _Progress,
    metas: list[dict],
    results: list[dict | None],
) -> None:
    """Run the member tasks serially or in a process pool into ``results`` (in place, as
    each finishes: an interruption keeps the finished ones); failures become records.

    On an interruption (:class:`KeyboardInterrupt`, re-raised) the pool is stopped at
    once (:meth:`OwnPool.stop`) after the members that finished but were not yet
    collected have been kept.
    """
    if not tasks:
        return
    if workers is not None and workers > 1:
        try:
            pool = OwnPool(min(workers, len(tasks)))
            futures: dict[cf.Future, int] = {}
            try:
                for k, t in enumerate(tasks):
                    futures[pool.submit(_run_member, t)] = k
                for fut in cf.as_completed(futures):
                    k = futures[fut]
                    try:
                        results[k] = fut.result()
                    except Exception as exc:  # a broken pool, an unpicklable scenario ...
                        results[k] = {"error": f"{type(exc).__name__}: {exc}", "termination": None}
                    report(_record(results[k], **_meta_kw(metas[k])))
            except BaseException:
                with _last_words():  # keep what finished, then stop the workers now
                    for fut, k in futures.items():
                        if (
                            results[k] is None
                            and fut.done()
                            and not fut.cancelled()
                            and fut.exception() is None
                        ):
                            results[k] = fut.result()
                    pool.stop()
                raise
            pool.close()
        except Exception as exc:
            notes.append(f"process pool failed ({type(exc).__name__}: {exc}); remaining members run serially")
    for k, t in enumerate(tasks):
        if results[k] is None or (
            str(results[k].get("error", "")).startswith(("BrokenProcessPool", "PicklingError"))
        ):
            results[k] = _run_member(t)
            report(_record(results[k], **_meta_kw(metas[k])))


def _meta_kw(meta: dict) -> dict:
    return {k: meta[k] for k in ("family", "label", "perturb", "overrides")}


# --------------------------------------------------------------------------- figures
def _figure(w: float, h: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def plot_metrics(result: SensitivityResult, path: str | Path) -> Path:
    """Strip plot of each metric per family, nominal value as a horizontal line."""
    fams = [f for f in result.distributions]
    fig = _figure(12, 6.5)
    axes = fig.subplots(2, 3).ravel()
    rng = np.random.default_rng(0)
    nom = result.nominal.get("metrics") or {}
    for ax, metric in zip(axes, METRICS, strict=True):
        drawn = 0
        for k, fam in enumerate(fams):
            vals = [(m.get("metrics") or {}).get(metric) for m in result.members if m["family"] == fam]
            vals = np.asarray([v for v in vals if v is not None and math.isfinite(v)], float)
            if vals.size:
                ax.plot(k + rng.uniform(-0.15, 0.15, vals.size), vals, "o", ms=4, alpha=0.7, color=f"C{k}")
                drawn += vals.size
        if not drawn:
            ax.text(0.5, 0.5, "not computed", ha="center", va="center", transform=ax.transAxes, color="0.4")
        v0 = nom.get(metric)
        if v0 is not None and math.isfinite(v0):
            ax.axhline(v0, color="k", lw=1.2, ls="--", label="nominal")
        ax.set_xticks(range(len(fams)), fams)
        ax.set_xlim(-0.6, max(len(fams), 1) - 0.4)
        ax.set_title(metric)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(
        f"{result.scenario} ({result.engine}): metrics over x0 + {result.settings.get('perturb'):g} U[-1,1]^n"
    )
    fig.savefig(path, dpi=110)
    return Path(path)


def plot_predictability(result: SensitivityResult, path: str | Path) -> Path:
    """Predictability horizon against the perturbation size (log x), with the fit."""
    pred = result.predictability
    fig = _figure(7, 4.5)
    ax = fig.subplots()
    sizes = pred.get("sizes", [])
    for p, hs in zip(sizes, pred.get("horizons", []), strict=True):
        ax.plot([p] * len(hs), hs, "o", color="C0", alpha=0.5, ms=4)
    if sizes:
        ax.plot(sizes, pred["median"], "-s", color="C1", label="median horizon")
        fit = pred.get("fit") or {}
        if fit.get("slope") is not None:
            xs = np.logspace(np.log10(min(sizes)), np.log10(max(sizes)), 50)
            lam = fit.get("lambda")
            lab = f"fit: lambda = {lam:.3g} /s, r2 = {fit.get('r2') or 0:.2f}" if lam else "fit"
            ax.plot(xs, fit["intercept"] + fit["slope"] * np.log(xs), "k--", lw=1, label=lab)
        if pred.get("first_ill_posed_time") is not None:
            ax.axhline(
                pred["first_ill_posed_time"],
                color="C3",
                lw=1,
                ls=":",
                label="first ill-posed event (nominal)",
            )
        ax.axhline(result.settings.get("horizon", 0), color="0.5", lw=0.8, label="end of run")
        ax.legend(fontsize=8)
    ax.set_xscale("log")
    ax.set_xlabel("perturbation size p of x0")
    ax.set_ylabel("time of first departure from the nominal events [s]")
    ax.set_title(f"{result.scenario} ({result.engine}): predictability horizon")
    ax.grid(alpha=0.3, which="both")
    fig.savefig(path, dpi=110)
    return Path(path)


# --------------------------------------------------------------------------- CLI
#: Exit codes of ``hybrid-oc sensitivity`` (:func:`main_sensitivity`), for ``--help``.
EPILOG = """\
exit codes:
  0    complete: the nominal run and every member reached the horizon (a figure that
       could not be drawn is named in the notes of sensitivity.json)
  1    internal error (a bug): sensitivity.json holds the error and its traceback (when
       it can be written)
  2    bad input: usage, an option, an unknown scenario or unreadable file, an unusable
       --out (nothing is run, the previous outputs are left as they were)
  3    complete, but some run failed or ended before the horizon (its member in
       sensitivity.json says why)
  130  interrupted by Ctrl-C (SIGINT); 143: by SIGTERM. The ensemble (and its process
       pool) stops at once; sensitivity.json keeps every member that finished, with
       the distributions and the predictability horizon over them, and
       "termination": {"cause": "interrupted", "signal", "partial", "members_done",
       "members_total", ...}; no figures (the previous run's are removed)

a closed stderr or stdout (e.g. `2>&1 | head`) ends the progress lines, not the run:
the exit code is still one of the above.
"""


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``sensitivity`` on an ``argparse`` subparsers object; returns the parser."""
    p = subparsers.add_parser(
        "sensitivity",
        help="metric distributions over perturbed x0 and the predictability horizon",
        description="Metric distributions over perturbed x0 (and Ts for the sampled engine) and "
        "the predictability horizon; writes DIR/sensitivity.json and figures.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario", help="scenario name (see `hybrid-oc list`) or TOML file")
    p.add_argument("--perturb", type=float, default=1e-6, help="size of the x0 perturbations (default 1e-6)")
    p.add_argument("--samples", type=int, default=20, help="perturbed members (default 20)")
    p.add_argument(
        "--engine", choices=["continuous", "sampled", "exact"], help="engine (default: the scenario's)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the perturbations (default 0)")
    p.add_argument("--horizon", type=float, help="end time T [s]")
    p.add_argument("--horizon-samples", dest="horizon_samples", type=int,
                   help="perturbed arcs per size for the predictability horizon (default 3)")  # fmt: skip
    p.add_argument(
        "--no-horizons", dest="no_horizons", action="store_true", help="skip the predictability horizon"
    )
    p.add_argument("--workers", type=int, help="process-pool size (default: serial)")
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument("--quiet", action="store_true", help="no per-member lines")
    return p


#: The files ``hybrid-oc sensitivity`` writes into ``--out``.
_OUTPUTS = ("sensitivity.json", "sensitivity_metrics.png", "predictability.png")


def _drop_figures(out: Path) -> None:
    """The last run's figures must not stand beside a result they do not show."""
    for name in _OUTPUTS[1:]:
        with contextlib.suppress(OSError):
            (out / name).unlink(missing_ok=True)


def main_sensitivity(args: argparse.Namespace | Sequence[str] | None = None) -> int:
    """Run the ``sensitivity`` subcommand; returns the exit code (:data:`EPILOG`).

    0: every run reached the horizon; 3: some run failed or ended early (recorded in
    ``sensitivity.json``); 2: bad input (raised as :class:`ConfigError` when called with
    a namespace, printed on stderr when called with ``argv``); 1: an unexpected error
    (``sensitivity.json`` holds it); 130 (Ctrl-C) or 143 (SIGTERM): interrupted, the
    members that finished are in ``sensitivity.json`` with ``termination`` saying so (and
    the previous run's figures are removed). Bad input leaves the previous outputs as
    they were. A closed stdout or stderr changes none of this.
    """
    if args is None or not isinstance(args, argparse.Namespace):
        parser = argparse.ArgumentParser(prog="hybrid-oc")
        sub = parser.add_subparsers(dest="command", required=True)
        add_parser(sub)
        argv = list(args) if args is not None else sys.argv[1:]
        if not argv or argv[0] != "sensitivity":
            argv = ["sensitivity", *argv]
        ns = parser.parse_args(argv)
        try:
            return main_sensitivity(ns)
        except HybridOCError as exc:
            _write("stderr", f"hybrid-oc: error: {exc}\n")
            return 2
    from hybrid_oc.scenarios import resolve
    from hybrid_oc.sweep import writable_dir

    if getattr(args, "no_horizons", False) and getattr(args, "horizon_samples", None) is not None:
        _write("stderr", "hybrid-oc: error: --horizon-samples applies to the predictability horizon, "
                         "which --no-horizons skips.\n")  # fmt: skip
        return 2
    resolve(args.scenario)  # an unknown scenario is refused before --out is created
    # checked before the ensemble runs: an unusable --out fails at once (exit code 2)
    out: Path = writable_dir(Path(args.out), name="--out", files=_OUTPUTS)
    overrides = {"horizon": args.horizon} if getattr(args, "horizon", None) is not None else {}
    with _signals_once():
        try:
            result = run_sensitivity(
                args.scenario,
                perturb=args.perturb,
                samples=args.samples,
                engine=args.engine,
                seed=args.seed,
                horizons_perturb=() if getattr(args, "no_horizons", False) else DEFAULT_HORIZONS_PERTURB,
                horizon_samples=3 if getattr(args, "horizon_samples", None) is None else args.horizon_samples,
                workers=getattr(args, "workers", None),
                progress=not getattr(args, "quiet", False),
                **overrides,
            )
        except ConfigError:
            raise
        except SensitivityInterrupted as exc:  # the finished members are kept
            with _last_words():
                return _interrupted(out, exc.result, exc)
        except (Exception, KeyboardInterrupt) as exc:  # still leaves a sensitivity.json
            with _last_words():
                return _failed(out, args, exc)
        try:
            path = result.save(out)
        except KeyboardInterrupt as exc:  # while drawing the figures: every member is in
            with _last_words():
                result.termination.update(
                    cause="interrupted", signal=_signal_name(exc), stage="figures",
                    message=f"Interrupted by {_signal_name(exc)} while drawing the figures: every member "
                    "had finished; figures not drawn.",
                )  # fmt: skip
                result.notes.append(result.termination["message"])
                return _interrupted(out, result, exc)
        code = 3 if result.failed else 0
        _write("stdout", result.summary() + "\n")
        _write("stdout", f"wrote {path}, {out / 'sensitivity_metrics.png'}, {out / 'predictability.png'}\n")
        return code


def _interrupted(out: Path, result: SensitivityResult, exc: BaseException) -> int:
    """Write the partial (or complete, figures missing) result; 130 or 143."""
    _drop_figures(out)
    result.notes.append("figures not drawn: the run was interrupted (the JSON holds every finished member)")
    path = result.save(out, figures=False)
    t = result.termination
    _write("stdout", result.summary() + "\n")
    _write(
        "stderr",
        f"hybrid-oc sensitivity: interrupted by {t.get('signal')}: {t.get('members_done')} of "
        f"{t.get('members_total')} members finished (wrote {path})\n",
    )
    return interrupt_exit_code(exc)


def _failed(out: Path, args: argparse.Namespace, exc: BaseException) -> int:
    """An interruption before the ensemble started, or an unexpected error: a short
    ``sensitivity.json`` saying so; 130 / 143 or 1."""
    interrupted = isinstance(exc, KeyboardInterrupt)
    out.mkdir(parents=True, exist_ok=True)
    _drop_figures(out)
    doc = {
        "schema": SCHEMA,
        "scenario": str(args.scenario),
        "error": "interrupted" if interrupted else f"{type(exc).__name__}: {exc}",
        "traceback": None if interrupted else traceback.format_exc(limit=8),
        "termination": {
            "cause": "interrupted" if interrupted else "error",
            "signal": _signal_name(exc) if interrupted else None,
            "partial": True,
            "members_done": 0,
            "members_total": None,
            "message": "interrupted before the ensemble started"
            if interrupted
            else f"{type(exc).__name__}: {exc}",
        },
    }
    path = out / "sensitivity.json"
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1))
    os.replace(tmp, path)
    _write("stderr", f"hybrid-oc sensitivity: {doc['error']} (wrote {path})\n")
    return interrupt_exit_code(exc) if interrupted else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main_sensitivity(sys.argv[1:]))
