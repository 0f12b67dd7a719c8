"""Conditioning of a hybrid arc: which events and discrete decisions round-off can flip.

An arc is *well posed* when every discrete decision it contains (which node broadcasts
when, which ``data_recording`` / ``inner_triggering`` flags hold after each jump) is
stable under state errors of the size the engine makes; otherwise an arbitrarily small
change of the data (``x0``, tolerances, the order of floating-point operations) can take
another discrete path, and the metrics of the run are then one sample of a spread (see
:mod:`hybrid_oc.sensitivity`). :func:`assess` reads only the event table, ``x0``, the
network and the law's thresholds (plus, for the near-miss and guard-margin checks, the
states at the jump instants or sample instants).

Error model (per event ``k`` of node ``i`` with broadcast value ``x_k`` and slope
``s_k = d/dt (x_i - xs_i)`` just before the jump, the conditioning of the guard
``|x_i - xs_i| = delta`` of ``outer_event_rule``):

* ``continuous``: state error ``err_k = 300 (rtol max(|x_k|, 1) + atol)``
  (:data:`CONTINUOUS_ERROR_FACTOR`). The factor is a safety margin over the measured
  global error: at the default tolerances (rtol 1e-12, atol 1e-14; the weights in closed
  form) the event times of Examples 1-2 have ``|dt| |s| <= 13.6 (rtol max(|x|, 1) + atol)``
  against the exact engine, and those of random 6-node PETC networks over 3 s up to 135
  times against an independent reference integrated at rtol 1e-14 (the exact engine
  agreed with it to 1e-12 s);
* ``exact``: ``err_k = 64 eps max(1, |x_k|)`` (a few ulp of the state scale,
  ``eps = 2.2e-16``), the closed forms being evaluated in floating point;
* ``sampled``: ``err_k = 64 eps max(1, |x_k|)`` as well (the Euler recursion is
  deterministic), but its event times are sample instants, not roots: see below;
* or a user ``state_error`` (one absolute value for all events).

Time uncertainty ``dt_k = err_k / |s_k| + t_res`` with the engine's time resolution
``t_res`` (``root_xtol``, plus 4 ulp of ``t`` for the exact engine). A *grazing* event
is ill posed (the crossing itself may not survive a perturbation): ``s_k = 0`` or not
finite (``dt_k = inf``), or, continuous and exact engines, a near-tangent crossing whose
window ``safety dt_k`` reaches back to the node's own previous broadcast (or to
``t = 0``): the linear model ``err / |s|`` has then broken down (measured: a node at
rest at its threshold, ``|s| = 1e-10``, on ex1-setc-a5 with the continuous engine).
Grazing events take no part in the near-tie search.

Checks
------
Continuous and exact engines:

* **near ties**: two events of different nodes whose uncertainty intervals
  ``[t_k - safety dt_k, t_k + safety dt_k]`` overlap, i.e.
  ``|t_a - t_b| <= safety (dt_a + dt_b)``; this includes every jump that merged two or
  more nodes (``tie_tol``: the times are equal). Which node crosses first, or whether
  both do, is then decided by round-off or by the tie rule (docs/readings.md, section
  Ties and simultaneous events). A pair is *benign* (reported, not ill posed) when the
  order cannot matter: for a static law (SETC) when the two nodes are not adjacent or
  both crossings keep their outward slope, by a relative margin ``SLOPE_RTOL``, whichever
  broadcast comes first (the weights at the jump from ``arc.weights``); for a dynamic law
  (PETC) only when the rows the jump map updates (each node and its neighbours) are
  disjoint, since counts and exclusions (Remark 2) depend on the order otherwise;
* **near misses**: at a jump instant, a neighbour of a broadcasting node that did not
  broadcast but whose guard ``|x_k - xs_k| - delta`` is within ``safety err`` of 0 (it
  rests at its threshold; the jump may turn it back or it may cross right after; a
  crossing of its own within both time windows is a near tie instead). Counted with
  the near ties. Only those nodes: a jump changes ``u_i`` of the broadcasting nodes and
  of their neighbours alone (``xs_j`` enters ``u_i`` for adjacent ``j``, the weight
  states are continuous); for any other node the jump instant is an ordinary point of
  a smooth trajectory, and a node resting at its threshold there is a no-event graze
  (:func:`_silent_grazes`).

Sampled engine (event times are the sample instants ``t_k = k Ts``; two nodes firing
at the same sample is the clock, not a tie):

* **guard margins**: an event whose guard ``|x_i(t_k) - xs_i| - delta`` at its sample
  is within ``safety err`` above 0 (it would move to the next sample), and a node whose
  guard at a sample where it did *not* fire is within ``safety err`` below 0 (it would
  fire one sample earlier). Counted as near ties (kinds ``margin_fired``,
  ``margin_unfired``).

Every engine:

* **threshold ties**: in the initial state and after each jump, the edges with
  ``|xs_m - xs_j|`` within ``tie_rtol`` (relative) of ``delta`` (``data_recording``) or
  of ``eps`` (``inner_triggering``). Broadcast values move ``xs_i`` by exactly ``delta``
  at a root, whatever the integration error, so on a ``delta`` lattice (the paper's
  ``x0``) the ties are exact up to rounding and to the lattice offsets a merged jump
  leaves (a node merged by ``tie_tol`` broadcasts up to ``|slope| tie_tol`` off its
  lattice: 5e-11 on Example 2, i.e. 5e-9 of ``delta = 0.01``). Default ``tie_rtol =
  10 THRESHOLD_RTOL = 1e-8``: on every Table 1-2 run (continuous and exact engines) all
  differences are either within 1e-8 of a threshold or farther than 1e-3 of it, so any
  value in between gives the same counts. Counts are per (jump, undirected edge), a
  persisting tie being counted after every jump (with ``tie_rtol = THRESHOLD_RTOL``
  they are 185, 328, 317 ``delta`` ties on
  ex1-petc-0.2-3, ex1-petc-0.3-18, ex2-petc-0.3-18 and 494 ``eps`` ties on the last).
  A tie is *consequential* when the two readings, "tie holds" (the engines' reading)
  and "tie violated", give a different ``R_m`` or ``A_m`` for a row ``m`` the jump map
  recomputes (broadcasting nodes and their neighbours): some edge of ``m`` ties and none
  violates the threshold clearly. For a static law (SETC) the flags do not act on the
  flow: its ties are reported but never consequential.

``well_posed`` is true when there is no near tie (of any kind above), no grazing event
and no consequential threshold tie.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hybrid_oc.errors import ConfigError, real_number

__all__ = [
    "CONTINUOUS_ERROR_FACTOR",
    "DEFAULT_SAFETY",
    "SLOPE_RTOL",
    "Conditioning",
    "assess",
    "default_state_error",
    "separated_prefix",
]


def separated_prefix(time: Any, node: Any, gap: float = 1e-9) -> int:
    """Number of leading events before the first one with an event of another node within
    ``gap`` seconds (a merged jump or a near tie); ``len(time)`` if there is none.

    The part of two engines' tables that must agree event for event, whatever the
    engines' tie rules: past it, a round-off-sized difference may change the order.
    ``time`` sorted, ``node`` the same length.

    Examples
    --------
    >>> separated_prefix(np.array([0.1, 0.2, 0.3, 0.3 + 5e-10]), np.array([0, 1, 2, 3]))
    2
    """
    t = np.asarray(time, float)
    node = np.asarray(node)
    lo = np.searchsorted(t, t - gap, side="left")
    hi = np.searchsorted(t, t + gap, side="right")
    for k in np.flatnonzero(hi - lo > 1):
        if np.any(node[lo[k] : hi[k]] != node[k]):
            return int(k)
    return int(t.size)


#: Safety factor on the continuous engine's tolerance model (see the module docstring):
#: the largest |dt| |slope| / (rtol max(|x|,1) + atol) measured against an independent
#: high-accuracy reference is 13.6 on Examples 1-2 and 135 on random 6-node PETC networks
#: over 3 s (the global error grows with the number of events), so 300 leaves a margin of 2.
CONTINUOUS_ERROR_FACTOR = 300.0
#: Default safety factor on the time uncertainties when looking for near ties.
DEFAULT_SAFETY = 10.0
_ULP_FACTOR = 64.0
_MAX_LISTED = 10
_FLAG = {"delta": "recording", "eps": "active"}


def _law_moves(law: Any) -> bool:
    """Whether the law's weights move, i.e. its recording/active flags act on the flow
    (``CouplingLaw.fastest_rate() > 0``; 0 for constant weights, SETC)."""
    return float(law.fastest_rate()) > 0.0


def _threshold_rtol() -> float:
    """The engines' ``THRESHOLD_RTOL`` (``hybrid_oc.discrete`` or, before the split,
    ``hybrid_oc.coupling``); 1e-9 if neither defines it."""
    for mod in ("hybrid_oc.discrete", "hybrid_oc.coupling"):
        try:
            value = getattr(importlib.import_module(mod), "THRESHOLD_RTOL", None)
        except ImportError:
            continue
        if value is not None:
            return float(value)
    return 1e-9


# --------------------------------------------------------------------------- result
@dataclass(frozen=True, eq=False)
class Conditioning:
    """Conditioning report of one arc (see :func:`assess`).

    Attributes
    ----------
    engine : str
        Engine of the arc.
    n_events : int
        Events examined.
    well_posed : bool
        No near tie, no grazing event, no consequential threshold tie.
    first_ill_posed_event : int or None
        Index into the event table of the first event whose time or effect is ambiguous
        (a tie in the initial state gives 0; a doubt after the last event, such as a graze
        without an event, the last event, or 0 in a run without events); ``None`` when
        well posed.
    first_ill_posed_time : float or None
        Its time (0.0 for a tie in the initial state).
    first_ill_posed_reason : str or None
        ``"near_tie"``, ``"merged"``, ``"near_miss"``, ``"margin_fired"``,
        ``"margin_unfired"``, ``"grazing"`` or ``"threshold_tie"``.
    dt : ndarray, shape (K,)
        Per-event time uncertainty [s] (``inf`` for grazing events).
    state_error : ndarray, shape (K,)
        Per-event state error used.
    error_model : str
        How ``state_error`` was obtained.
    safety : float
        Safety factor on ``dt``.
    tie_rtol : float
        Relative tolerance of the threshold ties.
    near_ties : int
        Near ties of every kind (pairs of events, near misses, guard margins).
    near_tie_kinds : dict
        Count per kind.
    near_tie_list : tuple of dict
        The first few near ties (time, kind, nodes, events, gap, allowance).
    grazing : int
        Events with zero (or non-finite) slope, crossings whose existence is below the
        state error, and grazes that produced no event.
    grazing_list : tuple of dict
        The first few (``"event": None`` and the ``gap`` to ``delta`` for a graze without
        an event).
    threshold_ties : dict
        ``{"delta": count, "eps": count, ...}`` (directed edges with a tie right after a
        jump that changed them) and ``"consequential_delta"`` / ``"consequential_eps"``
        (node flags decided by a tie).
    threshold_tie_list : tuple of dict
        The first few consequential ties (or plain ties when none is consequential).
    law_dynamic : bool
        Whether the law's flags act on the flow (PETC).
    min_abs_slope : float
        Smallest ``|slope|`` over the events (``nan`` without events).
    max_dt : float
        Largest finite ``dt`` (``nan`` without events).
    notes : tuple of str
        Checks skipped or approximated.
    """

    engine: str
    n_events: int
    well_posed: bool
    first_ill_posed_event: int | None
    first_ill_posed_time: float | None
    first_ill_posed_reason: str | None
    dt: np.ndarray = field(repr=False)
    state_error: np.ndarray = field(repr=False)
    error_model: str = ""
    safety: float = DEFAULT_SAFETY
    tie_rtol: float = 1e-8
    near_ties: int = 0
    near_tie_kinds: dict = field(default_factory=dict)
    near_tie_list: tuple = ()
    grazing: int = 0
    grazing_list: tuple = ()
    threshold_ties: dict = field(default_factory=dict)
    threshold_tie_list: tuple = ()
    law_dynamic: bool = False
    min_abs_slope: float = math.nan
    max_dt: float = math.nan
    notes: tuple = ()

    # ------------------------------------------------------------------ summaries
    @property
    def n_threshold_ties(self) -> int:
        """Threshold ties over every threshold (plain count, consequential or not)."""
        return int(sum(v for k, v in self.threshold_ties.items() if not k.startswith("consequential")))

    @property
    def n_consequential(self) -> int:
        """Node flags decided by a threshold tie."""
        return int(sum(v for k, v in self.threshold_ties.items() if k.startswith("consequential")))

    def verdict(self) -> str:
        """One line, e.g. ``"well posed: 373 events, smallest |slope| 0.05, max dt 2e-08 s"``."""
        slope = "n/a" if math.isnan(self.min_abs_slope) else f"{self.min_abs_slope:.3g}"
        if self.well_posed:
            ties = ""
            if self.n_threshold_ties:
                ties = f", {self.n_threshold_ties} inert threshold ties"
            return (
                f"well posed: {self.n_events} events, smallest |slope| {slope}, "
                f"max dt {self.max_dt:.2g} s{ties}"
            )
        split = " / ".join(f"{k} {v}" for k, v in self.threshold_ties.items() if not k.startswith("cons"))
        return (
            f"ill posed from event {self.first_ill_posed_event} "
            f"(t = {self.first_ill_posed_time:.6g} s, {self.first_ill_posed_reason}): "
            f"{self.n_threshold_ties} threshold ties ({split or 'none'}; "
            f"{self.n_consequential} decide a flag), {self.near_ties} near ties, "
            f"{self.grazing} grazing"
        )

    def format_table(self) -> str:
        """A multi-line table (for ``hybrid-oc verify``)."""
        kinds = ", ".join(f"{k} {v}" for k, v in self.near_tie_kinds.items() if v) or "none"
        ties = ", ".join(f"{k} {v}" for k, v in self.threshold_ties.items()) or "none"
        rows = [
            ("engine / error model", f"{self.engine}: {self.error_model}"),
            ("events", f"{self.n_events}"),
            ("smallest |slope|", f"{self.min_abs_slope:.4g}"),
            ("largest time uncertainty", f"{self.max_dt:.3g} s"),
            (f"near ties (safety {self.safety:g})", f"{self.near_ties}  ({kinds})"),
            ("grazing events", f"{self.grazing}"),
            (f"threshold ties (rtol {self.tie_rtol:.2g})", ties),
            ("first ill-posed event", "-" if self.well_posed else
             f"{self.first_ill_posed_event} at t = {self.first_ill_posed_time:.10g} s "
             f"({self.first_ill_posed_reason})"),
        ]  # fmt: skip
        for tie in self.near_tie_list[:3]:
            rows.append(("  near tie", _fmt_item(tie)))
        for tie in self.threshold_tie_list[:3]:
            rows.append(("  threshold tie", _fmt_item(tie)))
        for note in self.notes:
            rows.append(("  note", note))
        width = max(len(r[0]) for r in rows)
        lines = ["conditioning"] + [f"  {k:<{width}}  {v}" for k, v in rows]
        lines.append(f"  verdict: {self.verdict()}")
        return "\n".join(lines)

    # ------------------------------------------------------------------ JSON
    def to_dict(self, *, per_event: bool = False) -> dict[str, Any]:
        """JSON-ready dict: ``well_posed``, ``first_ill_posed_event``,
        ``first_ill_posed_time``, ``near_ties``, ``threshold_ties`` at the top level, then
        ``verdict`` and ``details`` (``per_event=True`` adds the ``dt`` list)."""
        details: dict[str, Any] = {
            "engine": self.engine,
            "n_events": self.n_events,
            "first_ill_posed_reason": self.first_ill_posed_reason,
            "error_model": self.error_model,
            "safety": self.safety,
            "tie_rtol": self.tie_rtol,
            "grazing": {"count": self.grazing, "first": list(self.grazing_list)},
            "law_dynamic": self.law_dynamic,
            "min_abs_slope": _num(self.min_abs_slope),
            "max_dt": _num(self.max_dt),
            "notes": list(self.notes),
        }
        if per_event:
            details["dt"] = [_num(v) for v in self.dt.tolist()]
            details["state_error"] = self.state_error.tolist()
        return {
            "well_posed": bool(self.well_posed),
            "first_ill_posed_event": self.first_ill_posed_event,
            "first_ill_posed_time": self.first_ill_posed_time,
            "near_ties": {"count": self.near_ties, **self.near_tie_kinds, "first": list(self.near_tie_list)},
            "threshold_ties": {
                "count": self.n_threshold_ties,
                **self.threshold_ties,
                "first": list(self.threshold_tie_list),
            },
            "verdict": self.verdict(),
            "details": details,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Conditioning:
        """Inverse of :meth:`to_dict` (``dt`` and ``state_error`` empty unless stored)."""
        try:
            det = d["details"]
            nt = dict(d["near_ties"])
            tt = dict(d["threshold_ties"])
        except (KeyError, TypeError) as exc:
            raise ConfigError(f"`conditioning` dict lacks field {exc} (got keys {sorted(d)}).") from None
        near_list = tuple(nt.pop("first", ()))
        near_count = int(nt.pop("count", 0))
        tie_list = tuple(tt.pop("first", ()))
        tt.pop("count", None)
        return cls(
            engine=det["engine"],
            n_events=int(det["n_events"]),
            well_posed=bool(d["well_posed"]),
            first_ill_posed_event=d["first_ill_posed_event"],
            first_ill_posed_time=d["first_ill_posed_time"],
            first_ill_posed_reason=det.get("first_ill_posed_reason"),
            dt=np.asarray([math.inf if v is None else v for v in det.get("dt", [])], float),
            state_error=np.asarray(det.get("state_error", []), float),
            error_model=det.get("error_model", ""),
            safety=float(det.get("safety", DEFAULT_SAFETY)),
            tie_rtol=float(det.get("tie_rtol", 10 * _threshold_rtol())),
            near_ties=near_count,
            near_tie_kinds={k: int(v) for k, v in nt.items()},
            near_tie_list=near_list,
            grazing=int(det.get("grazing", {}).get("count", 0)),
            grazing_list=tuple(det.get("grazing", {}).get("first", ())),
            threshold_ties={k: int(v) for k, v in tt.items()},
            threshold_tie_list=tie_list,
            law_dynamic=bool(det.get("law_dynamic", False)),
            min_abs_slope=_unnum(det.get("min_abs_slope")),
            max_dt=_unnum(det.get("max_dt")),
            notes=tuple(det.get("notes", ())),
        )


def _num(v: float) -> float | None:
    """JSON has no nan/inf: ``None`` for them."""
    return float(v) if math.isfinite(v) else None


def _unnum(v: Any) -> float:
    return math.nan if v is None else float(v)


def _fmt_item(d: dict[str, Any]) -> str:
    parts = []
    for k, v in d.items():
        parts.append(f"{k}={v:.10g}" if isinstance(v, float) else f"{k}={v}")
    return ", ".join(parts)


# --------------------------------------------------------------------------- error model
def default_state_error(engine: str, options: dict[str, Any], x: np.ndarray) -> tuple[np.ndarray, float, str]:
    """State error per event, time resolution and a description, from the engine options.

    Parameters
    ----------
    engine : {"continuous", "exact", "sampled", "precise"}
        Engine name.
    options : dict
        Engine options in force (``arc.options``).
    x : ndarray, shape (K,)
        Broadcast values of the events.

    Returns
    -------
    err : ndarray, shape (K,)
        State error of each event (module docstring, "Error model").
    t_res : float
        Time resolution added to every ``dt`` (``root_xtol``; 0 for ``sampled``).
    model : str
        Human-readable description.

    Raises
    ------
    ConfigError
        For an engine without an error model (pass ``state_error`` to :func:`assess`).
    """
    scale = np.maximum(np.abs(np.asarray(x, float)), 1.0)
    feps = float(np.finfo(float).eps)
    if engine == "continuous":
        rtol = float(options.get("rtol", 1e-10))
        atol = float(options.get("atol", 1e-12))
        err = CONTINUOUS_ERROR_FACTOR * (rtol * scale + atol)
        t_res = float(options.get("root_xtol", 1e-14))
        model = f"{CONTINUOUS_ERROR_FACTOR:g} (rtol max(|x|,1) + atol), rtol={rtol:g}, atol={atol:g}"
        return err, t_res, model
    if engine in ("exact", "sampled"):
        err = _ULP_FACTOR * feps * scale
        t_res = float(options.get("root_xtol", 1e-15)) if engine == "exact" else 0.0
        return err, t_res, f"{_ULP_FACTOR:g} eps max(|x|,1)"
    if engine == "precise":
        digits = int(options.get("digits", 50))
        err = 10.0 ** (-(digits - 10)) * scale
        return err, 0.0, f"10^-(digits-10) max(|x|,1), digits={digits} (mpmath)"
    raise ConfigError(
        f"`arc.engine` {engine!r} has no default state-error model; pass `state_error` to assess()."
    )


# --------------------------------------------------------------------------- assess
def assess(
    arc: Any,
    *,
    safety: float = DEFAULT_SAFETY,
    state_error: float | None = None,
    tie_rtol: float | None = None,
    near_misses: bool = True,
    max_listed: int = _MAX_LISTED,
) -> Conditioning:
    """Assess the conditioning of ``arc`` (module docstring for the model and the checks).

    Parameters
    ----------
    arc : HybridArc
        A simulated arc (any engine).
    safety : float
        Factor on the time uncertainties (``> 0``): events of different nodes closer
        than ``safety (dt_a + dt_b)`` are a near tie; guards within ``safety err`` of
        0 are near misses / guard-margin ties.
    state_error : float, optional
        Absolute state error of every event (``> 0``); default from the engine and its
        options (:func:`default_state_error`).
    tie_rtol : float, optional
        Relative tolerance of the threshold ties (``>= 0``); default
        ``10 * THRESHOLD_RTOL`` (1e-8).
    near_misses : bool
        Check the guards of the nodes that did not broadcast: the neighbours of each
        jump's broadcasting nodes at the jump instant, ``O(events degree)`` state
        values, and scan for grazes that produced no event (continuous/exact); every
        node at every sample, ``O(samples n)`` (sampled). Needs the arc's trajectory.
    max_listed : int
        How many near ties / threshold ties / grazing events to list.

    Returns
    -------
    Conditioning

    Raises
    ------
    ConfigError
        For a bad ``safety``, ``state_error``, ``tie_rtol`` or ``max_listed``.

    Examples
    --------
    >>> import hybrid_oc as hoc
    >>> cond = assess(hoc.simulate("ex1-setc-a1", engine="exact", horizon=5.0))
    >>> cond.well_posed, cond.first_ill_posed_event
    (True, None)
    """
    safety = real_number("safety", safety, positive=True)
    if tie_rtol is None:
        tie_rtol = 10.0 * _threshold_rtol()
    tie_rtol = real_number("tie_rtol", tie_rtol)
    if tie_rtol < 0:
        raise ConfigError(f"`tie_rtol` must be >= 0 (got {tie_rtol!r}).")
    if isinstance(max_listed, bool) or not isinstance(max_listed, int) or max_listed < 0:
        raise ConfigError(f"`max_listed` must be an integer >= 0 (got {max_listed!r}).")
    ev = arc.events
    K = len(ev)
    t, node, jump = np.asarray(ev.time, float), np.asarray(ev.node, np.int64), np.asarray(ev.jump, np.int64)
    slope, xb = np.asarray(ev.slope, float), np.asarray(ev.x, float)
    engine = str(arc.engine)
    options = dict(arc.options or {})
    if state_error is None:
        err, t_res, model = default_state_error(engine, options, xb)

        def err_fn(x: np.ndarray) -> np.ndarray:
            return default_state_error(engine, options, x)[0]

    else:
        v = real_number("state_error", state_error, positive=True)
        err = np.full(K, v)
        t_res = float(options.get("root_xtol", 0.0)) if engine != "sampled" else 0.0
        model = f"user state_error {v:g}"

        def err_fn(x: np.ndarray) -> np.ndarray:
            return np.full(np.shape(x), v)

    if engine == "exact" and K:
        t_res = t_res + 4.0 * np.spacing(np.abs(t))
    abs_s = np.abs(slope)
    grazing_mask = ~(abs_s > 0) | ~np.isfinite(slope)
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = np.where(grazing_mask, math.inf, err / np.where(grazing_mask, 1.0, abs_s) + t_res)
    dt = np.asarray(dt, float)
    # near-tangent crossings: the uncertainty window reaches back to the node's own
    # previous broadcast (or t = 0), where the linear error model no longer holds
    notes: list[str] = []
    if K and engine != "sampled":
        grazing_mask = grazing_mask | (safety * dt >= _own_gap(t, node))
        # near-tangent crossings the trajectory turns back from: gone under a state error
        # above the overshoot s^2 / (2 |e''|), and their time uncertain by sqrt(2 err / |e''|)
        curved, dt_curve = _curvature_grazes(arc, t, node, slope, err, safety, grazing_mask, notes)
        grazing_mask = grazing_mask | curved
        dt = np.maximum(dt, dt_curve)
    flags: list[tuple[int, float, str]] = []  # (event index, time, reason)
    n_silent = 0  # grazes that produced no event (_silent_grazes)

    # ---- grazing
    g_idx = np.flatnonzero(grazing_mask)
    grazing_list = tuple(
        {"event": int(k), "time": float(t[k]), "node": int(node[k]), "slope": float(slope[k])}
        for k in g_idx[:max_listed]
    )
    if g_idx.size:
        flags.append((int(g_idx[0]), float(t[g_idx[0]]), "grazing"))

    # ---- near ties
    kinds: dict[str, int] = {}
    near_list: list[dict[str, Any]] = []
    if engine == "sampled":
        _sampled_margins(
            arc, t, node, xb, err, err_fn, safety, near_misses, kinds, near_list, flags, notes, max_listed
        )
    else:
        _pair_ties(arc, t, node, jump, xb, dt, grazing_mask, safety, kinds, near_list, flags, notes, max_listed)
        if near_misses:
            _near_misses(
                arc, t, node, jump, xb, dt, err_fn, safety, kinds, near_list, flags, notes, max_listed
            )
            silent = _silent_grazes(arc, t, node, xb, err_fn, safety, notes)
            if silent:
                first = min(silent, key=lambda d: d["time"])
                # the events from there on are uncertain (one more may have existed)
                # as margin_unfired: a doubt after the last event points at the last event
                flags.append((min(int(np.searchsorted(t, first["time"])), max(K - 1, 0)), first["time"], "grazing"))
                grazing_list = tuple(sorted([*grazing_list, *silent], key=lambda d: d["time"]))[:max_listed]
                n_silent = len(silent)
    near_list.sort(key=lambda d: d["time"])

    # ---- threshold ties
    thresholds = dict(arc.law.thresholds(arc.delta))
    dynamic = _law_moves(arc.law)
    tie_counts, tie_list, tie_first = _threshold_ties(
        arc, t, node, jump, xb, thresholds, tie_rtol, dynamic, max_listed
    )
    if tie_first is not None:
        flags.append(tie_first)
    if not dynamic and any(v for k, v in tie_counts.items() if not k.startswith("consequential")):
        notes.append("static law: recording/active flags do not act on the flow, threshold ties are inert")

    if flags:
        first = min(flags, key=lambda f: (f[0], f[1]))
        fe, ft, fr = first
    else:
        fe, ft, fr = None, None, None
    finite = dt[np.isfinite(dt)]
    return Conditioning(
        engine=engine,
        n_events=K,
        well_posed=not flags,
        first_ill_posed_event=fe,
        first_ill_posed_time=ft,
        first_ill_posed_reason=fr,
        dt=dt,
        state_error=np.asarray(err, float),
        error_model=model,
        safety=safety,
        tie_rtol=tie_rtol,
        near_ties=int(sum(v for k, v in kinds.items() if k not in _NOT_ILL_POSED)),
        near_tie_kinds=kinds,
        near_tie_list=tuple(near_list[:max_listed]),
        grazing=int(g_idx.size) + n_silent,
        grazing_list=grazing_list,
        threshold_ties=tie_counts,
        threshold_tie_list=tuple(tie_list),
        law_dynamic=dynamic,
        min_abs_slope=float(abs_s.min()) if K else math.nan,
        max_dt=float(finite.max()) if finite.size else math.nan,
        notes=tuple(notes),
    )


# --------------------------------------------------------------------------- near ties
#: Relative margin by which a crossing's slope must keep its outward sign when the other
#: node of a near tie broadcasts first (static laws), see :func:`_pair_ties`.
SLOPE_RTOL = 1e-6


def _xs_before_event(node: np.ndarray, xb: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """``xs`` of each event's node just before the event (previous broadcast or ``x0``)."""
    K = node.size
    out = np.empty(K)
    if K == 0:
        return out
    order = np.argsort(node, kind="stable")
    sn = node[order]
    first = np.r_[True, sn[1:] != sn[:-1]]
    out[order] = np.where(first, x0[sn], np.r_[0.0, xb[order][:-1]])
    return out


def _edge_index(network: Any, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Directed edge ``i -> j`` in CSR order, ``-1`` when ``i`` and ``j`` are not adjacent."""
    n = network.n
    keys = np.asarray(network.src, np.int64) * n + np.asarray(network.dst, np.int64)  # sorted (CSR)
    q = np.asarray(i, np.int64) * n + np.asarray(j, np.int64)
    pos = np.minimum(np.searchsorted(keys, q), keys.size - 1)
    return np.where(keys[pos] == q, pos, -1)


#: Pair kinds that are counted but are not near ties.
_NOT_ILL_POSED = ("benign", "cascade", "unclassified")  # unclassified: a flag and a note instead


def _pair_ties(arc, t, node, jump, xb, dt, grazing, safety, kinds, near_list, flags, notes, max_listed) -> None:
    """Pairs of events of different nodes with overlapping uncertainty intervals.

    A pair at one instant in two jumps under a broadcast rule other than the paper's is a
    *cascade*: the later node fires because the earlier broadcast moved its threshold
    (the relative rule reads its neighbours' broadcasts), so the order is caused, not a
    coincidence; it is counted as ``cascade`` and is not a near tie.

    A pair ``(a, b)``, ``a`` first, is *benign* (the other order, or the simultaneous
    reading, reaches the same state) when

    * the law is static (SETC, the flags do not act) and either ``a`` and ``b`` are not
      adjacent (neither broadcast changes the other's slope) or both crossings keep their
      outward direction when the other node's broadcast comes first:
      ``D_b (s_b -/+ a_ba D_a) > SLOPE_RTOL |D_b| (|s_b| + |a_ba D_a|)`` with
      ``D = x - xs`` the broadcast step (``+`` for the node whose recorded slope
      predates the other broadcast, ``-`` for the one whose recorded slope includes it);
    * the law is dynamic (PETC) and the rows the jump map updates for ``a``
      (``a`` and its neighbours) and for ``b`` are disjoint: the two jump maps commute.
      Otherwise counts and exclusions (Remark 2) depend on the order, and the tie is
      ill posed.
    """
    for k in ("near_tie", "merged", "benign", "cascade"):
        kinds.setdefault(k, 0)
    ok = np.flatnonzero(~grazing)
    if ok.size < 2:
        return
    r = safety * dt[ok]
    lo, hi = t[ok] - r, t[ok] + r
    order = np.argsort(lo, kind="stable")
    L, R = lo[order], hi[order]
    idx = ok[order]  # event indices in L order
    end = np.searchsorted(L, R, side="right")  # overlapping partners q in (p, end[p])
    cnt = end - np.arange(L.size) - 1
    total = int(cnt.sum())
    if total == 0:
        return
    cut = L.size
    if total > _PAIR_LIMIT:  # (a jump that merges J nodes has J^2 / 2 pairs) the earliest only
        cut = int(np.searchsorted(np.cumsum(cnt), _PAIR_LIMIT, side="right"))
        cnt = cnt[:cut]
        later = float(L[cut])  # every pair left out has both windows starting at or after it
        notes.append(
            f"near ties: {total} overlapping pairs of windows; the {int(cnt.sum())} whose windows start "
            f"before t = {later:.6g} s are classified, the rest counted as unclassified (not well posed "
            "from there on)"
        )
        kinds["unclassified"] = total - int(cnt.sum())
        # the pairs left out may hold the first ill-posed one: from their earliest event
        # on (events are in time order: the lowest index)
        k_cut = int(idx[cut:].min())
        flags.append((k_cut, float(t[k_cut]), "near_tie"))
    p = np.repeat(np.arange(cnt.size), cnt)
    q = _ranges(cnt) + p + 1
    a, b = idx[p], idx[q]
    diff = node[a] != node[b]
    a, b = np.minimum(a[diff], b[diff]), np.maximum(a[diff], b[diff])
    if a.size == 0:
        return
    o = np.lexsort((b, a))
    a, b = a[o], b[o]
    net = arc.network
    na, nb = node[a], node[b]
    e_ab = _edge_index(net, na, nb)
    adjacent = e_ab >= 0
    if _law_moves(arc.law):
        # rows of the jump map of a and of b (each node and its neighbours) intersect:
        # adjacent, or a common neighbour: the neighbours of the endpoint of lower degree
        # looked up among the other's edges, O(pairs x min degree)
        indptr, dst = np.asarray(net.indptr), np.asarray(net.dst)
        deg = np.diff(indptr)
        low = np.where(deg[na] <= deg[nb], na, nb)
        other = np.where(deg[na] <= deg[nb], nb, na)
        cnt = deg[low]
        nbr = dst[np.repeat(indptr[low], cnt) + _ranges(cnt)]
        hit = _edge_index(net, nbr, np.repeat(other, cnt)) >= 0
        shared = np.zeros(na.size, bool)
        if hit.size:
            shared[np.repeat(np.arange(na.size), cnt)[hit]] = True
        benign = ~adjacent & ~shared
    else:
        benign = ~adjacent
        sel = np.flatnonzero(adjacent)
        if sel.size:
            x0 = np.asarray(arc.x0, float)
            step = xb - _xs_before_event(node, xb, x0)  # D = x - xs at each event
            e_ba = _edge_index(net, nb[sel], na[sel])
            tq, inv = np.unique(t[a[sel]], return_inverse=True)
            if arc.trajectory is None:  # store=False: a static law's weights never leave their start
                aut = arc.automaton
                w = np.broadcast_to(aut.weights(aut.initial_state(arc.x0)[0]), (tq.size, net.m))
            else:
                w = np.atleast_2d(arc.weights(tq))
            w_ab, w_ba = w[inv, e_ab[sel]], w[inv, e_ba]
            sa, sb = arc.events.slope[a[sel]], arc.events.slope[b[sel]]
            da, db = step[a[sel]], step[b[sel]]
            same = jump[a[sel]] == jump[b[sel]]
            sa_alt = sa + w_ab * db  # a after b's broadcast
            sb_alt = np.where(same, sb + w_ba * da, sb - w_ba * da)  # b before / after a's
            keep_a = da * sa_alt > SLOPE_RTOL * np.abs(da) * (np.abs(sa) + np.abs(w_ab * db))
            keep_b = db * sb_alt > SLOPE_RTOL * np.abs(db) * (np.abs(sb) + np.abs(w_ba * da))
            benign[sel] = keep_a & keep_b
    merged = jump[a] == jump[b]
    cascade = np.zeros(a.size, dtype=bool)
    if not arc.automaton.constant_trigger:
        cascade = (t[a] == t[b]) & ~merged
    benign &= ~cascade
    bad = ~benign & ~cascade
    kinds["cascade"] = int(cascade.sum())
    kinds["benign"] = int(benign.sum())
    kinds["merged"] = int((bad & merged).sum())
    kinds["near_tie"] = int((bad & ~merged).sum())
    ill = np.flatnonzero(bad)
    if ill.size:
        k0 = ill[0]
        flags.append((int(a[k0]), float(t[a[k0]]), "merged" if merged[k0] else "near_tie"))
    for k in ill[:max_listed]:
        x, y = int(a[k]), int(b[k])
        near_list.append({
            "kind": "merged" if merged[k] else "near_tie",
            "time": float(t[x]),
            "events": [x, y],
            "nodes": [int(node[x]), int(node[y])],
            "adjacent": bool(adjacent[k]),
            "gap": float(abs(t[y] - t[x])),
            "allowance": float(safety * (dt[x] + dt[y])),
        })  # fmt: skip


#: Most pairs of overlapping time windows :func:`_pair_ties` classifies (the earliest; a
#: note says how many were left out). About 100 bytes and 1 us each.
_PAIR_LIMIT = 4_000_000

#: Most state values (events x (n + 3 m)) :func:`_curvature_grazes` evaluates.
_CURVATURE_BUDGET = 20_000_000
#: A generous bound on ``|e''|`` [state / s^2] that decides which crossings are slow enough
#: to graze: only ``|s| <= sqrt(2 CURVATURE_SCALE safety err)`` can (for the exact engine
#: ``|s| <~ 5e-4``, for the continuous one ``<~ 0.08``); the paper's loops have
#: ``|e''| <~ 1e3``.
CURVATURE_SCALE = 1e6


def _curvature_grazes(
    arc: Any,
    t: np.ndarray,
    node: np.ndarray,
    slope: np.ndarray,
    err: np.ndarray,
    safety: float,
    grazing: np.ndarray,
    notes: list[str],
) -> tuple[np.ndarray, np.ndarray]:
    """Crossings whose existence is below the state error, and their time uncertainty.

    At a crossing ``e = x_i - xs_i`` leaves ``[-delta, delta]`` with slope ``s = u_i``;
    if its curvature ``e'' = u_i'`` turns it back, ``|e|`` exceeds ``delta`` by at most
    ``s^2 / (2 |e''|)``. When ``safety * err`` reaches that overshoot, a state error of
    the engine's size can remove the crossing (or add one): the event is grazing. Its
    time is then uncertain by ``sqrt(2 err / |e''|)``, not only ``err / |s|``.
    ``e''`` is the left difference of ``u_i`` over ``h`` inside the event's own flow
    segment. Only crossings slow enough to graze under :data:`CURVATURE_SCALE` are
    examined, by decreasing ``err / |s|``, up to :data:`_CURVATURE_BUDGET` evaluated
    values (a note says when the budget cut the list).
    """
    K = t.size
    mask = np.zeros(K, dtype=bool)
    dt = np.zeros(K)
    n, m = int(arc.network.n), int(arc.network.m)
    with np.errstate(invalid="ignore"):
        slow = np.abs(slope) <= np.sqrt(2.0 * CURVATURE_SCALE * safety * err)
    ok = np.isfinite(slope) & (np.abs(slope) > 0) & ~grazing & np.isfinite(err) & slow
    cand = np.flatnonzero(ok)
    if cand.size == 0 or arc.trajectory is None:
        return mask, dt
    cap = max(16, _CURVATURE_BUDGET // (n + 3 * m))
    if cand.size > cap:
        notes.append(f"curvature check of slow crossings limited to the {cap} slowest of {cand.size}")
        cand = cand[np.argsort(-(err[cand] / np.abs(slope[cand])), kind="stable")[:cap]]
    jt = np.unique(np.asarray(arc.jump_times, float))
    tk = t[cand]
    pos = np.searchsorted(jt, tk, side="left")
    prev = np.where(pos > 0, jt[np.maximum(pos - 1, 0)], 0.0)
    h = np.minimum(1e-6 * np.maximum(1.0, tk), 0.25 * (tk - prev))
    keep = h > 0
    cand, tk, h = cand[keep], tk[keep], h[keep]
    if cand.size == 0:
        return mask, dt
    order = np.argsort(tk, kind="stable")  # arcs evaluate sorted times in one pass
    cand, tk, h = cand[order], tk[order], h[order]
    back = tk - h
    border = np.argsort(back, kind="stable")
    with np.errstate(all="ignore"):
        u_left = arc.u_left(tk)[np.arange(cand.size), node[cand]]
        u_back = np.empty(cand.size)
        u_back[border] = arc.u(back[border])[np.arange(cand.size), node[cand][border]]
    s = slope[cand]
    curv = (u_left - u_back) / h
    inward = np.isfinite(curv) & (np.sign(curv) == -np.sign(s)) & (curv != 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        overshoot = np.where(inward, s * s / (2.0 * np.abs(curv)), np.inf)
        window = np.where(inward, np.sqrt(2.0 * err[cand] / np.abs(curv)), 0.0)
    mask[cand] = safety * err[cand] >= overshoot
    dt[cand] = np.where(mask[cand], window, 0.0)
    return mask, dt


def _own_gap(t: np.ndarray, node: np.ndarray) -> np.ndarray:
    """Time since the same node's previous event (since 0 for its first)."""
    out = np.empty(t.size)
    order = np.argsort(node, kind="stable")
    sn, st = node[order], t[order]
    first = np.r_[True, sn[1:] != sn[:-1]]
    out[order] = np.where(first, st, st - np.r_[0.0, st[:-1]])
    return out


def _jump_bounds(jump: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and one-past-last event index of every jump (events are grouped by jump)."""
    if jump.size == 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    starts = np.flatnonzero(np.diff(jump, prepend=jump[0] - 1) != 0)
    ends = np.append(starts[1:], jump.size)
    return starts, ends


def _xs_left(
    t_query: np.ndarray, t: np.ndarray, node: np.ndarray, xb: np.ndarray, x0: np.ndarray
) -> np.ndarray:
    """``xs(t^-)`` (broadcasts strictly before ``t_query``), shape (Q, n)."""
    return _Broadcasts(t, node, xb, x0).left(t_query)


class _Broadcasts:
    """Each node's broadcast times and values, grouped once (``O(K log K)``)."""

    def __init__(self, t: np.ndarray, node: np.ndarray, xb: np.ndarray, x0: np.ndarray) -> None:
        n = x0.size
        order = np.argsort(node, kind="stable")  # by node, in time order within a node
        bounds = np.concatenate([[0], np.cumsum(np.bincount(node, minlength=n))])
        self.times = [t[order[bounds[i] : bounds[i + 1]]] for i in range(n)]
        self.values = [xb[order[bounds[i] : bounds[i + 1]]] for i in range(n)]
        self.x0 = x0

    def left_node(self, i: int, t_query: np.ndarray) -> np.ndarray:
        """``xs_i(t^-)`` at ``t_query``."""
        ti, vi = self.times[i], self.values[i]
        if vi.size == 0:
            return np.full(np.shape(t_query), self.x0[i])
        k = np.searchsorted(ti, t_query, side="left") - 1
        return np.where(k >= 0, vi[np.maximum(k, 0)], self.x0[i])

    def left(self, t_query: np.ndarray) -> np.ndarray:
        """``xs(t^-)`` at ``t_query``, shape (Q, n)."""
        out = np.empty((t_query.size, self.x0.size))
        for i in range(self.x0.size):
            out[:, i] = self.left_node(i, t_query)
        return out


_DENSE_LIMIT = 50_000_000  # values of x evaluated for the near-miss / margin checks


#: Grid step of the scan for grazes that produced no event [s] (each candidate refined).
GRAZE_SCAN_DT = 1e-3
#: Most state values (samples x n) that scan evaluates (about 0.2-0.5 s of arc evaluation);
#: beyond it the step grows (and a note says so).
GRAZE_SCAN_BUDGET = 300_000
#: Most candidate maxima refined by a bounded maximisation (each about 30 evaluations of
#: one node's state).
MAX_GRAZE_REFINEMENTS = 64


def _silent_grazes(arc: Any, t: np.ndarray, node: np.ndarray, xb: np.ndarray, err_fn: Any, safety: float,
                   notes: list[str]) -> list[dict[str, Any]]:  # fmt: skip
    """Near-grazes that produced no event: local maxima of ``|x_i - xs_i|`` between two
    broadcasts of node ``i`` that stay within ``safety err`` of ``delta`` (an error of the
    engine's size could have made them a crossing), or exceed it (a crossing the engine
    missed). ``|x_i - xs_i|`` is scanned on a grid of :data:`GRAZE_SCAN_DT` (coarser when
    ``n x samples`` exceeds :data:`GRAZE_SCAN_BUDGET`) and every grid maximum that could come within
    the margin (its second difference added), the :data:`MAX_GRAZE_REFINEMENTS` highest
    first, is refined by a bounded maximisation of the node's own dense state."""
    T = float(arc.t_final)
    n = int(arc.network.n)
    delta = float(arc.delta)
    if not T > 0 or n == 0:
        return []
    want = int(math.ceil(T / GRAZE_SCAN_DT)) + 1
    pts = int(min(want, max(3, GRAZE_SCAN_BUDGET // max(n, 1))))
    if pts < want:
        notes.append(f"no-event graze scan at a step of {T / (pts - 1):.3g} s ({n} nodes)")
    if arc.trajectory is None:  # store=False: nothing to scan
        return []
    grid = np.linspace(0.0, T, pts)
    bc = _Broadcasts(t, node, xb, np.asarray(arc.x0, float))
    own = np.stack([np.searchsorted(ti, grid, side="right") for ti in bc.times], axis=1)
    chunk = max(8, 2_000_000 // max(n, 1))
    cands: list[tuple[int, int]] = []  # (grid row, node)
    for lo in range(1, pts - 1, chunk):
        a, b = lo - 1, min(pts, lo + chunk + 1)
        tq = grid[a:b]
        with np.errstate(all="ignore"):
            x = np.atleast_2d(arc.x(tq))
            e = np.abs(x - bc.left(tq))
            err = err_fn(x)
        mid = e[1:-1]
        second = np.abs(e[:-2] - 2.0 * mid + e[2:])
        peak = (mid >= e[:-2]) & (mid >= e[2:]) & (own[a + 2 : b] == own[a : b - 2])
        near = peak & (mid + second + safety * err[1:-1] >= delta)
        rows, cols = np.nonzero(near)
        vals = mid[rows, cols].tolist()
        cands += [(c, a + 1 + r, v) for r, c, v in zip(rows.tolist(), cols.tolist(), vals, strict=True)]
    if not cands:
        return []

    # one graze per run of consecutive grid maxima of a node (a plateau just below delta
    # is one episode), refined at its highest sample
    cands.sort()
    runs: list[tuple[int, int, float]] = []
    best: tuple[int, int, float] | None = None
    last = -2
    for c, r, v in cands:
        if best is not None and c == best[0] and r <= last + 1 and own[r, c] == own[last, c]:
            if v > best[2]:
                best = (c, r, v)
        else:
            if best is not None:
                runs.append((best[1], best[0], best[2]))
            best = (c, r, v)
        last = r
    if best is not None:
        runs.append((best[1], best[0], best[2]))
    if len(runs) > MAX_GRAZE_REFINEMENTS:  # the highest maxima first
        notes.append(f"no-event graze scan refined the {MAX_GRAZE_REFINEMENTS} highest of {len(runs)} candidates")
        runs = sorted(runs, key=lambda r: -r[2])[:MAX_GRAZE_REFINEMENTS]
    # refine all candidates together: 33 samples of each one's window per round, the
    # window shrunk 16-fold around the highest sample (8 rounds: ~1e-11 of the grid step)
    R = len(runs)
    r_idx = np.array([r for r, _, _ in runs])
    nodes_r = np.array([i for _, i, _ in runs])
    lo_w, hi_w = grid[r_idx - 1].astype(float), grid[r_idx + 1].astype(float)
    xs_r = np.array([bc.left_node(int(i), np.array([grid[r]]))[0] for r, i, _ in runs])
    frac = np.linspace(0.0, 1.0, 33)
    peak_t, peak_e, peak_x = np.empty(R), np.empty(R), np.empty(R)
    pair_node = np.repeat(nodes_r, frac.size)
    for _ in range(8):
        pts_r = lo_w[:, None] + (hi_w - lo_w)[:, None] * frac[None, :]
        flat = pts_r.ravel()  # each node's own state at its own points only
        order = np.argsort(flat, kind="stable")
        out = np.empty(flat.size)
        with np.errstate(all="ignore"):
            out[order] = arc.trajectory.evaluate_pairs(flat[order], pair_node[order])
        vals = out.reshape(R, frac.size)
        e = np.abs(vals - xs_r[:, None])
        k = np.argmax(e, axis=1)
        peak_t = pts_r[np.arange(R), k]
        peak_e = e[np.arange(R), k]
        peak_x = vals[np.arange(R), k]
        step = (hi_w - lo_w) / (frac.size - 1)
        lo_w, hi_w = np.maximum(lo_w, peak_t - step), np.minimum(hi_w, peak_t + step)
    gap = delta - peak_e
    err_pk = np.broadcast_to(np.asarray(err_fn(peak_x), float), (R,))
    found: list[dict[str, Any]] = []
    for q in np.flatnonzero(np.abs(gap) <= safety * err_pk):
        found.append({"event": None, "time": float(peak_t[q]), "node": int(nodes_r[q]), "gap": float(gap[q])})
    return found


def _near_misses(
    arc, t, node, jump, xb, dt, err_fn, safety, kinds, near_list, flags, notes, max_listed
) -> None:
    """Nodes resting at their threshold at a jump instant that changes their flow, without
    broadcasting (module docstring): the neighbours of each jump's broadcasting nodes,
    ``O(events degree)`` closed-form or interpolant evaluations."""
    kinds.setdefault("near_miss", 0)
    starts, ends = _jump_bounds(jump)
    if starts.size == 0:
        return
    if arc.trajectory is None:  # store=False: no state to evaluate
        notes.append("near-miss check skipped: the arc stores no trajectory")
        return
    net = arc.network
    n = int(net.n)
    indptr, dst = np.asarray(net.indptr, np.int64), np.asarray(net.dst, np.int64)
    tj = t[starts]
    J = int(np.searchsorted(tj, float(arc.t_final), side="right"))  # jumps up to t_final
    row = np.searchsorted(starts, np.arange(node.size), side="right") - 1  # jump of each event
    ev = np.flatnonzero(row < J)
    deg = np.diff(indptr)[node[ev]]
    if int(deg.sum()) > _DENSE_LIMIT:
        notes.append(f"near-miss check skipped: {int(deg.sum())} (jump, neighbour) pairs is too many")
        return
    # (jump, neighbour of a broadcasting node) pairs, without the nodes broadcasting in it
    pr = np.repeat(row[ev], deg)
    pc = dst[np.repeat(indptr[node[ev]], deg) + _ranges(deg)]
    keys = np.unique(pr * n + pc)
    keys = keys[~_isin_sorted(keys, np.unique(row[ev] * n + node[ev]))]
    pr, pc = keys // n, keys % n  # by jump, then node: times in order
    with np.errstate(all="ignore"):
        x = arc.trajectory.evaluate_pairs(tj[pr], pc)
        xs = _XsLookup(node, jump, starts, xb, np.asarray(arc.x0, float)).after(pr, pc)  # xs before the jump
        g = np.abs(x - xs) - float(arc.delta)
        near = np.flatnonzero(np.abs(g) <= safety * np.asarray(err_fn(x), float))
    if near.size:
        # skip a node whose own crossing right after the jump is within both time windows
        dt_jump = np.maximum.reduceat(np.where(np.isfinite(dt), dt, 0.0), starts)
        K = node.size
        by_node = np.sort(node * (K + 1) + np.arange(K))  # events by node, then index
        r_, c_ = pr[near], pc[near]
        pos = np.searchsorted(by_node, c_ * (K + 1) + ends[r_])  # c's first event after the jump
        posc = np.minimum(pos, max(K - 1, 0))
        has = (pos < K) & (by_node[posc] // (K + 1) == c_)
        k_next = by_node[posc] % (K + 1)
        soon = has & (t[k_next] - tj[r_] <= safety * (dt[k_next] + dt_jump[r_]))
        near = near[~soon]
    kinds["near_miss"] = int(near.size)
    if near.size:
        k0 = int(starts[pr[near[0]]])
        flags.append((k0, float(t[k0]), "near_miss"))
        for q in near[:max_listed].tolist():
            k = int(starts[pr[q]])
            near_list.append(
                {"kind": "near_miss", "time": float(t[k]), "events": [k], "nodes": [int(pc[q])], "guard": float(g[q])}
            )


def _sampled_margins(
    arc, t, node, xb, err, err_fn, safety, check_unfired, kinds, near_list, flags, notes, max_listed
) -> None:
    """Guard margins of the sampled engine (module docstring)."""
    kinds.setdefault("margin_fired", 0)
    kinds.setdefault("margin_unfired", 0)
    delta = float(arc.delta)
    x0 = np.asarray(arc.x0, float)
    n = x0.size
    K = t.size
    # fired: guard at the firing sample, from the event table
    if K:
        g = np.abs(xb - _xs_before_event(node, xb, x0)) - delta
        m = np.flatnonzero(g <= safety * err)
        kinds["margin_fired"] = int(m.size)
        if m.size:
            flags.append((int(m[0]), float(t[m[0]]), "margin_fired"))
            for k in m[:max_listed]:
                near_list.append({
                    "kind": "margin_fired", "time": float(t[k]), "events": [int(k)],
                    "nodes": [int(node[k])], "guard": float(g[k]),
                })  # fmt: skip
    if not check_unfired:
        return
    Ts = float(arc.options.get("Ts", 1e-3))
    M = int(round(arc.t_final / Ts))
    if (M + 1) * n > _DENSE_LIMIT:
        notes.append(f"unfired guard-margin check skipped: {M + 1} samples x {n} nodes is too large")
        return
    tk = np.arange(M + 1) * Ts
    count = 0
    first: tuple[int, float] | None = None
    chunk = 8192
    for lo in range(0, M, chunk):
        tq = tk[lo : min(lo + chunk, M)]
        x = np.atleast_2d(arc.x(tq))
        xs = _xs_left(tq, t, node, xb, x0)
        g = np.abs(x - xs) - delta
        near = (g < 0) & (g >= -safety * err_fn(x))
        rows, cols = np.nonzero(near)
        count += rows.size
        for r_, c_ in zip(rows, cols, strict=True):
            k = int(np.searchsorted(t, tq[r_], side="left"))
            if first is None:
                first = (k, float(tq[r_]))
            if len(near_list) < 2 * max_listed:
                near_list.append({
                    "kind": "margin_unfired", "time": float(tq[r_]), "events": [k],
                    "nodes": [int(c_)], "guard": float(g[r_, c_]),
                })  # fmt: skip
    kinds["margin_unfired"] = count
    if first is not None:
        flags.append((min(first[0], max(K - 1, 0)), first[1], "margin_unfired"))


# --------------------------------------------------------------------------- threshold ties
def _threshold_ties(arc, t, node, jump, xb, thresholds, rtol, dynamic, max_listed):
    """Threshold ties in the initial state and after each jump (module docstring).

    Returns ``(counts, listed, first)``: ``counts[name]`` is the number of
    (jump, undirected edge) cases with ``|xs_m - xs_j|`` tied to the threshold, a tie
    being counted after every jump while it persists; ``counts["consequential_" + name]``
    the number of (jump, node) flags that the tie decides (dynamic law only). Cost
    ``O(events degree^2)``.
    """
    net = arc.network
    n, src, dst, indptr = net.n, np.asarray(net.src), np.asarray(net.dst), np.asarray(net.indptr)
    rev = np.asarray(net.rev)
    x0 = np.asarray(arc.x0, float)
    starts, _ = _jump_bounds(jump)
    J = starts.size
    deg = np.diff(indptr)
    lookup = _XsLookup(node, jump, starts, xb, x0)
    jrow = lookup.jrow  # 1..J per event; row 0 is the initial state
    ev_deg = deg[node]
    out_e = np.repeat(indptr[node], ev_deg) + _ranges(ev_deg)  # out-edges of broadcasters
    out_r = np.repeat(jrow, ev_deg)

    # -- undirected edges whose difference changed at row r (an endpoint broadcast)
    und = np.where(src[out_e] < dst[out_e], out_e, rev[out_e])
    all_und = np.flatnonzero(src < dst)
    ch_r = np.concatenate([np.zeros(all_und.size, np.int64), out_r])
    ch_e = np.concatenate([all_und, und])
    key = np.unique(ch_e * (J + 1) + ch_r)  # sorted by edge, then row
    ch_e, ch_r = key // (J + 1), key % (J + 1)
    nxt = np.r_[ch_r[1:], J + 1]
    last = np.r_[ch_e[1:] != ch_e[:-1], True]
    duration = np.where(last, J + 1, nxt) - ch_r  # rows this difference persists
    d_und = np.abs(lookup.after(ch_r, src[ch_e]) - lookup.after(ch_r, dst[ch_e]))

    # -- every out-edge of every row the jump map recomputes (broadcasters and neighbours)
    pr = np.concatenate([np.zeros(n, np.int64), jrow, out_r])
    pv = np.concatenate([np.arange(n), node, dst[out_e]])
    rows = np.unique(pr * n + pv)
    rr, vv = rows // n, rows % n
    e_cnt = deg[vv]
    e = np.repeat(indptr[vv], e_cnt) + _ranges(e_cnt)
    er = np.repeat(rr, e_cnt)
    grp = np.repeat(np.arange(rows.size), e_cnt)
    d = np.abs(lookup.after(er, src[e]) - lookup.after(er, dst[e]))

    def where(r: int) -> tuple[int, float]:
        k = int(starts[r - 1]) if r > 0 else 0
        return k, (float(t[k]) if r > 0 else 0.0)

    counts: dict[str, int] = {}
    listed: list[dict[str, Any]] = []
    plain: list[dict[str, Any]] = []
    first: tuple[int, float, str] | None = None
    for name, thr in thresholds.items():
        thr = float(thr)
        if not math.isfinite(thr):
            continue
        tie_u = np.abs(d_und - thr) <= rtol * thr
        counts[name] = int(duration[tie_u].sum())
        for x in np.flatnonzero(tie_u)[:max_listed]:
            r = int(ch_r[x])
            k, tk = where(r)
            plain.append({
                "threshold": name, "time": tk, "jump": r, "event": k,
                "edge": [int(src[ch_e[x]]), int(dst[ch_e[x]])], "difference": float(d_und[x]),
            })  # fmt: skip
        tie = np.abs(d - thr) <= rtol * thr
        clear = d > thr * (1 + rtol)
        any_tie = np.bincount(grp, weights=tie, minlength=rows.size) > 0
        any_clear = np.bincount(grp, weights=clear, minlength=rows.size) > 0
        cons = np.flatnonzero(any_tie & ~any_clear) if dynamic else np.empty(0, np.int64)
        counts[f"consequential_{name}"] = int(cons.size)
        for g_ in cons[:max_listed]:
            r, v = int(rr[g_]), int(vv[g_])
            k, tk = where(r)
            edges = e[(grp == g_) & tie]
            listed.append({
                "threshold": name, "flag": _FLAG.get(name, name), "time": tk, "jump": r,
                "event": k, "node": v, "neighbours": [int(dst[x]) for x in edges],
            })  # fmt: skip
        if cons.size:
            k, tk = where(int(rr[cons[0]]))
            if first is None or (k, tk) < first[:2]:
                first = (k, tk, "threshold_tie")
    out = sorted(listed, key=lambda d_: (d_["jump"], d_["node"]))[:max_listed]
    if not out:
        out = sorted(plain, key=lambda d_: d_["jump"])[:max_listed]
    return counts, out, first


class _XsLookup:
    """``xs_v`` right after jump row ``r`` (0: the initial state), vectorised."""

    def __init__(self, node, jump, starts, xb, x0) -> None:
        self.jrow = np.searchsorted(starts, np.arange(node.size), side="right")
        self.stride = starts.size + 1
        keys = node * self.stride + self.jrow
        order = np.argsort(keys, kind="stable")
        self.keys, self.node, self.x = keys[order], node[order], xb[order]
        self.x0 = x0

    def after(self, r: np.ndarray, v: np.ndarray) -> np.ndarray:
        if self.keys.size == 0:
            return self.x0[v]
        pos = np.searchsorted(self.keys, v * self.stride + r, side="right") - 1
        posc = np.maximum(pos, 0)
        hit = (pos >= 0) & (self.node[posc] == v)
        return np.where(hit, self.x[posc], self.x0[v])


def _ranges(counts: np.ndarray) -> np.ndarray:
    """``concatenate([arange(c) for c in counts])``, vectorised."""
    counts = np.asarray(counts, np.int64)
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, np.int64)
    start = np.cumsum(counts) - counts
    return np.arange(total) - np.repeat(start, counts)


def _isin_sorted(q: np.ndarray, sorted_keys: np.ndarray) -> np.ndarray:
    if sorted_keys.size == 0:
        return np.zeros(q.shape, bool)
    pos = np.minimum(np.searchsorted(sorted_keys, q), sorted_keys.size - 1)
    return sorted_keys[pos] == q
