"""Certification of a double-precision event sequence against the precise engine.

:func:`certify` runs (or takes) the precise sequence of the same scenario (same
automaton, the decimals of the arc's ``x0``, same horizon) and finds the first event at
which the double-precision arc leaves it. The double sequence is **certified** up to
there: same broadcasting node at every index, the same grouping into jumps, and event
times within ``time_tol``.

* ``continuous`` and ``exact`` arcs (``mode="time"``): nodes, grouping and times are
  compared; ``time_tol`` defaults to ``1e-9`` s, the accuracy the double engines reach
  on well-conditioned events (docs/numerics.md, "Accuracy against the closed form").
* ``sampled`` arcs (``mode="order"``): the sampled engine tests the guards only at the
  samples (docs/sampled-scheme.md), so its times are late by up to ``Ts`` and its jumps
  group every node that crossed within one sample. It is compared with the precise
  sequence **only in the sense of "same nodes in the same order"**: no times, no
  grouping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hybrid_oc.errors import ConfigError
from hybrid_oc.precise.options import PreciseOptions
from hybrid_oc.precise.result import PreciseResult
from hybrid_oc.result import EventTable, HybridArc

__all__ = ["Certification", "certify", "certify_events", "compare_sequences", "confirm_precision"]

_MODES = {"continuous": "time", "exact": "time", "sampled": "order", "precise": "time"}


@dataclass(frozen=True)
class Certification:
    """How far a double-precision event sequence is the certified one.

    Attributes
    ----------
    engine, scenario, mode : str
        ``mode`` is ``"time"`` (nodes, grouping and times compared) or ``"order"`` (nodes
        in order only; the sampled engine).
    digits : int
        Precision of the reference sequence.
    time_tol : float or None
        Tolerance on event times (``mode="time"``).
    certified_events : int
        Number of leading events that agree: events ``0 .. certified_events - 1`` are
        certified (``last_certified_index``, ``last_certified_time``).
    sequence_events : int
        The same with the times ignored (nodes and grouping only; nodes only for
        ``mode="order"``).
    first_difference : dict or None
        ``{"index", "reason" ("node", "grouping", "time", "count"), "double", "precise"}``.
    max_time_error : float
        Largest ``|t_double - t_precise|`` over the certified events (``mode="time"``).
    n_double, n_precise : int
        Events of each sequence in the compared window ``[0, min(t_final))``.
    t_double, t_compared : float
        The time the double run reached, and the end of the compared window (the smaller
        of it and the reference's ``t_final``): :attr:`complete` needs them equal.
    well_posed_events : int
        :meth:`PreciseResult.first_ill_posed_event`: from there on a float64 engine cannot
        be expected to follow exact arithmetic (near ties that are not true ties).
    precise : dict
        :meth:`PreciseResult.summary` of the reference (true ties and their counts).
    robust_events : int or None
        With ``certify(..., confirm_digits=D)``: leading events on which the reference
        and a second run at ``D`` digits agree (nodes and grouping): the part of the
        reference that does not depend on the precision. ``None`` if not checked.
    """

    engine: str
    scenario: str | None
    mode: str
    digits: int
    time_tol: float | None
    certified_events: int
    sequence_events: int
    first_difference: dict | None
    max_time_error: float
    n_double: int
    n_precise: int
    well_posed_events: int
    precise: dict = field(default_factory=dict)
    robust_events: int | None = None
    t_double: float = math.nan
    t_compared: float = math.nan

    @property
    def complete(self) -> bool:
        """Whether the whole double sequence is certified: no difference, and the reference
        reached the time the double run reached (a reference that stopped early, by its
        event budget or a shorter horizon, certifies only its window ``[0, t_compared)``)."""
        return self.first_difference is None and self.covers_run

    @property
    def covers_run(self) -> bool:
        """Whether the compared window is the whole double run (``t_compared >= t_double``)."""
        return not (self.t_compared < self.t_double)

    @property
    def last_certified_index(self) -> int:
        return self.certified_events - 1

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "engine": self.engine,
            "scenario": self.scenario,
            "mode": self.mode,
            "digits": self.digits,
            "time_tol": self.time_tol,
            "certified_events": self.certified_events,
            "last_certified_index": self.last_certified_index,
            "last_certified_time": self.precise.get("_last_certified_time"),
            "sequence_events": self.sequence_events,
            "first_difference": self.first_difference,
            "max_time_error": self.max_time_error,
            "n_double": self.n_double,
            "n_precise": self.n_precise,
            "well_posed_events": self.well_posed_events,
            "complete": self.complete,
            "t_double": self.t_double,
            "t_compared": self.t_compared,
            "robust_events": self.robust_events,
            "precise": {k: v for k, v in self.precise.items() if not k.startswith("_")},
        }


def _row(time: np.ndarray, node: np.ndarray, jump: np.ndarray, k: int) -> dict | None:
    if k >= time.size:
        return None
    return {"index": k, "time": float(time[k]), "node": int(node[k]), "jump": int(jump[k])}


def compare_sequences(
    d_time: np.ndarray,
    d_node: np.ndarray,
    d_jump: np.ndarray,
    p_time: np.ndarray,
    p_node: np.ndarray,
    p_jump: np.ndarray,
    *,
    mode: str,
    time_tol: float | None,
    use_times: bool = True,
) -> tuple[int, dict | None, float]:
    """``(agreeing leading events, first difference, max time error)`` of two sequences."""
    K = min(d_time.size, p_time.size)
    worst = 0.0
    for k in range(K):
        reason = None
        if d_node[k] != p_node[k]:
            reason = "node"
        elif mode == "time" and k > 0 and (d_jump[k] == d_jump[k - 1]) != (p_jump[k] == p_jump[k - 1]):
            reason = "grouping"
        elif mode == "time" and use_times and abs(d_time[k] - p_time[k]) > time_tol:
            reason = "time"
        if reason is not None:
            return (
                k,
                {
                    "index": k,
                    "reason": reason,
                    "double": _row(d_time, d_node, d_jump, k),
                    "precise": _row(p_time, p_node, p_jump, k),
                },
                worst,
            )
        if mode == "time":
            worst = max(worst, abs(float(d_time[k]) - float(p_time[k])))
    if d_time.size != p_time.size:
        return (
            K,
            {
                "index": K,
                "reason": "count",
                "double": _row(d_time, d_node, d_jump, K),
                "precise": _row(p_time, p_node, p_jump, K),
            },
            worst,
        )
    return K, None, worst


def certify(
    arc: HybridArc,
    *,
    digits: int = 50,
    precise: PreciseResult | None = None,
    time_tol: float | None = None,
    options: PreciseOptions | None = None,
    confirm_digits: int | None = None,
) -> Certification:
    """Up to which event the double-precision ``arc`` follows the certified sequence.

    Parameters
    ----------
    arc : HybridArc
        A ``continuous``, ``exact`` or ``sampled`` arc.
    digits : int
        Precision of the reference run (ignored if ``precise`` or ``options`` is given).
    precise : PreciseResult, optional
        The reference sequence, if already computed (same automaton, ``x0`` and at least
        the same horizon); else :func:`~hybrid_oc.engines.precise.simulate_precise` runs
        from the decimals of ``arc.x0`` to ``arc.horizon``.
    time_tol : float, optional
        Event-time tolerance in seconds (``mode="time"``), default ``1e-9``.
    options : PreciseOptions, optional
        Options of the reference run.
    confirm_digits : int, optional
        Also run at this precision and report in ``robust_events`` how far the two
        precise sequences agree (:func:`confirm_precision`).

    Returns
    -------
    Certification
        ``certified_events``, the first difference and the reference's true ties.
        The sampled engine is compared as "same nodes in the same order" only.

    Examples
    --------
    >>> import hybrid_oc as hoc
    >>> from hybrid_oc.precise import certify
    >>> arc = hoc.simulate("ex1-setc-a1", engine="exact", horizon=2.0)
    >>> c = certify(arc, digits=30)
    >>> c.complete, c.certified_events == len(arc.events)
    (True, True)
    """
    if not isinstance(arc, HybridArc):
        raise ConfigError(f"`arc` must be a HybridArc (got {type(arc).__name__}).")
    mode = _MODES.get(arc.engine)
    if mode is None:
        raise ConfigError(f"`arc.engine` must be one of {sorted(_MODES)} (got {arc.engine!r}).")
    if time_tol is None:
        time_tol = 1e-9
    elif isinstance(time_tol, bool) or not isinstance(time_tol, int | float) or not time_tol > 0:
        raise ConfigError(f"`time_tol` must be > 0 (got {time_tol!r}).")
    if precise is None:
        from hybrid_oc.engines.precise import simulate_precise

        opts = options or PreciseOptions(digits=digits)
        precise = simulate_precise(arc.automaton, arc.x0, arc.horizon, options=opts, build_arc=False)
    elif not isinstance(precise, PreciseResult):
        raise ConfigError(f"`precise` must be a PreciseResult (got {type(precise).__name__}).")
    robust = None
    if confirm_digits is not None:
        robust = confirm_precision(
            arc.automaton, arc.x0, arc.horizon, precise=precise, digits=confirm_digits
        )["agree_events"]
    return certify_events(
        arc.events,
        precise,
        engine=arc.engine,
        t_final=arc.t_final,
        time_tol=time_tol,
        scenario=arc.scenario_name,
        robust_events=robust,
    )


def certify_events(
    events: EventTable,
    precise: PreciseResult,
    *,
    engine: str,
    t_final: float,
    time_tol: float | None = None,
    scenario: str | None = None,
    robust_events: int | None = None,
) -> Certification:
    """:func:`certify` for an event table (a stored or loaded one) of engine ``engine``.

    ``t_final`` is the time the double run reached; events are compared on
    ``[0, min(t_final, precise.t_final))``.
    """
    mode = _MODES.get(engine)
    if mode is None:
        raise ConfigError(f"`engine` must be one of {sorted(_MODES)} (got {engine!r}).")
    if not isinstance(events, EventTable):
        raise ConfigError(f"`events` must be an EventTable (got {type(events).__name__}).")
    if time_tol is None:
        time_tol = 1e-9
    t_end = min(float(t_final), precise.t_final)
    de, pe = events, precise.events
    dsel = de.time < t_end
    psel = pe.time < t_end
    args = (de.time[dsel], de.node[dsel], de.jump[dsel], pe.time[psel], pe.node[psel], pe.jump[psel])
    k, first, worst = compare_sequences(*args, mode=mode, time_tol=time_tol)
    k_seq, _, _ = compare_sequences(*args, mode=mode, time_tol=time_tol, use_times=False)
    summary = precise.summary()
    summary["_last_certified_time"] = float(pe.time[k - 1]) if k > 0 else None
    return Certification(
        engine=engine,
        scenario=scenario if scenario is not None else precise.scenario_name,
        mode=mode,
        digits=precise.digits,
        time_tol=time_tol if mode == "time" else None,
        certified_events=int(k),
        sequence_events=int(k_seq),
        first_difference=first,
        max_time_error=float(worst),
        n_double=int(dsel.sum()),
        n_precise=int(psel.sum()),
        well_posed_events=precise.first_ill_posed_event(),
        precise=summary,
        robust_events=robust_events,
        t_double=float(t_final),
        t_compared=float(t_end),
    )


def confirm_precision(
    automaton: Any,
    x0: Any,
    horizon: Any,
    *,
    precise: PreciseResult | None = None,
    digits: int = 70,
    base_digits: int = 50,
) -> dict[str, Any]:
    """Run the precise engine at two precisions and find where the sequences part.

    A decision that exact arithmetic makes is the same at every sufficient precision; a
    *marginal* true tie (two nodes synchronising asymptotically, see
    :attr:`PreciseResult.simultaneous`) is merged at a precision-dependent instant. The
    part of the sequence on which both runs agree (nodes, grouping) does not depend on
    the precision.

    Parameters
    ----------
    automaton, x0, horizon
        As :func:`~hybrid_oc.engines.precise.simulate_precise`.
    precise : PreciseResult, optional
        The first run, if already done (else run at ``base_digits``).
    digits : int
        Precision of the second run (more than the first).

    Returns
    -------
    dict
        ``agree_events`` (leading events that agree), ``first_difference``, the two
        precisions and ``max_time_difference`` over the agreeing events (JSON-ready).
    """
    from hybrid_oc.engines.precise import simulate_precise

    if precise is None:
        precise = simulate_precise(
            automaton, x0, horizon, options=PreciseOptions(digits=base_digits), build_arc=False
        )
    if not isinstance(digits, int) or digits <= precise.digits:
        raise ConfigError(
            f"`digits` must be an integer above the first run's {precise.digits} (got {digits!r})."
        )
    other = simulate_precise(automaton, x0, horizon, options=PreciseOptions(digits=digits), build_arc=False)
    a, b = precise.events, other.events
    t_end = min(precise.t_final, other.t_final)
    na, nb = int((a.time < t_end).sum()), int((b.time < t_end).sum())
    k, first, _ = compare_sequences(
        a.time[:na], a.node[:na], a.jump[:na], b.time[:nb], b.node[:nb], b.jump[:nb],
        mode="time", time_tol=None, use_times=False,
    )  # fmt: skip
    dt = max((float(abs(u - v)) for u, v in zip(precise.time[:k], other.time[:k], strict=True)), default=0.0)
    return {
        "digits": [precise.digits, other.digits],
        "agree_events": int(k),
        "events": [na, nb],
        "first_difference": first,
        "max_time_difference": dt,
    }
