"""The paper's performance metrics (Section numerical_examples), grid and exact versions.

Grid versions, on ``t_k = k Ts``, ``k = 0..M-1``, ``M = round(T / Ts)``:

* ``RMSE = (1/n) sum_i sqrt((1/M) sum_k (xs_i(t_k) - c(t_k))^2)``
* ``E = (1/M) sum_k sum_i u_i(t_k)^2``
* total events in ``[0, T)``, per node, and peak ``|u|``.

``peak_u_dense`` is ``max |u|`` on a 4x finer grid plus both one-sided limits at every
jump (an estimate of ``sup |u|``).

Exact versions replace the sample means by time averages over ``[0, T]``
(``(1/T) integral``); they do not depend on the grid.

:func:`arc_metrics` computes all of them from a hybrid arc: ``u`` in one forward pass
over the union of the grid, the finer grid and the jump instants (``O(events +
points)``), for an exact arc from the engine's own closed forms of ``u``, and ``xs - c``
in one pass over the grid. A run that stopped before the first sample, an arc stored
without its trajectory or one whose state is not finite gets NaN grid metrics with the
reason in :attr:`Metrics.note`, never an exception.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from hybrid_oc.errors import ConfigError

__all__ = ["CHUNK_CELLS", "MAX_GRID", "Metrics", "arc_metrics", "exact_from_integrals", "grid", "metric_times"]

#: Largest metric grid (samples) :func:`arc_metrics` evaluates; it also evaluates a grid
#: four times finer, so this bounds its work and keeps its memory to ``O(chunk (n + m))``.
MAX_GRID = 50_000_000

#: Largest block of values (``times x (n + m)`` weights and controls, ``times x n``
#: broadcasts) :func:`arc_metrics` evaluates at once: a chunk of ``chunk`` times is cut to
#: fit (4096 times of a 10^5-node network would be 16 GB).
CHUNK_CELLS = 1 << 22


@dataclass(frozen=True)
class Metrics:
    """Metrics of one run (floats and ints, JSON-ready through :meth:`to_dict`)."""

    rmse: float
    effort: float
    events: int
    peak_u: float
    events_per_node: tuple[int, ...]
    rmse_exact: float
    effort_exact: float
    peak_u_dense: float
    Ts: float
    horizon: float
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["events_per_node"] = list(self.events_per_node)
        return d

    def to_pandas(self):
        """One-row ``pandas.DataFrame`` of the metrics (needs the extra ``hybrid-oc[pandas]``)."""
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError(
                "to_pandas() needs pandas, the optional extra: pip install 'hybrid-oc[pandas]'"
            ) from exc
        d = self.to_dict()
        d["events_per_node"] = [d["events_per_node"]]
        return pd.DataFrame({k: v if isinstance(v, list) else [v] for k, v in d.items()})

    def format_row(self) -> str:
        return (
            f"RMSE {self.rmse:.4f}  E {self.effort:.4f}  events {self.events:5d}  "
            f"peak|u| {self.peak_u:.3f}  (exact: RMSE {self.rmse_exact:.4f}, "
            f"E {self.effort_exact:.4f})"
        )


def exact_from_integrals(sq_err: np.ndarray, effort_integral: float, horizon: float) -> tuple[float, float]:
    """``(RMSE_exact, E_exact)`` from ``int (xs_i - c)^2 dt`` (shape (n,)) and ``int |u|^2 dt``."""
    rmse = float(np.mean(np.sqrt(np.maximum(sq_err, 0.0) / horizon)))
    return rmse, float(effort_integral / horizon)


def grid(horizon: float, Ts: float) -> np.ndarray:
    """The paper's sample grid ``t_k = k Ts``, ``k = 0..M-1``, ``M = round(T / Ts)``."""
    M = int(round(horizon / Ts))
    if not math.isclose(M * Ts, horizon, rel_tol=1e-9, abs_tol=1e-12):
        M = int(math.floor(horizon / Ts))
    return np.arange(M) * Ts


def metric_times(horizon: float, Ts: float, jump_times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(tk, times, on_grid, at_jump)``: the grid, the sorted union of the grid, the grid
    four times finer (``peak_u_dense``) and the jump instants, and masks of the grid points
    and of the jump instants among ``times`` (``O(points + jumps)`` when ``Ts`` divides the
    horizon: the finer grid then holds the grid)."""
    tk = grid(horizon, Ts)
    M = tk.size
    fine = np.linspace(0.0, horizon, 4 * M + 1)
    if np.array_equal(fine[: 4 * M : 4], tk):
        base = fine
    else:
        base = np.union1d(tk, fine)
    ju = np.unique(np.asarray(jump_times, float))
    pos = np.searchsorted(base, ju)
    present = base[np.minimum(pos, base.size - 1)] == ju
    times = np.insert(base, pos[~present], ju[~present]) if not present.all() else base
    on_grid = np.zeros(times.size, dtype=bool)
    on_grid[np.searchsorted(times, tk)] = True
    at_jump = np.zeros(times.size, dtype=bool)
    at_jump[np.searchsorted(times, ju)] = True
    return tk, times, on_grid, at_jump


def _max(v: np.ndarray) -> float:
    """``max`` that is NaN when any entry is (``np.max`` is; a builtin ``max`` is not)."""
    return float(np.max(v)) if v.size else 0.0


def _grid_errors(arc: Any, tk: np.ndarray) -> np.ndarray:
    """``sum_k (xs_i(t_k) - c(t_k))^2`` per node over the grid: one compiled scan of each
    node's events (:func:`hybrid_oc.metrics_kernels.grid_square_errors`), the command in
    blocks of at most ``CHUNK_CELLS`` samples."""
    from hybrid_oc.metrics_kernels import grid_square_errors

    n = arc.network.n
    order, bounds = arc._events_by_node()
    ev = arc.events
    ev_t = np.ascontiguousarray(ev.time, dtype=float)
    ev_x = np.ascontiguousarray(ev.x, dtype=float)
    order = np.ascontiguousarray(order, dtype=np.int64)
    bounds = np.ascontiguousarray(bounds, dtype=np.int64)
    pos = np.zeros(n, dtype=np.int64)
    val = np.array(arc.x0, dtype=float)
    sq = np.zeros(n)
    for lo in range(0, tk.size, CHUNK_CELLS):
        t = np.ascontiguousarray(tk[lo : lo + CHUNK_CELLS])
        c = np.ascontiguousarray(arc.command.value(t), dtype=float)
        grid_square_errors(t, c, order, bounds, ev_t, ev_x, pos, val, sq)
    return sq


def _reduce_chunks(
    arc: Any, evaluator: Any, times: np.ndarray, on_grid: np.ndarray, at_jump: np.ndarray, chunk: int
) -> tuple[float, float, float]:
    """``(sum of u^2 on the grid, peak on the grid, peak_dense)`` from ``u =
    control_signal`` of the evaluated weights, one forward pass over ``times`` in chunks
    of at most ``chunk`` times and ``CHUNK_CELLS`` entries."""
    net = arc.network
    n, m = net.n, net.m
    chunk = max(1, min(chunk, CHUNK_CELLS // (n + m)))
    roles = arc.automaton.roles
    effort = 0.0
    peak = np.zeros(1)
    peak_dense = np.zeros(1)
    with np.errstate(invalid="ignore", over="ignore"):
        for lo in range(0, times.size, chunk):
            t = times[lo : lo + chunk]
            w = roles.effective(evaluator.evaluate(t, rows=slice(n, n + m)))
            c = np.asarray(arc.command.value(t), float)
            u = arc.control_from(w, arc.xs(t), c)
            g = on_grid[lo : lo + chunk]
            if g.any():
                effort += float(np.sum(u[g] ** 2))
                peak = np.maximum(peak, _max(np.abs(u[g])))  # NaN, once any value is
            peak_dense = np.maximum(peak_dense, _max(np.abs(u)))
            j = at_jump[lo : lo + chunk]
            if j.any():
                u_left = arc.control_from(w[j], arc.xs(t[j], side="left"), c[j])
                peak_dense = np.maximum(peak_dense, _max(np.abs(u_left)))
    return effort, float(peak[0]), float(peak_dense[0])


def arc_metrics(arc: Any, Ts: float = 1e-3, *, chunk: int = 4096, closed_forms: bool = True) -> Metrics:
    """The paper's metrics of a hybrid arc on the grid ``t_k = k Ts`` and their exact versions.

    ``rmse``/``effort``/``peak_u`` follow the paper's grid definitions (docs/model.md,
    "Metrics"); ``rmse_exact``/``effort_exact`` are time averages over ``[0, T]`` from the
    engine's integrals. ``peak_u_dense`` is ``max |u|`` over a grid four times finer than
    ``Ts`` and both one-sided limits at every jump: a dense estimate of ``sup |u|``, not a
    certified bound. An arc whose trajectory has closed forms of ``u`` (the exact
    engine's node records) reduces them per node in one compiled pass, memory
    ``O(n + points)``; any other arc is one forward pass of ``control_signal`` over the
    evaluated weights, in chunks of ``chunk`` times (at most ``CHUNK_CELLS / (n + m)``),
    memory ``O(chunk (n + m))``. ``closed_forms=False`` makes every arc take that pass
    (a cross-check: both agree to rounding).
    """
    if isinstance(Ts, bool | np.bool_) or not (isinstance(Ts, numbers.Real) and math.isfinite(Ts) and Ts > 0):
        raise ConfigError(f"`Ts` must be > 0 and finite (got {Ts!r}).")
    Ts = float(Ts)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise ConfigError(f"`chunk` must be an integer >= 1 (got {chunk!r}).")
    if not isinstance(closed_forms, bool):
        raise ConfigError(f"`closed_forms` must be true or false (got {closed_forms!r}).")
    T = float(arc.t_final)
    counts = arc.counts()
    events = int(counts.sum())
    per_node = tuple(int(v) for v in counts)
    if arc.integrals and T > 0:
        rmse_x, effort_x = exact_from_integrals(
            np.asarray(arc.integrals["sq_err"]), float(arc.integrals["effort"]), T
        )
    else:
        rmse_x, effort_x = math.nan, math.nan
    if T / Ts > MAX_GRID:
        raise ConfigError(
            f"`Ts` = {Ts!r} puts {T / Ts:.3g} samples on [0, {T:g}] s, more than MAX_GRID = {MAX_GRID:.0e}: "
            "use a larger `Ts`."
        )
    M = grid(T, Ts).size
    nan = math.nan
    if M == 0:
        return Metrics(nan, nan, events, nan, per_node, rmse_x, effort_x, nan, float(Ts), T,
                       note=f"no sample of the grid Ts = {Ts:g} s lies in [0, t_final = {T:g} s)")
    if arc.trajectory is None:
        return Metrics(nan, nan, events, nan, per_node, rmse_x, effort_x, nan, float(Ts), T,
                       note="the arc stores no trajectory (run with store=False): only the exact versions "
                       "and the event counts are defined")  # fmt: skip
    tk, times, on_grid, at_jump = metric_times(T, Ts, arc.jump_times)
    evaluator = arc.trajectory.evaluator()
    stats = evaluator.control_stats(tk, times[~on_grid], times[at_jump]) if closed_forms else None
    if stats is not None:  # the trajectory's closed forms of u, reduced without storing them
        sq_u, peak_u, peak_all = stats
        effort, peak, peak_dense = float(np.sum(sq_u)), _max(peak_u), _max(peak_all)
    else:
        effort, peak, peak_dense = _reduce_chunks(arc, evaluator, times, on_grid, at_jump, chunk)
    sq = _grid_errors(arc, tk)
    rmse = float(np.mean(np.sqrt(sq / M)))
    effort /= M
    note = ""
    if not all(math.isfinite(v) for v in (rmse, effort, peak, peak_dense)):
        note = "the state is not finite on the grid (the run blew up): metrics are not defined"
    return Metrics(
        rmse=rmse,
        effort=effort,
        events=events,
        peak_u=peak,
        events_per_node=per_node,
        rmse_exact=rmse_x,
        effort_exact=effort_x,
        peak_u_dense=peak_dense,
        Ts=float(Ts),
        horizon=T,
        note=note,
    )
