"""Compact continuous trajectories of a hybrid arc, evaluated in one forward pass.

Each engine leaves its trajectory in its own compact form:

* :class:`StepTrajectory`: the Runge-Kutta step interpolants of the whole state;
* :class:`ClosedWeightTrajectory` (continuous engine): the step interpolants of ``x`` and
  the closed-form edge filters of each segment;
* :class:`GridTrajectory` (sampled engine): the Euler polygon on the sample grid;
* :class:`ExactTrajectory` (exact engine): the initial state and the log of jumps,
  kinks and command switches, replayed through the exact engine's closed forms.

Every trajectory answers ``evaluate(t, rows)`` at sorted times in one forward pass,
``O(steps or events + len(t))``, and hands out an :meth:`evaluator` that keeps its place
between calls, so a long evaluation (the metrics on the 1 ms grid, say) can be made in
chunks of increasing times without starting over. An evaluator's ``control_stats`` gives
the sums of ``u_i^2`` and the peaks of ``|u_i|`` the metrics need from the trajectory's own
closed forms of ``u`` (an exact arc's node records), or None (then the metrics evaluate
``control_signal`` of the weights).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from hybrid_oc.automaton import HybridAutomaton
from hybrid_oc.closedform.history import NODE_U, NODE_X, AnchorLog
from hybrid_oc.closedform.machine import ClosedFormMachine
from hybrid_oc.closedform.options import ExactOptions
from hybrid_oc.errors import ConfigError
from hybrid_oc.interpolant import coefficients, evaluate_rows, family

__all__ = [
    "TRAJECTORY_KINDS",
    "ClosedWeightTrajectory",
    "ExactTrajectory",
    "GridTrajectory",
    "StepTrajectory",
    "automaton_from_metadata",
]


def _check_span(t: np.ndarray, lo: float, hi: float, slack: float = 1e-12, name: str = "t") -> None:
    if t.size and (t[0] < lo - 1e-12 or t[-1] > hi + slack):
        raise ConfigError(f"`{name}` must lie in the arc's time span [{lo}, {hi}] (got [{t.min()}, {t.max()}]).")


def automaton_from_metadata(meta: dict[str, Any]) -> HybridAutomaton:
    """The :class:`HybridAutomaton` described by an arc file's metadata."""
    from hybrid_oc.command import command_from_dict
    from hybrid_oc.coupling import coupling_from_dict
    from hybrid_oc.network import Network
    from hybrid_oc.trigger import trigger_from_dict

    net = meta["network"]
    if meta["command"]["kind"] == "callable":
        raise ConfigError("an arc with a user callable command cannot be reloaded.")
    # files written before the broadcast rule was stored ran the constant rule
    trigger = trigger_from_dict(meta["trigger"], where="trigger") if meta.get("trigger") is not None else None
    return HybridAutomaton(
        Network(net["n"], net["edges"], tuple(net["leaders"])),
        command_from_dict(meta["command"]),
        coupling_from_dict(meta["coupling"]),
        meta["delta"],
        trigger,
    )


# --------------------------------------------------------------------------- arc-file checks
#: Coefficient rows each Runge-Kutta method's step interpolant stores
#: (:mod:`hybrid_oc.interpolant`): DOP853's ``F`` is (7, rows) (scipy's
#: ``INTERPOLATOR_POWER``), RK45's ``Q`` (rows, 4) and RK23's ``Q`` (rows, 3).
METHOD_COEFFICIENTS: dict[str, tuple[str, int]] = {
    "DOP853": ("dop853", 7),
    "RK45": ("rk", 4),
    "RK23": ("rk", 3),
}
_FAMILY_COEFFICIENTS = {"dop853": (7,), "rk": (3, 4)}
_DTYPES = {"real": ("iuf", "real numbers"), "int": ("iu", "integers"), "str": ("US", "a string")}


def _array(arrs: dict[str, np.ndarray], key: str, kind: str = "real", ndim: int | None = None) -> np.ndarray:
    """``arrs[key]`` if present with a ``kind`` dtype (real, int or str) and ``ndim``
    dimensions; :class:`ConfigError` naming the array otherwise."""
    if key not in arrs:
        raise ConfigError(f"array {key!r} is missing")
    a = np.asarray(arrs[key])
    kinds, what = _DTYPES[kind]
    if a.dtype.kind not in kinds:
        raise ConfigError(f"array {key!r} has dtype {a.dtype}, expected {what}")
    if ndim is not None and a.ndim != ndim:
        raise ConfigError(f"array {key!r} has shape {a.shape}, expected {ndim} dimension(s)")
    return a


def _shape(key: str, a: np.ndarray, expected: tuple, why: str = "") -> None:
    if a.shape != tuple(expected):
        raise ConfigError(f"array {key!r} has shape {a.shape}, expected {tuple(expected)}{why}")


def _times(key: str, t: np.ndarray, t_final: float, *, strict: bool = False, sort: bool = True) -> np.ndarray:
    """``t`` as floats: finite, in ``[0, t_final]`` and sorted (``strict``: increasing)."""
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        return t
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ConfigError(f"{key} holds a time that is not finite ({key}[{bad[0]}] = {float(t[bad[0]])!r})")
    if t.min() < 0 or t.max() > t_final + _slack(t_final):
        raise ConfigError(
            f"{key} runs outside [0, t_final = {t_final!r}] (got [{float(t.min())!r}, {float(t.max())!r}])"
        )
    if sort:
        d = np.diff(t)
        out = np.flatnonzero(d <= 0 if strict else d < 0)
        if out.size:
            k = int(out[0]) + 1
            order = "strictly increasing" if strict else "sorted"
            raise ConfigError(
                f"{key} is not {order} ({key}[{k}] = {float(t[k])!r} after {float(t[k - 1])!r})"
            )
    return t


def _slack(t: float) -> float:
    return 1e-12 * max(1.0, abs(t))


def _t_final(meta: dict[str, Any]) -> float:
    return float(meta["t_final"])


def _family_string(arrs: dict[str, np.ndarray], key: str) -> str:
    a = _array(arrs, key, "str")
    if a.shape != ():
        raise ConfigError(f"array {key!r} has shape {a.shape}, expected () (one string)")
    return str(a)


def _pairs_by_chunks(evaluate: Any, t: np.ndarray, rows: np.ndarray, chunk: int = 256) -> np.ndarray:
    """:meth:`evaluate_pairs` through ``evaluate(times, rows)``: ``chunk`` pairs at a
    time, each chunk's distinct times at its distinct rows (at most ``chunk^2`` values)."""
    out = np.empty(t.size)
    for lo in range(0, t.size, chunk):
        ut, ti = np.unique(t[lo : lo + chunk], return_inverse=True)
        ur, ri = np.unique(rows[lo : lo + chunk], return_inverse=True)
        out[lo : lo + chunk] = evaluate(ut, ur)[ti.reshape(-1), ri.reshape(-1)]
    return out


def _pair_args(t: Any, rows: Any, size: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, float).reshape(-1)
    rows = np.asarray(rows, np.int64).reshape(-1)
    if rows.shape != t.shape:
        raise ConfigError(f"`rows` must have one entry per time (got {rows.size} for {t.size} times).")
    if t.size > 1 and np.any(np.diff(t) < 0):
        raise ConfigError("`t` must be sorted in increasing order.")
    if rows.size and (rows.min() < 0 or rows.max() >= size):
        raise ConfigError(f"`rows` must lie in [0, {size}) (got {int(rows.min())}..{int(rows.max())}).")
    return t, rows


class _Stateless:
    """Trajectories whose evaluation needs no state between calls."""

    def evaluator(self) -> _Stateless:
        return self

    def evaluate_pairs(self, t: Any, rows: Any) -> np.ndarray:
        """``y[p]`` = state row ``rows[p]`` at time ``t[p]`` (``t`` sorted), shape (P,):
        the values :meth:`evaluate` gives, without the other rows at those times."""
        t, rows = _pair_args(t, rows, self.size)
        return _pairs_by_chunks(self.evaluate, t, rows)

    def control_stats(
        self, tg: np.ndarray, tf: np.ndarray, t_left: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Per node, from the trajectory's closed forms of ``u`` (None when it has none):
        the sum of ``u_i^2`` and ``max |u_i|`` over the sorted times ``tg``, and ``max
        |u_i|`` over ``tg``, the sorted times ``tf`` and the left limits at the sorted
        ``t_left``."""
        return None


# --------------------------------------------------------------------------- steps
class StepTrajectory(_Stateless):
    """Continuous state as the integrator's per-step interpolants (continuous engine).

    Stores, per accepted (possibly truncated) step, ``t_old``, ``t_end``, the full step
    length ``h``, ``y_old`` and the interpolant's coefficient array (``Q`` of RK45/RK23 or
    ``F`` of DOP853), so a saved arc reproduces the dense output exactly.
    """

    kind = "steps"

    def __init__(self, size: int) -> None:
        self.size = size
        self._t0: list[float] = []
        self._t1: list[float] = []
        self._h: list[float] = []
        self._y: list[np.ndarray] = []
        self._c: list[np.ndarray] = []
        self._family: str | None = None
        self._t1_array: np.ndarray | None = None

    def append(self, dense: Any, t_end: float) -> None:
        """Store the step interpolant ``dense`` on ``[dense.t_old, t_end]`` (first ``size`` rows)."""
        rows = slice(0, self.size)
        if self._family is None:
            self._family = family(dense)
        if t_end <= dense.t_old:
            return
        self._t0.append(float(dense.t_old))
        self._t1.append(float(t_end))
        self._h.append(float(dense.t - dense.t_old))
        self._y.append(np.array(dense.y_old[rows], copy=True))
        self._c.append(np.array(coefficients(dense, rows), copy=True))
        self._t1_array = None

    @property
    def t_start(self) -> float:
        return self._t0[0]

    @property
    def n_steps(self) -> int:
        return len(self._t0)

    def evaluate(self, t: np.ndarray, rows: slice | np.ndarray | None = None) -> np.ndarray:
        """State at sorted times ``t`` (shape (K,)), shape (K, S) or (K, len(rows))."""
        t = np.asarray(t, float)
        if not self._t0:
            raise ConfigError("the arc has no flow: nothing to evaluate.")
        if self._t1_array is None:
            self._t1_array = np.asarray(self._t1)
        t1 = self._t1_array
        _check_span(t, self._t0[0], t1[-1])
        seg = np.clip(np.searchsorted(t1, t, side="left"), 0, len(self._t0) - 1)
        sel = np.arange(self.size)[rows] if rows is not None else slice(None)
        width = self.size if rows is None else len(np.arange(self.size)[rows])
        out = np.empty((t.size, width))
        bounds = np.flatnonzero(np.diff(seg)) + 1
        kind = self._family
        for lo, hi in zip(np.concatenate([[0], bounds]), np.concatenate([bounds, [t.size]]), strict=True):
            if lo == hi:
                continue
            k = int(seg[lo])
            coef = self._c[k][:, sel] if kind == "dop853" else self._c[k][sel]
            out[lo:hi] = evaluate_rows(kind, coef, self._y[k][sel], self._t0[k], self._h[k], t[lo:hi])
        return out

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {
            "traj_t0": np.asarray(self._t0),
            "traj_t1": np.asarray(self._t1),
            "traj_h": np.asarray(self._h),
            "traj_y": np.asarray(self._y).reshape(len(self._y), self.size),
            "traj_coef": np.asarray(self._c),
            "traj_family": np.asarray(self._family or "rk"),
        }

    @classmethod
    def from_arrays(cls, size: int, arrs: dict[str, np.ndarray], meta: dict[str, Any]) -> StepTrajectory:
        """The trajectory of an arc file's ``traj_*`` arrays (``size`` state rows), each
        checked against the others and the metadata (:class:`ConfigError` naming it)."""
        fam = _family_string(arrs, "traj_family")
        if fam not in _FAMILY_COEFFICIENTS:
            raise ConfigError(f"traj_family is {fam!r}, expected one of {sorted(_FAMILY_COEFFICIENTS)}")
        method = (meta.get("options") or {}).get("method")
        if method is None:
            counts = _FAMILY_COEFFICIENTS[fam]
            label = f"the {fam!r} family"
        else:
            if method not in METHOD_COEFFICIENTS:
                raise ConfigError(
                    f"options.method is {method!r}, expected one of {sorted(METHOD_COEFFICIENTS)}"
                )
            mfam, count = METHOD_COEFFICIENTS[method]
            if mfam != fam:
                raise ConfigError(
                    f"traj_family is {fam!r}, but the method {method} stores {mfam!r} interpolants"
                )
            counts, label = (count,), method
        t0 = _array(arrs, "traj_t0", ndim=1)
        S = t0.size
        t1 = _array(arrs, "traj_t1", ndim=1)
        h = _array(arrs, "traj_h", ndim=1)
        y = _array(arrs, "traj_y")
        coef = _array(arrs, "traj_coef")
        _shape("traj_t1", t1, (S,), " (one entry per step, as traj_t0)")
        _shape("traj_h", h, (S,), " (one entry per step, as traj_t0)")
        _shape("traj_y", y, (S, size), f" ({S} steps x {size} state rows)")
        if S == 0:
            if coef.size:
                raise ConfigError(f"array 'traj_coef' has shape {coef.shape}, expected no entries (no steps)")
        else:
            p = coef.shape[1 if fam == "dop853" else 2] if coef.ndim == 3 else counts[0]
            p = p if p in counts else counts[0]
            expect = (S, p, size) if fam == "dop853" else (S, size, p)
            why = (
                f" ({S} steps x {p} coefficient rows of {label} x {size} state rows)"
                if fam == "dop853"
                else f" ({S} steps x {size} state rows x {p} coefficients of {label})"
            )
            _shape("traj_coef", coef, expect, why)
        tf = _t_final(meta)
        # the steps cover [0, t_final]; files of runs stopped inside a flow segment by older
        # versions hold steps past t_final (up to the horizon): they load as they were
        t_max = max(tf, float(meta.get("horizon", tf)))
        t0 = _times("traj_t0", t0, t_max)
        t1 = _times("traj_t1", t1, t_max)
        h = np.asarray(h, dtype=float)
        if S:
            if t0[0] != 0.0:
                raise ConfigError(f"traj_t0 must start at 0 (got traj_t0[0] = {float(t0[0])!r})")
            if t1[-1] < tf - _slack(tf):
                raise ConfigError(
                    f"traj_t1 must reach t_final = {tf!r} (got traj_t1[-1] = {float(t1[-1])!r})"
                )
            bad = np.flatnonzero(~(t1 > t0))
            if bad.size:
                k = int(bad[0])
                raise ConfigError(
                    f"step {k} is empty or reversed (traj_t0[{k}] = {float(t0[k])!r}, traj_t1[{k}] = {float(t1[k])!r})"
                )
            gap = np.flatnonzero(np.abs(t0[1:] - t1[:-1]) > _slack(tf))
            if gap.size:
                k = int(gap[0]) + 1
                raise ConfigError(
                    f"the steps are not contiguous (traj_t0[{k}] = {float(t0[k])!r}, traj_t1[{k - 1}] = {float(t1[k - 1])!r})"
                )
            bad = np.flatnonzero(~(np.isfinite(h) & (h >= (t1 - t0) * (1 - 1e-12))))
            if bad.size:
                k = int(bad[0])
                raise ConfigError(
                    f"traj_h[{k}] = {float(h[k])!r} is not a finite step length covering [traj_t0, traj_t1] = "
                    f"[{float(t0[k])!r}, {float(t1[k])!r}]"
                )
        self = cls(size)
        self._family = fam
        self._t0 = t0.tolist()
        self._t1 = t1.tolist()
        self._h = h.tolist()
        self._y = list(np.asarray(y, dtype=float))
        self._c = list(np.asarray(coef, dtype=float))
        return self


# --------------------------------------------------------------------------- steps + closed weights
class ClosedWeightTrajectory(_Stateless):
    """``x`` as Runge-Kutta step interpolants, the edge filters in closed form (continuous engine).

    Stores the step interpolants of the ``n`` node rows (a :class:`StepTrajectory`) and,
    per flow segment, its anchor time and the coefficients ``(m, 3, nb)`` of every edge's
    ``(gamma, theta, a)`` on the law's closed-form basis
    (:class:`hybrid_oc.flow.ClosedWeightSegment`). The edge rows of the state are the
    closed forms of the segment in force (the latest anchor at or before ``t``), so the
    weights are exact evaluations, as during the run; save/load round-trips both parts.
    """

    kind = "steps_closed_weights"

    def __init__(self, n: int, m: int, basis: Any) -> None:
        self.n, self.m = n, m
        self.size = n + 3 * m
        self.basis = basis
        self.steps = StepTrajectory(n)
        self._ta: list[float] = []
        self._coef: list[np.ndarray] = []
        self._ta_array: np.ndarray | None = None
        self._coef_array: np.ndarray | None = None

    def append(self, dense: Any, t_end: float) -> None:
        """Store the ``x`` rows of the step interpolant ``dense`` on ``[dense.t_old, t_end]``."""
        self.steps.append(dense, t_end)

    def anchor(self, t_anchor: float, coef: np.ndarray) -> None:
        """Closed forms ``coef`` (m, 3, nb) in force from ``t_anchor`` (non-decreasing)."""
        if self._ta and t_anchor == self._ta[-1]:
            self._coef[-1] = np.array(coef, dtype=float, copy=True)
        else:
            self._ta.append(float(t_anchor))
            self._coef.append(np.array(coef, dtype=float, copy=True))
        self._ta_array = self._coef_array = None

    @property
    def t_start(self) -> float:
        return self.steps.t_start

    @property
    def n_steps(self) -> int:
        return self.steps.n_steps

    @property
    def n_anchors(self) -> int:
        return len(self._ta)

    def _arrays(self) -> tuple[np.ndarray, np.ndarray]:
        if self._ta_array is None or self._coef_array is None:
            self._ta_array = np.asarray(self._ta, dtype=float)
            nb = self.basis.nb
            self._coef_array = np.asarray(self._coef, dtype=float).reshape(len(self._ta), self.m, 3, nb)
        return self._ta_array, self._coef_array

    def evaluate(self, t: np.ndarray, rows: slice | np.ndarray | None = None) -> np.ndarray:
        """State ``[x | a | theta | gamma]`` at sorted times ``t``, shape (K, S) or (K, len(rows))."""
        t = np.asarray(t, float)
        n, m = self.n, self.m
        idx = np.arange(self.size)[rows] if rows is not None else np.arange(self.size)
        out = np.empty((t.size, idx.size))
        xcols = np.flatnonzero(idx < n)
        if xcols.size:
            out[:, xcols] = self.steps.evaluate(t, idx[xcols])
        ecols = np.flatnonzero(idx >= n)
        if ecols.size == 0:
            return out
        if not self._ta or not self.steps.n_steps:
            raise ConfigError("the arc has no flow: nothing to evaluate.")
        if xcols.size == 0:
            _check_span(t, self.steps.t_start, self.steps._t1[-1])
        ta, coef = self._arrays()
        # layout rows n + v m + e for v = 0 (a), 1 (theta), 2 (gamma); coef variables are
        # (gamma, theta, a)
        lay = idx[ecols] - n
        var = 2 - lay // m
        edge = lay % m
        k = np.clip(np.searchsorted(ta, t, side="right") - 1, 0, ta.size - 1)
        nb = self.basis.nb
        block = max(1, 2_000_000 // max(ecols.size * nb, 1))
        for lo in range(0, t.size, block):
            kb = k[lo : lo + block]
            B = self.basis.values(t[lo : lo + block] - ta[kb])  # (K, nb)
            C = coef[kb[:, None], edge[None, :], var[None, :]]  # (K, E, nb)
            out[lo : lo + block, ecols] = np.einsum("keb,kb->ke", C, B)
        return out

    def to_arrays(self) -> dict[str, np.ndarray]:
        ta, coef = self._arrays()
        return {
            **self.steps.to_arrays(),
            "traj_anchor_t": ta,
            "traj_anchor_coef": coef,
        }

    @classmethod
    def from_arrays(cls, size: int, arrs: dict[str, np.ndarray], meta: dict[str, Any]) -> ClosedWeightTrajectory:
        from hybrid_oc.coupling import coupling_from_dict

        n = int(meta["network"]["n"])
        m = (size - n) // 3
        if size != n + 3 * m:
            raise ConfigError(f"state size {size} is not n + 3 m for n = {n}")
        basis = coupling_from_dict(meta["coupling"]).filter_closed_form().basis
        ta = _array(arrs, "traj_anchor_t")
        coef = _array(arrs, "traj_anchor_coef")
        if ta.ndim != 1 or coef.shape != (ta.size, m, 3, basis.nb):
            raise ConfigError(
                f"traj_anchor_t / traj_anchor_coef have shapes {ta.shape} / {coef.shape}, "
                f"expected (K,) / (K, {m}, 3, {basis.nb})"
            )
        ta = np.asarray(ta, dtype=float)
        if not (np.all(np.isfinite(ta)) and np.all(np.diff(ta) > 0)):
            raise ConfigError("traj_anchor_t must be finite and increasing")
        steps = StepTrajectory.from_arrays(n, arrs, meta)
        tf = _t_final(meta)
        if steps.n_steps and (ta.size == 0 or ta[0] != steps.t_start):
            first = float(ta[0]) if ta.size else None
            raise ConfigError(
                f"traj_anchor_t must start where the steps do, at {steps.t_start!r} (got {first!r})"
            )
        t_max = max(tf, float(meta.get("horizon", tf)))
        if ta.size and ta[-1] > t_max + _slack(t_max):
            raise ConfigError(f"traj_anchor_t runs past the horizon {t_max!r} (got {float(ta[-1])!r})")
        self = cls(n, m, basis)
        self.steps = steps
        self._ta = ta.tolist()
        self._coef = list(coef)
        return self


# --------------------------------------------------------------------------- grid
class GridTrajectory(_Stateless):
    """Continuous state on a uniform sample grid, linear in between (sampled engine).

    The forward-Euler flow is exactly piecewise linear between samples, so linear
    interpolation *is* the sampled engine's continuous-time trajectory.
    """

    kind = "grid"

    def __init__(self, t: np.ndarray, y: np.ndarray) -> None:
        self.t = np.asarray(t, float)
        self.y = np.asarray(y, float)
        self.size = self.y.shape[1]

    @property
    def n_steps(self) -> int:
        return self.t.size - 1

    def evaluate(self, t: np.ndarray, rows: slice | np.ndarray | None = None) -> np.ndarray:
        t = np.asarray(t, float)
        y = self.y if rows is None else self.y[:, rows]
        _check_span(t, self.t[0], self.t[-1], slack=1e-9)
        if self.t.size == 1:
            return np.repeat(y[:1], t.size, axis=0)
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 2)
        w = ((t - self.t[k]) / (self.t[k + 1] - self.t[k]))[:, None]
        with np.errstate(invalid="ignore", over="ignore"):  # a blown-up run holds inf
            return y[k] * (1 - w) + y[k + 1] * w

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {"traj_grid_t": self.t, "traj_grid_y": self.y}

    @classmethod
    def from_arrays(cls, size: int, arrs: dict[str, np.ndarray], meta: dict[str, Any]) -> GridTrajectory:
        """The grid of an arc file: ``traj_grid_t`` finite and strictly increasing from 0 to
        ``t_final``, ``traj_grid_y`` of shape (len(t), size) (:class:`ConfigError` otherwise)."""
        t = _array(arrs, "traj_grid_t", ndim=1)
        y = _array(arrs, "traj_grid_y")
        _shape("traj_grid_y", y, (t.size, size), f" ({t.size} samples x {size} state rows)")
        if t.size == 0:
            raise ConfigError("array 'traj_grid_t' is empty, expected at least the sample at t = 0")
        tf = _t_final(meta)
        t = _times("traj_grid_t", t, tf, strict=True)
        if t[0] != 0.0 or abs(t[-1] - tf) > _slack(tf):
            raise ConfigError(
                f"traj_grid_t must run from 0 to t_final = {tf!r} (got [{float(t[0])!r}, {float(t[-1])!r}])"
            )
        return cls(t, np.asarray(y, dtype=float))


# --------------------------------------------------------------------------- exact
class _ExactEvaluator:
    """Forward replay of an exact arc: keeps the machine between calls (times increase)."""

    control_stats = _Stateless.control_stats

    def evaluate_pairs(self, t: Any, rows: Any) -> np.ndarray:
        t, rows = _pair_args(t, rows, self.traj.size)
        return _pairs_by_chunks(self.evaluate, t, rows)

    def __init__(self, traj: ExactTrajectory) -> None:
        self.traj = traj
        opts = ExactOptions(**{k: v for k, v in traj.opts.items() if k in ExactOptions.__dataclass_fields__})
        self.mach = ClosedFormMachine(traj.aut, traj.x0, traj.horizon, opts, predict=False)
        self.mach.recompute(np.arange(traj.aut.n), 0.0)
        bounds = np.flatnonzero(np.diff(traj.ev_jump)) + 1
        self.starts = np.concatenate([[0], bounds]).astype(int)
        self.ends = np.concatenate([bounds, [traj.ev_nodes.size]]).astype(int)
        self.k = 0
        self.last = -np.inf

    def _apply(self, k: int) -> None:
        tr, mach = self.traj, self.mach
        tk, kind, arg = float(tr.ops[k, 0]), int(tr.ops[k, 1]), int(tr.ops[k, 2])
        if kind == 0:
            lo, hi = self.starts[arg], self.ends[arg]
            mach.jump(tr.ev_nodes[lo:hi], tk, tr.ev_x[lo:hi])
        elif kind == 1:
            mach.kink(arg, tk)
        else:
            mach.switch(tk)

    def evaluate(self, t: np.ndarray, rows: slice | np.ndarray | None = None) -> np.ndarray:
        t = np.asarray(t, float)
        tr = self.traj
        _check_span(t, 0.0, tr.horizon, slack=1e-9)
        if t.size and t[0] < self.last:
            raise ConfigError("an exact-arc evaluator takes increasing times; start a new evaluator.")
        n = tr.aut.n
        idx = np.arange(tr.size)[rows] if rows is not None else np.arange(tr.size)
        want_x = bool(np.any(idx < n))
        want_edges = bool(np.any(idx >= n))
        out = np.empty((t.size, idx.size))
        count = np.searchsorted(tr.ops[:, 0], t, side="right")  # ops at or before each time
        pos = 0
        while pos < t.size:
            target = int(count[pos])
            while self.k < target:
                self._apply(self.k)
                self.k += 1
            end = int(np.searchsorted(count, target, side="right"))
            out[pos:end] = self.mach.states_at(t[pos:end], want_x, want_edges)[:, idx]
            pos = end
        if t.size:
            self.last = float(t[-1])
        return out


class _LogEvaluator(_Stateless):
    """Evaluation of an exact arc from its anchor logs (no replay)."""

    def __init__(self, traj: ExactTrajectory) -> None:
        self.traj = traj
        self.u_basis, self.weight_basis = traj._bases()
        self._groups: tuple[np.ndarray, np.ndarray] | None = None

    def evaluate(self, t: np.ndarray, rows: slice | np.ndarray | None = None) -> np.ndarray:
        t = np.asarray(t, float)
        tr = self.traj
        _check_span(t, 0.0, tr.horizon, slack=1e-9)
        n, m = tr.aut.n, tr.aut.m
        idx = np.arange(tr.size)[rows] if rows is not None else np.arange(tr.size)
        want_x = idx[idx < n]
        want_e = np.unique((idx[idx >= n] - n) % m) if m else np.empty(0, np.int64)
        # which of the edge states (record blocks v: 0 a, 1 theta, 2 gamma; rows a at n,
        # theta at n + m, gamma at n + 2 m) are asked for: only those are evaluated
        blocks = [(v, off) for v, off in ((2, n), (1, n + m), (0, n + 2 * m)) if np.any((idx >= off) & (idx < off + m))]
        # only the columns asked for are held (a few nodes of a large network stay small)
        cols = np.unique(idx)
        pos = np.full(tr.size, -1, dtype=np.int64)
        pos[cols] = np.arange(cols.size)
        y = np.full((t.size, cols.size), np.nan)
        nbu, nbw = self.u_basis.nb, self.weight_basis.nb
        block = max(1, 2_000_000 // max(want_x.size * nbu, want_e.size * 3 * nbw, 1))
        for lo in range(0, t.size, block):
            tb = t[lo : lo + block]
            if want_x.size:
                _, time, rec, _ = tr.node_log.arrays()
                k = tr.node_log.lookup(tb, want_x)
                s = tb[:, None] - time[k]
                r = rec[k]
                y[lo : lo + block, pos[want_x]] = r[..., NODE_X] + np.einsum(
                    "knb,knb->kn", r[..., NODE_U:], self.u_basis.integrals(s)
                )
            if want_e.size:
                _, time, rec, _ = tr.edge_log.arrays()
                k = tr.edge_log.lookup(tb, want_e)
                B = self.weight_basis.values(tb[:, None] - time[k])
                for v, off in blocks:  # record block v -> its rows of the layout
                    r = rec[k, v * nbw : (v + 1) * nbw]
                    p = pos[off + want_e]
                    keep = p >= 0
                    y[lo : lo + block, p[keep]] = np.einsum("keb,keb->ke", r, B)[:, keep]
        return y[:, pos[idx]]

    def evaluate_pairs(self, t: Any, rows: Any) -> np.ndarray:
        """:meth:`_Stateless.evaluate_pairs`; node rows from the node records directly, one
        record lookup and one closed-form evaluation per pair (``O(P log records)``)."""
        tr = self.traj
        t, rows = _pair_args(t, rows, tr.size)
        n = tr.aut.n
        if rows.size == 0 or rows.max() >= n:  # edge states: through evaluate
            return _pairs_by_chunks(self.evaluate, t, rows)
        _check_span(t, 0.0, tr.horizon, slack=1e-9)
        _, time, rec, _ = tr.node_log.arrays()
        k = tr.node_log.lookup_pairs(t, rows)
        out = np.empty(t.size)
        block = max(1, 2_000_000 // max(self.u_basis.nb, 1))
        for lo in range(0, t.size, block):
            kb = k[lo : lo + block]
            r = rec[kb]
            out[lo : lo + block] = r[:, NODE_X] + np.einsum(
                "pb,pb->p", r[:, NODE_U:], self.u_basis.integrals(t[lo : lo + block] - time[kb])
            )
        return out

    def control_stats(
        self, tg: np.ndarray, tf: np.ndarray, t_left: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`_Stateless.control_stats` from the node records: each holds the engine's
        own closed form of ``u_i`` until the node's next record, reduced per node in one
        compiled pass (:func:`hybrid_oc.closedform.log_kernels.log_square_peak`)."""
        from hybrid_oc.closedform.log_kernels import log_square_peak

        arrs = []
        for name, arr in (("tg", tg), ("tf", tf), ("t_left", t_left)):
            arr = np.ascontiguousarray(arr, dtype=float)
            if arr.ndim != 1 or np.any(np.diff(arr) < 0):
                raise ConfigError(f"`{name}` must be a sorted 1-D array of times.")
            _check_span(arr, 0.0, self.traj.horizon, slack=1e-9, name=name)
            arrs.append(arr)
        n = self.traj.aut.n
        sq, peak, peak_all = np.empty(n), np.empty(n), np.empty(n)
        log_square_peak(*arrs, *self._u_tables(), sq, peak, peak_all)
        return sq, peak, peak_all

    def _u_tables(self) -> tuple:
        """The node log as the arguments of :mod:`~hybrid_oc.closedform.log_kernels`: a
        record's row is ``[x_i at the anchor, coefficients of u_i on the u basis]``."""
        from hybrid_oc.closedform.log_kernels import rate_groups

        if self._groups is None:
            self._groups = rate_groups(self.u_basis)
        _, time, rec, offsets = self.traj.node_log.arrays()
        return (offsets, time, rec, NODE_U, *self._groups)


class ExactTrajectory:
    """Exact-engine trajectory: the closed forms in force between operations.

    Stores the automaton, ``x0``, the broadcast values per jump, the operation log
    (jumps, Remark 4 kinks, command switches) and, by default, the anchor logs of every
    re-anchoring of a node's closed form and every change of an edge's filter
    (:class:`~hybrid_oc.closedform.history.AnchorLog`). With the logs, evaluation is a
    lookup per node and edge and one vectorised closed-form evaluation,
    ``O(records + len(t) (n + m))``; without them (``ExactOptions(history=False)``, memory
    ``O(events + n + m)``) it replays the same closed forms once over the sorted times.
    """

    kind = "exact"

    def __init__(
        self,
        aut: HybridAutomaton,
        x0: np.ndarray,
        horizon: float,
        ops: np.ndarray,
        ev_nodes: np.ndarray,
        ev_x: np.ndarray,
        ev_jump: np.ndarray,
        opts: dict,
        node_log: AnchorLog | None = None,
        edge_log: AnchorLog | None = None,
    ) -> None:
        self.node_log = node_log
        self.edge_log = edge_log
        self.aut = aut
        self.x0 = np.asarray(x0, float)
        self.horizon = float(horizon)
        self.ops = np.asarray(ops, float).reshape(-1, 3)  # rows (time, kind, arg)
        self.ev_nodes = np.asarray(ev_nodes, np.int64)
        self.ev_x = np.asarray(ev_x, float)
        self.ev_jump = np.asarray(ev_jump, np.int64)
        self.opts = dict(opts)
        self.size = aut.size
        self._basis_cache: tuple[Any, Any] | None = None

    @property
    def n_steps(self) -> int:
        return int(self.ops.shape[0]) + 1

    @property
    def has_logs(self) -> bool:
        return self.node_log is not None and self.edge_log is not None

    def evaluator(self) -> _ExactEvaluator | _LogEvaluator:
        """An evaluator (increasing times across calls when it replays)."""
        return _LogEvaluator(self) if self.has_logs else _ExactEvaluator(self)

    def evaluate(self, t: np.ndarray, rows: slice | np.ndarray | None = None) -> np.ndarray:
        return self.evaluator().evaluate(t, rows)

    def evaluate_pairs(self, t: Any, rows: Any) -> np.ndarray:
        """``y[p]`` = state row ``rows[p]`` at time ``t[p]`` (``t`` sorted), shape (P,)."""
        return self.evaluator().evaluate_pairs(t, rows)

    def to_arrays(self) -> dict[str, np.ndarray]:
        out = {"traj_exact_ops": self.ops, "traj_exact_opts": np.asarray(json.dumps(self.opts))}
        if self.has_logs:
            out.update(self.node_log.to_arrays("traj_exact_node"))
            out.update(self.edge_log.to_arrays("traj_exact_edge"))
        return out

    @classmethod
    def from_arrays(cls, size: int, arrs: dict[str, np.ndarray], meta: dict[str, Any]) -> ExactTrajectory:
        """The trajectory of an arc file's ``traj_exact_*`` arrays, each checked against the
        others, the event table and the metadata (:class:`ConfigError` naming it): the
        operation log's times, kinds and arguments, and the anchor logs' items, times and
        row widths (``1 +`` the ``u`` basis size for nodes, ``3 x`` the weight basis size
        for edges, the bases built as evaluation builds them)."""
        aut = automaton_from_metadata(meta)
        n = aut.n
        tf = _t_final(meta)
        x0 = _array(arrs, "x0")
        _shape("x0", x0, (n,))
        ops = _array(arrs, "traj_exact_ops", ndim=2)
        if ops.shape[1] != 3:
            raise ConfigError(
                f"array 'traj_exact_ops' has shape {ops.shape}, expected (K, 3) (rows time, kind, arg)"
            )
        ops = np.asarray(ops, dtype=float)
        _times("traj_exact_ops[:, 0]", ops[:, 0], tf)
        kind, arg = ops[:, 1], ops[:, 2]
        bad = np.flatnonzero(~np.isin(kind, (0.0, 1.0, 2.0)))
        if bad.size:
            raise ConfigError(
                f"traj_exact_ops row {bad[0]} has kind {float(kind[bad[0]])!r}, expected 0 (jump), 1 (kink) or 2 (switch)"
            )
        bad = np.flatnonzero(~(np.isfinite(arg) & (arg == np.round(arg))))
        if bad.size:
            raise ConfigError(
                f"traj_exact_ops row {bad[0]} has argument {float(arg[bad[0]])!r}, expected an integer"
            )
        ev_time = np.asarray(_array(arrs, "ev_time", ndim=1), dtype=float)
        ev_jump = _array(arrs, "ev_jump", "int", ndim=1)
        first = (
            np.flatnonzero(np.diff(ev_jump, prepend=ev_jump[:1] - 1))
            if ev_jump.size
            else np.empty(0, np.int64)
        )
        jumps = np.flatnonzero(kind == 0)
        if jumps.size != first.size or not np.array_equal(arg[jumps], np.arange(jumps.size)):
            raise ConfigError(
                f"traj_exact_ops holds {jumps.size} jumps (arguments {arg[jumps][:5].astype(int).tolist()}...), "
                f"expected the {first.size} jumps of the event table numbered 0, 1, ..."
            )
        off = np.flatnonzero(np.abs(ops[jumps, 0] - ev_time[first]) > _slack(tf))
        if off.size:
            q = int(off[0])
            raise ConfigError(
                f"traj_exact_ops jump {q} is at t = {float(ops[jumps[q], 0])!r}, its events at {float(ev_time[first[q]])!r}"
            )
        kinks = arg[kind == 1]
        if kinks.size and (kinks.min() < 0 or kinks.max() >= n):
            raise ConfigError(
                f"traj_exact_ops holds a kink of a node outside 0..{n - 1} (got {kinks.min():g}..{kinks.max():g})"
            )
        opts = json.loads(_family_string(arrs, "traj_exact_opts"))
        if not isinstance(opts, dict):
            raise ConfigError(f"traj_exact_opts must hold a JSON object (got {opts!r:.100})")
        log_keys = [f"traj_exact_{w}_{a}" for w in ("node", "edge") for a in ("item", "time", "rows")]
        present = [k for k in log_keys if k in arrs]
        logs = {}
        self = cls(aut, x0, tf, ops, arrs["ev_node"], arrs["ev_x"], ev_jump - 1, opts)
        if present:
            missing = [k for k in log_keys if k not in arrs]
            if missing:
                raise ConfigError(f"the anchor logs are incomplete: array(s) {missing} are missing")
            u_basis, weight_basis = self._bases()
            logs = {
                "node_log": _anchor_log(arrs, "traj_exact_node", n, 1 + u_basis.nb, tf, "node",
                                        f"1 + {u_basis.nb} u-basis coefficients"),
                "edge_log": _anchor_log(arrs, "traj_exact_edge", aut.m, 3 * weight_basis.nb, tf, "edge",
                                        f"3 x {weight_basis.nb} weight-basis coefficients"),
            }  # fmt: skip
            self.node_log, self.edge_log = logs["node_log"], logs["edge_log"]
        return self

    def _bases(self) -> tuple[Any, Any]:
        """The closed-form machine's ``u`` and weight bases (built once)."""
        if self._basis_cache is None:
            opts = ExactOptions(
                **{k: v for k, v in self.opts.items() if k in ExactOptions.__dataclass_fields__}
            )
            mach = ClosedFormMachine(self.aut, self.x0, self.horizon, opts, predict=False)
            self._basis_cache = (mach.u_basis, mach.weight_basis)
        return self._basis_cache


def _anchor_log(
    arrs: dict[str, np.ndarray], prefix: str, count: int, width: int, t_final: float, what: str, why: str
) -> AnchorLog:
    """The :class:`AnchorLog` of ``{prefix}_item/_time/_rows``, checked: items in
    ``0..count-1`` in order (as saved), every item with a record at ``t = 0``, times finite,
    in ``[0, t_final]`` and sorted per item, rows of shape (records, ``width``)."""
    ki, kt, kr = f"{prefix}_item", f"{prefix}_time", f"{prefix}_rows"
    item = _array(arrs, ki, "int", ndim=1)
    time = _array(arrs, kt, ndim=1)
    rows = _array(arrs, kr)
    N = item.size
    _shape(kt, time, (N,), f" (one time per record, as {ki})")
    _shape(kr, rows, (N, width), f" ({N} records x {why})")
    if N == 0 or item.min() < 0 or item.max() >= count:
        got = f"{int(item.min())}..{int(item.max())}" if N else "no records"
        raise ConfigError(f"{ki} must hold {what}s 0..{count - 1} (got {got})")
    if np.any(np.diff(item) < 0):
        k = int(np.flatnonzero(np.diff(item) < 0)[0]) + 1
        raise ConfigError(f"{ki} is not sorted ({ki}[{k}] = {int(item[k])} after {int(item[k - 1])})")
    time = _times(kt, time, t_final, sort=False)
    back = np.flatnonzero((np.diff(item) == 0) & (np.diff(time) < 0))
    if back.size:
        k = int(back[0]) + 1
        raise ConfigError(
            f"{kt} is not sorted for {what} {int(item[k])} ({kt}[{k}] = {float(time[k])!r} after {float(time[k - 1])!r})"
        )
    starts = np.searchsorted(item, np.arange(count))
    absent = np.flatnonzero((starts >= N) | (item[np.minimum(starts, N - 1)] != np.arange(count)))
    if absent.size:
        raise ConfigError(f"{ki} has no record of {what}(s) {absent[:10].tolist()}")
    late = np.flatnonzero(time[starts] != 0.0)
    if late.size:
        i = int(late[0])
        raise ConfigError(
            f"{kt}: the first record of {what} {i} is at t = {float(time[starts[i]])!r}, expected 0"
        )
    return AnchorLog.from_arrays(
        count,
        {ki: np.asarray(item, dtype=np.int64), kt: time, kr: np.asarray(rows, dtype=float)},
        prefix,
    )


#: Trajectory classes by the ``kind`` stored in an arc file.
TRAJECTORY_KINDS: dict[str, type] = {
    "steps": StepTrajectory,
    "steps_closed_weights": ClosedWeightTrajectory,
    "grid": GridTrajectory,
    "exact": ExactTrajectory,
}
