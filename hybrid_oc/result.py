"""The result of a simulation: a hybrid arc on a hybrid time domain.

A :class:`HybridArc` holds the hybrid time domain (flow intervals ``[t_j, t_{j+1}]``
indexed by the jump counter ``j``), the per-event table, the continuous trajectory in
compact per-step form (evaluated densely only on request), the termination cause, the
engine statistics and the integrals behind the exact metrics.

``xs`` is not stored as a time grid: it is piecewise constant and is rebuilt from the
event table. The discrete state (``R``, ``A``, counts, targets) is rebuilt by replaying
the jump map over the event table (:meth:`HybridArc.discrete_states`), so an arc's size
is ``O(steps + events + n + m)``. The trajectory classes are in
:mod:`hybrid_oc.trajectories`; the metrics in :mod:`hybrid_oc.metrics`; figures in
:mod:`hybrid_oc.plotting` (``plot_arc(arc)``). Arcs, their event tables and their
dictionaries are immutable.
"""

from __future__ import annotations

import enum
import json
import math
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from hybrid_oc.automaton import HybridAutomaton
from hybrid_oc.discrete import DiscreteState
from hybrid_oc.errors import ConfigError
from hybrid_oc.flow import control_signal
from hybrid_oc.metrics import Metrics, arc_metrics
from hybrid_oc.network import Network
from hybrid_oc.trajectories import TRAJECTORY_KINDS, automaton_from_metadata

__all__ = ["EventLog", "EventTable", "HybridArc", "TerminationCause"]


class TerminationCause(enum.Enum):
    """Why a simulation stopped (HyEQ-style).

    The value (lower case, e.g. ``"t_reached_end"``) is the one spelling used in files,
    tables and terminal output.
    """

    T_REACHED_END = "t_reached_end"
    EVENT_BUDGET_EXHAUSTED = "event_budget_exhausted"
    ZENO_SUSPECTED = "zeno_suspected"
    STATE_NOT_FINITE = "state_not_finite"
    SOLVER_FAILED = "solver_failed"
    WALL_TIME_EXCEEDED = "wall_time_exceeded"
    #: stopped on request: a progress callback raised ``StopRun`` (the ``hybrid-oc``
    #: command on Ctrl-C or SIGTERM)
    INTERRUPTED = "interrupted"

    def __str__(self) -> str:
        return self.value


def _pandas():
    try:
        import pandas as pd
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "to_pandas() needs pandas, the optional extra: pip install 'hybrid-oc[pandas]'"
        ) from exc
    return pd


#: Largest arc file (uncompressed members) :meth:`HybridArc.load` reads; a larger one is
#: refused before any array is allocated.
MAX_ARC_BYTES = 8 * 2**30


# --------------------------------------------------------------------------- events
@dataclass(frozen=True, eq=False)
class EventTable:
    """One row per broadcast event, in time order (ties: ascending node).

    Attributes
    ----------
    time : ndarray, shape (K,)
        Event times ``t*``.
    node : ndarray of int, shape (K,)
        Broadcasting node (0-based).
    jump : ndarray of int, shape (K,)
        Jump index ``j >= 1`` (simultaneous events share it).
    slope : ndarray, shape (K,)
        ``d/dt (x_i - xs_i)`` just before the jump: the conditioning of the event time
        (a time error is about a state error divided by ``|slope|``).
    x : ndarray, shape (K,)
        Broadcast value ``x_i(t*)``, the new ``xs_i``.
    internal : ndarray, shape (K,), or None
        The broadcast rule's internal state of the broadcasting node at the event (the
        dynamic rule's ``eta_i(t*)``, :class:`hybrid_oc.trigger.DynamicTrigger`); ``None``
        for rules without one, and for engines that do not run such rules.
    """

    time: np.ndarray
    node: np.ndarray
    jump: np.ndarray
    slope: np.ndarray
    x: np.ndarray
    internal: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name, dtype in (("time", float), ("node", np.int64), ("jump", np.int64), ("slope", float), ("x", float)):
            arr = np.array(getattr(self, name), dtype=dtype, copy=True)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.internal is not None:
            arr = np.array(self.internal, dtype=float, copy=True)
            if arr.shape != self.time.shape:
                raise ConfigError(f"`internal` must have shape {self.time.shape} (got {arr.shape}).")
            arr.setflags(write=False)
            object.__setattr__(self, "internal", arr)

    @classmethod
    def empty(cls) -> EventTable:
        return cls(np.empty(0), np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0), np.empty(0))

    @classmethod
    def from_lists(cls, time, node, jump, slope, x, internal=None) -> EventTable:
        return cls(
            np.asarray(time, float),
            np.asarray(node, np.int64),
            np.asarray(jump, np.int64),
            np.asarray(slope, float),
            np.asarray(x, float),
            None if internal is None else np.asarray(internal, float),
        )

    @classmethod
    def adopt(cls, time, node, jump, slope, x) -> EventTable:
        """A table over these arrays themselves, without the defensive copies: for an
        engine's freshly built columns (``float``, ``int64``, ``int64``, ``float``,
        ``float``, one-dimensional, equal lengths) that no one else refers to. They are
        made read-only; anything else is copied as :meth:`from_lists` does."""
        cols = (time, node, jump, slope, x)
        dtypes = (np.float64, np.int64, np.int64, np.float64, np.float64)
        ok = all(
            type(a) is np.ndarray and a.dtype == d and a.ndim == 1 and a.base is None and a.flags.c_contiguous
            for a, d in zip(cols, dtypes, strict=True)
        ) and len({a.size for a in cols}) == 1
        if not ok:
            return cls.from_lists(*cols)
        table = object.__new__(cls)
        for name, arr in zip(("time", "node", "jump", "slope", "x"), cols, strict=True):
            arr.setflags(write=False)
            object.__setattr__(table, name, arr)
        object.__setattr__(table, "internal", None)
        return table

    def __len__(self) -> int:
        return int(self.time.size)

    def for_node(self, i: int) -> np.ndarray:
        """Event times of node ``i``."""
        return self.time[self.node == i]

    def counts(self, n: int, horizon: float | None = None) -> np.ndarray:
        """Per-node event counts (in ``[0, horizon)`` if given)."""
        node = self.node if horizon is None else self.node[self.time < horizon]
        return np.bincount(node, minlength=n)

    def to_pandas(self):
        """The table as a ``pandas.DataFrame`` (columns time, node, jump, slope, x, and eta
        when the table carries the rule's internal state; nodes 0-based).

        Needs the optional extra ``hybrid-oc[pandas]``.
        """
        pd = _pandas()
        cols = {"time": self.time, "node": self.node, "jump": self.jump, "slope": self.slope, "x": self.x}
        if self.internal is not None:
            cols["eta"] = self.internal
        return pd.DataFrame(cols)

    def to_records(self) -> list[dict[str, Any]]:
        """``[{"time", "node", "jump", "slope"}]`` with Python scalars (JSON-ready)."""
        return [
            {"time": float(t), "node": int(i), "jump": int(j), "slope": float(s)}
            for t, i, j, s in zip(self.time, self.node, self.jump, self.slope, strict=True)
        ]


class EventLog:
    """The growing event table of a running engine: one :meth:`add` per jump.

    ``internal`` (the rule's internal state of each broadcasting node, the dynamic rule's
    ``eta``) is kept when the first jump gives it; :meth:`table` freezes the rows into an
    :class:`EventTable`.
    """

    __slots__ = ("internal", "jump", "node", "slope", "time", "x")

    def __init__(self) -> None:
        self.time: list[float] = []
        self.node: list[int] = []
        self.jump: list[int] = []
        self.slope: list[float] = []
        self.x: list[float] = []
        self.internal: list[float] | None = None

    def __len__(self) -> int:
        return len(self.time)

    def add(self, t: float, nodes: Any, jump: int, slope: Any, x: Any, internal: Any = None) -> None:
        """The rows of one jump at ``t``: per node in ``nodes``, ``slope[i]``, ``x[i]`` (and
        ``internal[i]``), indexed by node."""
        if internal is not None and self.internal is None:
            self.internal = []
        for i in nodes:
            i = int(i)
            self.time.append(float(t))
            self.node.append(i)
            self.jump.append(int(jump))
            self.slope.append(float(slope[i]))
            self.x.append(float(x[i]))
            if internal is not None:
                self.internal.append(float(internal[i]))

    def table(self) -> EventTable:
        return EventTable.from_lists(self.time, self.node, self.jump, self.slope, self.x, self.internal)


# --------------------------------------------------------------------------- the arc
class ReadOnlyDict(dict):
    """A ``dict`` that refuses changes (JSON and ``isinstance(d, dict)`` still work)."""

    def _refuse(self, *args: Any, **kwargs: Any) -> None:
        raise TypeError("this mapping of a HybridArc is read-only; copy it with dict(...) to change it.")

    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = _refuse  # type: ignore[assignment]
    __ior__ = _refuse  # type: ignore[assignment]

    def __reduce__(self):
        return (ReadOnlyDict, (dict(self),))


def _readonly(mapping: Any) -> ReadOnlyDict:
    return ReadOnlyDict(mapping or {})


@dataclass(frozen=True, eq=False)
class HybridArc:
    """A simulated hybrid arc of the closed loop (immutable).

    Attributes
    ----------
    automaton : HybridAutomaton
        The closed loop that produced the arc.
    x0 : ndarray, shape (n,)
        Initial state.
    horizon : float
        Requested end time ``T``.
    t_final : float
        Time reached (``== horizon`` unless terminated early).
    events : EventTable
        Every broadcast, in order.
    trajectory : StepTrajectory or GridTrajectory or ExactTrajectory
        Compact continuous trajectory (:mod:`hybrid_oc.trajectories`).
    termination : TerminationCause
        Why the run stopped; :attr:`message` says what to do about it.
    engine : str
        ``"continuous"``, ``"sampled"`` or ``"exact"``.
    options : mapping
        Engine options in force (tolerances, method, ``Ts`` ...).
    stats : mapping
        Engine statistics (steps, right-hand-side evaluations, restarts, wall time).
    integrals : mapping
        ``{"sq_err": (n,), "effort": float}``: ``int_0^T (xs_i - c)^2`` and
        ``int_0^T |u|^2`` for the exact metrics.
    scenario_name : str or None
        Name of the scenario that was run, if any.
    """

    automaton: HybridAutomaton
    x0: np.ndarray
    horizon: float
    t_final: float
    events: EventTable
    trajectory: Any
    termination: TerminationCause
    message: str
    engine: str
    options: Mapping = field(default_factory=dict)
    stats: Mapping = field(default_factory=dict)
    integrals: Mapping = field(default_factory=dict)
    scenario_name: str | None = None

    def __post_init__(self) -> None:
        x0 = np.array(self.x0, dtype=float, copy=True)
        x0.setflags(write=False)
        object.__setattr__(self, "x0", x0)
        object.__setattr__(self, "options", _readonly(self.options))
        object.__setattr__(self, "stats", _readonly(self.stats))
        integrals = {}
        for k, v in dict(self.integrals or {}).items():
            arr = np.array(v, dtype=float, copy=True)
            arr.setflags(write=False)
            integrals[k] = arr if arr.ndim else float(arr)
        object.__setattr__(self, "integrals", ReadOnlyDict(integrals))

    def with_scenario_name(self, name: str | None) -> HybridArc:
        """The same arc labelled with a scenario name."""
        return replace(self, scenario_name=name)

    # ------------------------------------------------------------------ shortcuts
    @property
    def network(self) -> Network:
        return self.automaton.network

    @property
    def law(self):
        return self.automaton.law

    @property
    def command(self):
        return self.automaton.command

    @property
    def delta(self) -> float:
        return self.automaton.delta

    @property
    def success(self) -> bool:
        return self.termination is TerminationCause.T_REACHED_END

    @property
    def jump_times(self) -> np.ndarray:
        """Distinct jump instants ``t_1 <= t_2 <= ...`` (one per jump index)."""
        if len(self.events) == 0:
            return np.empty(0)
        first = np.flatnonzero(np.diff(self.events.jump, prepend=0) != 0)
        return self.events.time[first]

    @property
    def hybrid_time_domain(self) -> np.ndarray:
        """Rows ``(t_j, t_{j+1}, j)`` of the flow intervals, shape (J + 1, 3)."""
        jt = self.jump_times
        starts = np.concatenate([[0.0], jt])
        ends = np.concatenate([jt, [self.t_final]])
        return np.column_stack([starts, ends, np.arange(jt.size + 1)])

    def counts(self) -> np.ndarray:
        """Per-node event counts in ``[0, T)``."""
        return self.events.counts(self.network.n, self.horizon)

    # ------------------------------------------------------------------ dense evaluation
    def _no_trajectory(self, what: str) -> ConfigError:
        return ConfigError(
            f"this arc stores no trajectory (simulated with store=False), so it cannot {what}: "
            "it keeps its event table, termination and the metrics of the event table. "
            "Simulate with store=True (the default) to evaluate or save an arc."
        )

    def _times(self, t: Any) -> tuple[np.ndarray, bool]:
        if self.trajectory is None:
            raise self._no_trajectory("be evaluated at given times")
        arr = np.asarray(t, float)
        scalar = arr.ndim == 0
        arr = np.atleast_1d(arr)
        if arr.ndim != 1:
            raise ConfigError(f"`t` must be a scalar or 1-D array (got shape {arr.shape}).")
        if not np.all(np.isfinite(arr)):
            raise ConfigError("`t` must be finite.")
        if arr.size > 1 and np.any(np.diff(arr) < 0):
            raise ConfigError("`t` must be sorted in increasing order.")
        return arr, scalar

    def state(self, t: Any) -> np.ndarray:
        """Continuous state ``y(t) = [x, a, theta, gamma]``, shape (K, n + 3m)."""
        arr, _ = self._times(t)
        return self.trajectory.evaluate(arr)

    def x(self, t: Any) -> np.ndarray:
        """Node states ``x(t)``, shape (K, n) (or (n,) for scalar ``t``)."""
        arr, scalar = self._times(t)
        out = self.trajectory.evaluate(arr, rows=slice(0, self.network.n))
        return out[0] if scalar else out

    def xs(self, t: Any, side: str = "right") -> np.ndarray:
        """Broadcast states ``xs(t)``, shape (K, n).

        ``side="right"`` (default) gives the value after any jump at ``t``
        (right-continuous), ``side="left"`` the value just before it.
        """
        if side not in ("left", "right"):
            raise ConfigError(f"`side` must be 'left' or 'right' (got {side!r}).")
        arr, scalar = self._times(t)
        n = self.network.n
        out = np.empty((arr.size, n))
        ev = self.events
        order, bounds = self._events_by_node()
        for i in range(n):
            sel = order[bounds[i] : bounds[i + 1]]
            ti, vi = ev.time[sel], ev.x[sel]
            idx = np.searchsorted(ti, arr, side=side) - 1
            out[:, i] = np.where(idx >= 0, vi[np.maximum(idx, 0)] if vi.size else 0.0, self.x0[i])
        return out[0] if scalar else out

    def _events_by_node(self) -> tuple[np.ndarray, np.ndarray]:
        """``(order, bounds)``: node ``i``'s events are ``order[bounds[i]:bounds[i + 1]]``,
        in time order (computed once per arc; the event table does not change)."""
        cached = self.__dict__.get("_by_node")
        if cached is None:
            node = self.events.node
            order = np.argsort(node, kind="stable")
            cached = (order, np.searchsorted(node[order], np.arange(self.network.n + 1)))
            object.__setattr__(self, "_by_node", cached)
        return cached

    def c(self, t: Any) -> np.ndarray:
        """Command ``c(t)``."""
        arr, scalar = self._times(t)
        out = np.asarray(self.command.value(arr), float)
        return out[0] if scalar else out

    def weights(self, t: Any) -> np.ndarray:
        """Effective directed weights ``a_ij(t)`` (CSR edge order), shape (K, m)."""
        arr, scalar = self._times(t)
        n, m = self.network.n, self.network.m
        out = self.automaton.roles.effective(self.trajectory.evaluate(arr, rows=slice(n, n + m)))
        return out[0] if scalar else out

    a = weights

    def theta(self, t: Any) -> np.ndarray:
        """Filter states ``theta_ij(t)``, shape (K, m)."""
        arr, scalar = self._times(t)
        n, m = self.network.n, self.network.m
        out = self.trajectory.evaluate(arr, rows=slice(n + m, n + 2 * m))
        return out[0] if scalar else out

    def gamma(self, t: Any) -> np.ndarray:
        """Coefficients ``gamma_ij(t)``, shape (K, m)."""
        arr, scalar = self._times(t)
        n, m = self.network.n, self.network.m
        out = self.trajectory.evaluate(arr, rows=slice(n + 2 * m, n + 3 * m))
        return out[0] if scalar else out

    def control_from(self, weights: np.ndarray, xs: np.ndarray, c: np.ndarray) -> np.ndarray:
        """``control_signal`` from effective weights (K, m), broadcasts (K, n), command (K,)."""
        net = self.network
        return control_signal(net, weights, xs[:, net.src] - xs[:, net.dst], xs - c[:, None])

    def u(self, t: Any) -> np.ndarray:
        """Control signals ``u(t)`` (``control_signal``, right-continuous), shape (K, n)."""
        arr, scalar = self._times(t)
        out = self.control_from(self.weights(arr), self.xs(arr), self.c(arr))
        return out[0] if scalar else out

    def u_left(self, t: Any) -> np.ndarray:
        """Left limits ``u(t^-)`` (the control just before any jump at ``t``), shape (K, n)."""
        arr, scalar = self._times(t)
        out = self.control_from(self.weights(arr), self.xs(arr, side="left"), self.c(arr))
        return out[0] if scalar else out

    # ------------------------------------------------------------------ discrete replay
    def discrete_states(self) -> Iterator[tuple[float, float, DiscreteState]]:
        """Replay the jump map: yields ``(t_j, t_{j+1}, discrete state on that interval)``.

        Each yielded :class:`~hybrid_oc.discrete.DiscreteState` is an immutable snapshot.
        """
        aut = self.automaton
        work = aut.initial_state(self.x0)[1].thaw()
        ev = self.events
        dom = self.hybrid_time_domain
        bounds = np.flatnonzero(np.diff(ev.jump)) + 1
        starts = np.concatenate([[0], bounds]).astype(int)
        ends = np.concatenate([bounds, [len(ev)]]).astype(int)
        yield float(dom[0, 0]), float(dom[0, 1]), work.freeze()
        for j, (lo, hi) in enumerate(zip(starts, ends, strict=True)):
            if lo == hi:
                continue
            aut.jump(work, ev.node[lo:hi], ev.x[lo:hi])
            yield float(dom[j + 1, 0]), float(dom[j + 1, 1]), work.freeze()

    def segments(self) -> Iterator[tuple[float, float, Any]]:
        """The flow segments of the arc: ``(t_j, t_{j+1}, FlowSegment)``."""
        for t_lo, t_hi, disc in self.discrete_states():
            yield t_lo, t_hi, self.automaton.segment(t_lo, disc)

    def weight_rates(self, t: Any) -> np.ndarray:
        """Closed-form ``d a_ij / dt`` from the flow map at sorted times (right derivative)."""
        arr, scalar = self._times(t)
        _, a, th, ga = self.automaton.split(self.trajectory.evaluate(arr))
        out = np.empty((arr.size, self.network.m))
        for t_lo, t_hi, seg in self.segments():
            # arr is sorted: the times t_lo <= t < t_hi (all t >= t_lo on the last segment)
            lo = int(np.searchsorted(arr, t_lo, side="left"))
            hi = arr.size if t_hi >= self.t_final else int(np.searchsorted(arr, t_hi, side="left"))
            if hi > lo:
                out[lo:hi] = seg.weight_rates(a[lo:hi], th[lo:hi], ga[lo:hi])
        return out[0] if scalar else out

    # ------------------------------------------------------------------ metrics
    def metrics(self, Ts: float = 1e-3, *, chunk: int = 4096, closed_forms: bool = True) -> Metrics:
        """The paper's metrics on the grid ``t_k = k Ts`` and their exact versions.

        See :func:`hybrid_oc.metrics.arc_metrics` (``closed_forms=False``: ``u`` from
        ``control_signal`` of the evaluated weights on every arc, a cross-check).
        """
        return arc_metrics(self, Ts, chunk=chunk, closed_forms=closed_forms)

    # ------------------------------------------------------------------ save / load
    def metadata(self) -> dict[str, Any]:
        aut = self.automaton
        return {
            "format": "hybrid-oc-arc/1",
            "scenario": self.scenario_name,
            "network": aut.network.to_dict(),
            "command": aut.command.to_dict(),
            "coupling": aut.law.to_dict(),
            "delta": aut.delta,
            "trigger": aut.trigger.to_dict(),
            "horizon": self.horizon,
            "t_final": self.t_final,
            "engine": self.engine,
            "options": dict(self.options),
            "stats": dict(self.stats),
            "termination": self.termination.value,
            "message": self.message,
            "trajectory": self.trajectory.kind,
            "integrals": {k: (np.asarray(v).tolist()) for k, v in self.integrals.items()},
        }

    def save(self, path: str | Path) -> Path:
        """Write the arc to ``path`` (``.npz``: arrays plus JSON metadata)."""
        path = Path(path)
        if path.is_dir():
            raise ConfigError(f"`path`: {str(path)!r} is a directory (give a file name, e.g. arc.npz).")
        if self.trajectory is None:
            raise self._no_trajectory("be saved")
        if path.suffix != ".npz":  # numpy's rule: the suffix is added
            path = path.with_name(path.name + ".npz")
        arrays = {
            "x0": self.x0,
            "ev_time": self.events.time,
            "ev_node": self.events.node,
            "ev_jump": self.events.jump,
            "ev_slope": self.events.slope,
            "ev_x": self.events.x,
            **({} if self.events.internal is None else {"ev_internal": self.events.internal}),
            **self.trajectory.to_arrays(),
        }
        meta = json.dumps(self.metadata(), default=_json_default)
        tmp = path.with_name(path.name + ".tmp")
        try:  # written beside and renamed: an interrupted save leaves no truncated arc file
            with open(tmp, "wb") as f:
                _savez_fast(f, {"metadata": np.asarray(meta), **arrays})
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()
        return path

    @classmethod
    def load(cls, path: str | Path) -> HybridArc:
        """Read an arc written by :meth:`save`.

        The file is checked before any array is read: it must be a readable ``.npz`` (zip)
        archive whose members are not larger than :data:`MAX_ARC_BYTES` in total, with
        this library's metadata; the arrays must have the shapes the metadata implies.
        Anything else raises :class:`~hybrid_oc.errors.ConfigError` naming ``path``.
        """
        arrs, meta = _read_arc_file(Path(path))
        try:
            h, tf = float(meta["horizon"]), float(meta["t_final"])
            if not (math.isfinite(h) and h > 0 and math.isfinite(tf) and 0 <= tf <= h * (1 + 1e-12)):
                raise ConfigError(f"horizon {meta['horizon']!r} / t_final {meta['t_final']!r} out of range")
            aut = automaton_from_metadata(meta)
            kind = meta["trajectory"]
            if kind not in TRAJECTORY_KINDS:
                raise ConfigError(f"unknown trajectory kind {kind!r}")
            _check_arc_arrays(arrs, aut.n, tf)
            _check_integrals(meta.get("integrals"), aut.n)
            traj = TRAJECTORY_KINDS[kind].from_arrays(aut.size, arrs, meta)
            events = EventTable.from_lists(
                arrs["ev_time"], arrs["ev_node"], arrs["ev_jump"], arrs["ev_slope"], arrs["ev_x"],
                arrs.get("ev_internal"),
            )  # fmt: skip
            return cls(
                automaton=aut,
                x0=arrs["x0"],
                horizon=float(meta["horizon"]),
                t_final=float(meta["t_final"]),
                events=events,
                trajectory=traj,
                termination=TerminationCause(meta["termination"]),
                message=str(meta["message"]),
                engine=str(meta["engine"]),
                options=meta["options"],
                stats=meta["stats"],
                integrals={k: np.asarray(v, dtype=float) for k, v in meta["integrals"].items()},
                scenario_name=meta.get("scenario"),
            )
        except ConfigError as exc:
            raise ConfigError(f"`path` {str(path)!r} is not a valid hybrid-oc arc file: {exc}") from None
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            raise ConfigError(
                f"`path` {str(path)!r} is not a valid hybrid-oc arc file: {type(exc).__name__}: {exc}"
            ) from None

    def __repr__(self) -> str:
        return (
            f"HybridArc(engine={self.engine!r}, n={self.network.n}, law={self.law.label()!r}, "
            f"t_final={self.t_final:g}, events={len(self.events)}, "
            f"termination={self.termination.value})"
        )


def _savez_fast(f: Any, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez_compressed(f, **arrays)`` at zlib level 1: the same ``.npz`` format
    (``np.load`` reads it), within a few percent of the size, three times faster."""
    import zipfile

    with zipfile.ZipFile(f, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1, allowZip64=True) as zf:
        for name, arr in arrays.items():
            with zf.open(name + ".npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(arr), allow_pickle=False)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _read_arc_file(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays and metadata of an arc file, with every check done before reading arrays."""
    import zipfile

    where = f"`path` {str(path)!r}"
    if not path.exists() and path.with_suffix(path.suffix + ".npz").exists():
        path = path.with_suffix(path.suffix + ".npz")
    if not path.is_file():
        raise ConfigError(f"{where} does not name a file.")
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            total = sum(i.file_size for i in infos)
            if total > MAX_ARC_BYTES:
                raise ConfigError(
                    f"{where} unpacks to {total} bytes, more than MAX_ARC_BYTES = {MAX_ARC_BYTES}."
                )
            names = {i.filename for i in infos}
            if "metadata.npy" not in names:
                raise ConfigError(f"{where} is not a hybrid-oc arc file (no metadata).")
            bad = zf.testzip()
            if bad is not None:
                raise ConfigError(f"{where} is corrupt (member {bad!r} fails its checksum).")
    except zipfile.BadZipFile:
        raise ConfigError(f"{where} is not an .npz archive (corrupt or truncated).") from None
    except OSError as exc:
        raise ConfigError(f"{where} cannot be read: {exc}") from None
    try:
        with np.load(path, allow_pickle=False) as f:
            meta = json.loads(str(f["metadata"]))
            if not isinstance(meta, dict) or meta.get("format") != "hybrid-oc-arc/1":
                raise ConfigError(f"{where} is not a hybrid-oc arc file (format {meta.get('format')!r}).")
            arrs = {k: f[k] for k in f.files}
    except ConfigError:
        raise
    except (ValueError, OSError, EOFError, json.JSONDecodeError, UnicodeDecodeError, AttributeError) as exc:
        raise ConfigError(f"{where} cannot be read as an arc file: {type(exc).__name__}: {exc}") from None
    return arrs, meta


def _check_arc_arrays(arrs: dict[str, np.ndarray], n: int, t_final: float) -> None:
    """Shapes of the event table and the initial state agree with the metadata; the
    initial state is finite and the event times are finite, sorted and in ``[0, t_final]``."""
    for key in ("x0", "ev_time", "ev_node", "ev_jump", "ev_slope", "ev_x", "ev_internal"):
        if key not in arrs:
            if key == "ev_internal":
                continue
            raise ConfigError(f"array {key!r} is missing")
        # integer columns must be stored as integers (a float or complex column would be
        # cast silently), the others as real numbers
        kinds, what = ("iu", "integers") if key in ("ev_node", "ev_jump") else ("iuf", "real numbers")
        if arrs[key].dtype.kind not in kinds:
            raise ConfigError(f"array {key!r} has dtype {arrs[key].dtype}, expected {what}")
    if arrs["x0"].shape != (n,):
        raise ConfigError(f"x0 has shape {arrs['x0'].shape}, expected ({n},)")
    k = arrs["ev_time"].shape
    if len(k) != 1:
        raise ConfigError(f"ev_time has shape {k}, expected (K,) (one time per event)")
    for key in ("ev_node", "ev_jump", "ev_slope", "ev_x", *(("ev_internal",) if "ev_internal" in arrs else ())):
        if arrs[key].shape != k:
            raise ConfigError(f"{key} has shape {arrs[key].shape}, expected {k}")
    node = arrs["ev_node"]
    if node.size and (node.min() < 0 or node.max() >= n):
        raise ConfigError(f"ev_node holds a node outside 0..{n - 1}")
    if not np.all(np.isfinite(arrs["x0"])):
        raise ConfigError("x0 holds a value that is not finite")
    tev = arrs["ev_time"]
    if tev.size:
        if not np.all(np.isfinite(tev)):
            raise ConfigError("ev_time holds a time that is not finite")
        if np.any(np.diff(tev) < 0):
            first = int(np.flatnonzero(np.diff(tev) < 0)[0]) + 1
            raise ConfigError(f"ev_time is not sorted (event {first}: {tev[first]!r} < {tev[first - 1]!r})")
        if tev[0] < 0 or tev[-1] > t_final * (1 + 1e-12):
            raise ConfigError(f"ev_time runs outside [0, t_final = {t_final!r}]")
        if np.any(np.diff(arrs["ev_jump"]) < 0) or arrs["ev_jump"][0] < 1:
            raise ConfigError("ev_jump is not a nondecreasing jump counter from 1")


def _check_integrals(integrals: Any, n: int) -> None:
    """The metadata's integrals: a mapping with ``sq_err`` of shape (n,) and a scalar
    ``effort`` when present (the exact metrics read them as such)."""
    if not isinstance(integrals, dict):
        raise ConfigError(f"metadata integrals must be a mapping (got {integrals!r:.100})")
    for key, shape in (("sq_err", (n,)), ("effort", ())):
        if key in integrals:
            try:
                got = np.asarray(integrals[key], dtype=float).shape
            except (TypeError, ValueError):
                raise ConfigError(
                    f"metadata integrals.{key} is not numeric (got {integrals[key]!r:.100})"
                ) from None
            if got != shape:
                raise ConfigError(f"metadata integrals.{key} has shape {got}, expected {shape}")
