"""Sampled engine: the paper's own digital implementation (``Ts = 1 ms``).

At each sample ``t_k = k Ts`` the guards ``|x_i - xs_i| >= delta`` are checked; every
violating node broadcasts ``xs_i := x_i(t_k)`` in one jump (same jump map as every
engine, :func:`hybrid_oc.discrete.apply_broadcasts_in_place`); then the segment's flow
(:class:`hybrid_oc.flow.FlowSegment`, with ``c(t_k)`` from the command's closed form) is
applied by plain explicit Euler, ``y_{k+1} = y_k + Ts f(t_k, y_k)``: ``x`` and every
weight filter take their rates from the values at ``t_k`` (no sequential sweep), and the
control is held over the sample interval. Event times are therefore multiples of
``Ts``. Forward Euler of the weight filters is stable only for
``Ts max(zeta1, zeta2, psi) < 2`` (4 ms at the paper's 500/s): beyond it the run ends
with ``STATE_NOT_FINITE``. The scheme, and how far its event sequence follows the
continuous-time one, is written down in docs/sampled-scheme.md.

Two implementations of the same loop
------------------------------------
* **compiled** (:mod:`hybrid_oc.engines.sampled_kernel`, numba): the whole sample loop in
  one jitted function over the network's CSR arrays. It takes the built-in laws
  (:class:`~hybrid_oc.coupling.StaticCoupling`, :class:`~hybrid_oc.coupling.OrchestratedCoupling`)
  and the built-in commands; ``c(t_k)`` comes from the command's vectorised closed form
  where that is bit-identical to the scalar calls of the Python loop
  (``FilteredSquareWave``, ``Constant``, ``Sinusoid``; tests/test_sampled_kernel.py checks
  it) and from the scalar calls themselves otherwise (``SmoothStep``).
* **Python**: the reference loop over :class:`~hybrid_oc.flow.FlowSegment` and
  :func:`~hybrid_oc.discrete.apply_broadcasts_in_place`, for everything else (user
  callables, subclassed laws or commands).

Both give bit-identical event tables, trajectories and integrals (the kernel repeats the
loop's arithmetic in the same order; tests/test_sampled_kernel.py runs both against each
other). ``SampledOptions(compiled=None)`` chooses automatically; ``True`` insists on the
kernel (``ConfigError`` when the run needs the Python loop), ``False`` forces Python.
``arc.stats["compiled"]`` says which one ran.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from hybrid_oc.automaton import HybridAutomaton
from hybrid_oc.command import Constant, FilteredSquareWave, Sinusoid, SmoothStep
from hybrid_oc.coupling import OrchestratedCoupling, StaticCoupling
from hybrid_oc.discrete import tie_rtol
from hybrid_oc.engines._budget import report_progress, wall_exceeded
from hybrid_oc.errors import ConfigError
from hybrid_oc.limits import check_grid, check_horizon, check_sample_memory
from hybrid_oc.result import EventLog, EventTable, HybridArc, TerminationCause
from hybrid_oc.trajectories import GridTrajectory
from hybrid_oc.trigger import disagreement

__all__ = ["SampledOptions", "compiled_support", "simulate_sampled"]

#: Commands whose vectorised ``value(t)`` equals the scalar calls bit for bit
#: (checked by tests/test_sampled_kernel.py).
_VECTOR_COMMANDS = (FilteredSquareWave, Constant, Sinusoid)
#: Commands the kernel takes with ``c(t_k)`` from one scalar call per sample.
_SCALAR_COMMANDS = (SmoothStep,)
_KERNEL_LAWS = (StaticCoupling, OrchestratedCoupling)
#: Samples per kernel call when there is no progress callback (Ctrl-C acts in between).
_CHUNK = 1 << 16


@dataclass(frozen=True)
class SampledOptions:
    """Options of the sampled engine.

    Parameters
    ----------
    Ts : float
        Sample time (paper: 0.001 s).
    max_events : int
        Event budget.
    compiled : bool or None
        ``None`` (default): the compiled sample loop when the run allows it
        (:func:`compiled_support`), else the Python loop; ``True``: the compiled loop or
        a ``ConfigError``; ``False``: the Python loop. Results are the same bits.
    max_wall : float or None
        Wall-time limit in seconds (checked every 1000 samples, or between the compiled
        loop's chunks); the run stops with ``WALL_TIME_EXCEEDED``.
    tie_reading : {"hold", "violate"}
        How an exact tie ``|xs_m - xs_j| = delta`` (or ``eps``) in the ``data_recording`` /
        ``inner_triggering`` tests reads (:data:`hybrid_oc.discrete.TIE_READINGS`): as
        holding (default, the library's reading) or as violated. From initial states on the
        ``delta`` lattice such ties are met at many jumps, and the reading changes the
        result (docs/readings.md, "Ties"); ``hybrid-oc sensitivity --engine sampled`` runs
        both.
    """

    Ts: float = 1e-3
    max_events: int = 1_000_000
    compiled: bool | None = None
    max_wall: float | None = None
    tie_reading: str = "hold"

    def __post_init__(self) -> None:
        if not isinstance(self.Ts, int | float) or not (math.isfinite(self.Ts) and self.Ts > 0):
            raise ConfigError(f"`Ts` must be > 0 and finite (got {self.Ts!r}).")
        if isinstance(self.max_events, bool) or not isinstance(self.max_events, int) or self.max_events < 1:
            raise ConfigError(f"`max_events` must be an integer >= 1 (got {self.max_events!r}).")
        if self.compiled is not None and not isinstance(self.compiled, bool | np.bool_):
            raise ConfigError(f"`compiled` must be true, false or None (got {self.compiled!r}).")
        if self.compiled is not None:
            object.__setattr__(self, "compiled", bool(self.compiled))
        if self.max_wall is not None and (
            isinstance(self.max_wall, bool)
            or not isinstance(self.max_wall, int | float)
            or not (math.isfinite(self.max_wall) and self.max_wall > 0)
        ):
            raise ConfigError(f"`max_wall` must be > 0 and finite, or None (got {self.max_wall!r}).")
        tie_rtol(self.tie_reading)  # validated: names the field and the value


def compiled_support(automaton: HybridAutomaton) -> str | None:
    """``None`` when the compiled sample loop can run ``automaton``, else the reason why not."""
    law, cmd = automaton.law, automaton.command
    if not automaton.constant_trigger:
        return f"the broadcast rule {automaton.trigger.label()!r} runs in the Python loop"
    if type(law) not in _KERNEL_LAWS:
        return f"the coupling law {type(law).__name__} is not one of the built-in laws"
    if type(cmd) not in _VECTOR_COMMANDS + _SCALAR_COMMANDS:
        return f"the command {type(cmd).__name__} is not one of the built-in commands"
    try:
        import hybrid_oc.engines.sampled_kernel  # noqa: F401
    except ImportError as exc:  # pragma: no cover - numba missing or broken
        return f"the kernel cannot be loaded ({exc})"
    return None


def simulate_sampled(
    automaton: HybridAutomaton,
    x0: Any,
    horizon: float,
    *,
    options: SampledOptions | None = None,
    progress: Callable[[float, int], None] | None = None,
) -> HybridArc:
    """Simulate the paper's sampled implementation on ``[0, horizon]``.

    Returns a :class:`~hybrid_oc.result.HybridArc` whose trajectory is the Euler polygon.
    """
    opts = options or SampledOptions()
    T = check_horizon(horizon)
    if not isinstance(automaton, HybridAutomaton):
        raise ConfigError(f"`automaton` must be a HybridAutomaton (got {type(automaton).__name__}).")
    Ts = opts.Ts
    M = check_grid(T, Ts)
    if M < 1 or not math.isclose(M * Ts, T, rel_tol=1e-9, abs_tol=1e-12):
        raise ConfigError(
            f"`Ts` must divide the horizon into a whole number of samples (got Ts={Ts!r}, T={T!r})."
        )
    check_sample_memory(M, automaton.network.n, automaton.network.m)
    why_not = compiled_support(automaton) if opts.compiled is not False else "compiled=False"
    if opts.compiled is True and why_not is not None:
        raise ConfigError(
            f"`compiled=True`, but the compiled sample loop cannot run this scenario: {why_not}."
        )
    loop = _loop_python if why_not is not None else _loop_compiled
    aut = automaton
    y, disc0 = aut.initial_state(x0, rtol=tie_rtol(opts.tie_reading))
    tk = np.arange(M + 1) * Ts
    c_gl = _CommandSamples(aut.command, tk, Ts, at_samples=loop is _loop_compiled)
    start_wall = _time.perf_counter()
    k_end, y, Y, events, sq_err, effort, cause, message = loop(aut, y, disc0.thaw(), tk, c_gl, opts, progress)
    Y[k_end] = y
    stats = {
        "steps": k_end,
        "rhs_evaluations": k_end,
        "wall_time": _time.perf_counter() - start_wall,
        "compiled": loop is _loop_compiled,
    }
    return HybridArc(
        automaton=aut,
        x0=np.asarray(x0, dtype=float).copy(),
        horizon=T,
        t_final=float(tk[k_end]),
        events=events,
        trajectory=GridTrajectory(tk[: k_end + 1], Y[: k_end + 1]),
        termination=cause,
        message=message,
        engine="sampled",
        options=asdict(opts),
        stats=stats,
        integrals={"sq_err": sq_err, "effort": effort},
    )


def _not_finite(t: float, Ts: float) -> tuple[TerminationCause, str]:
    return TerminationCause.STATE_NOT_FINITE, f"The state became non-finite at t = {float(t + Ts)!r}; reduce `Ts`."


def _budget(t: float, max_events: int) -> tuple[TerminationCause, str]:
    return TerminationCause.EVENT_BUDGET_EXHAUSTED, (
        f"The event budget max_events={max_events} was used up at t = {float(t)!r} (by the broadcasts of "
        "that sample, all kept; the arc ends after its Euler step). Increase `max_events`."
    )


def _loop_python(aut, y, disc, tk, c_gl, opts, progress):
    """The reference loop (FlowSegment and the jump map of hybrid_oc.discrete).

    With a broadcast rule other than the paper's constant threshold, node ``i`` broadcasts
    at ``t_k`` when the rule's guard (:meth:`hybrid_oc.trigger.TriggerRule.guard`, from the
    sampled ``e_i = x_i - xs_i``, the broadcast disagreement ``|z_i|`` at ``t_k`` and the
    internal states) is ``>= 0`` and ``e_i != 0`` (a node that has just broadcast cannot
    fire again in the same sample); the internal states of the dynamic rule take an
    explicit Euler step with the other states, from the values after the jump.
    """
    start_wall = _time.perf_counter()
    n, m = aut.n, aut.m
    Ts = opts.Ts
    M = tk.size - 1
    command = aut.command.value  # c(t_k) from the closed form
    seg = aut.segment(0.0, disc, command)
    rule = aut.trigger
    constant = aut.constant_trigger
    eta = rule.initial_internal(n) if rule.n_internal else None
    net = aut.network
    rtol = tie_rtol(opts.tie_reading)

    def rule_inputs(t: float) -> tuple[np.ndarray, np.ndarray | None]:
        e = y[:n] - disc.xs
        z_abs = np.abs(disagreement(net, disc.xs, command(t))) if rule.uses_disagreement else None
        return e, z_abs
    Y = np.empty((M + 1, aut.size))
    sq_err = np.zeros(n)
    effort = 0.0
    events = EventLog()
    n_jumps = 0
    cause, message = TerminationCause.T_REACHED_END, "The horizon was reached."
    k_end = M
    with np.errstate(over="ignore", invalid="ignore"):  # blow-up -> STATE_NOT_FINITE
        for k in range(M):
            t = float(tk[k])
            x = y[:n]
            if constant:
                nodes = np.flatnonzero(seg.guard(x) >= 0)
            else:
                e, z_abs = rule_inputs(t)
                nodes = np.flatnonzero((rule.guard(t, e, z_abs, eta) >= 0) & (e != 0))
            if nodes.size:
                u_pre = seg.control(t, y[n : n + m])
                n_jumps += 1
                events.add(t, nodes, n_jumps, u_pre, x, eta)  # eta_i(t_k): the dynamic rule
                aut.jump(disc, nodes, x[nodes], rtol=rtol)
                seg = aut.segment(t, disc, command)
                if eta is not None:
                    fired = np.zeros(n, dtype=bool)
                    fired[nodes] = True
                    eta = rule.reset_internal(eta, fired)
            Y[k] = y
            dy = seg.rhs(t, y)
            if eta is not None:
                e, z_abs = rule_inputs(t)
                eta = eta + Ts * rule.internal_rates(t, e, z_abs, eta)
            u = dy[:n]
            effort += Ts * float(u @ u)
            if k >= c_gl.filled:
                c_gl.upto(k + 1)
            sq_err += 0.5 * Ts * ((disc.xs - c_gl.gl0[k]) ** 2 + (disc.xs - c_gl.gl1[k]) ** 2)
            y = y + Ts * dy
            if not np.all(np.isfinite(y)):
                cause, message = _not_finite(t, Ts)
                k_end = k + 1
                break
            if len(events) >= opts.max_events:
                cause, message = _budget(t, opts.max_events)
                k_end = k + 1
                break
            if k % 1000 == 0:
                stop = report_progress(progress, t, len(events)) or wall_exceeded(t, start_wall, opts.max_wall)
                if stop is not None:
                    cause, message = stop
                    k_end = k + 1
                    break
    return k_end, y, Y, events.table(), sq_err, effort, cause, message


#: Two-point Gauss-Legendre nodes per sample interval for ``int (xs - c)^2``.
_GL = (0.5 - 0.5 / math.sqrt(3.0), 0.5 + 0.5 / math.sqrt(3.0))


class _CommandSamples:
    """The command at the Gauss-Legendre nodes of each sample interval (``gl0``, ``gl1``)
    and, for the compiled loop, at the samples themselves (``at_tk``), evaluated block by
    block (at least :data:`_CHUNK` samples) as the run reaches them: a run that stops
    early evaluates, and touches the memory of, only what it used. Each entry is the
    same number as evaluated over the whole horizon at once (the commands are
    elementwise in ``t``)."""

    def __init__(self, command: Any, tk: np.ndarray, Ts: float, *, at_samples: bool) -> None:
        self.command, self.tk, self.Ts = command, tk, Ts
        self.M = tk.size - 1
        self.gl0, self.gl1 = np.empty(self.M), np.empty(self.M)  # pages committed when filled
        self.at_tk = np.empty(self.M) if at_samples else None
        self.filled = 0

    def upto(self, stop: int) -> None:
        """Fill every sample ``k < stop`` (and the rest of its block)."""
        if stop <= self.filled:
            return
        lo, hi = self.filled, min(self.M, max(stop, self.filled + _CHUNK))
        t = self.tk[lo:hi]
        self.gl0[lo:hi] = self.command.value(t + _GL[0] * self.Ts)
        self.gl1[lo:hi] = self.command.value(t + _GL[1] * self.Ts)
        if self.at_tk is not None:
            self.at_tk[lo:hi] = _command_samples(self.command, self.tk[lo : hi + 1])
        self.filled = hi


def _command_samples(command: Any, tk: np.ndarray) -> np.ndarray:
    """``c(t_k)`` for ``k < M``, the same bits as the Python loop's ``command.value(t_k)``."""
    if type(command) in _VECTOR_COMMANDS:
        return np.ascontiguousarray(command.value(tk[:-1]), dtype=float)
    return np.array([command.value(float(t)) for t in tk[:-1]], dtype=float)


def _i64(a: Any) -> np.ndarray:
    return np.array(a, dtype=np.int64)  # writable, contiguous: one kernel signature


def _f64(a: Any) -> np.ndarray:
    return np.array(a, dtype=np.float64)


def _loop_compiled(aut, y, disc, tk, c_gl, opts, progress):
    """The same loop through :func:`hybrid_oc.engines.sampled_kernel.run_samples`."""
    from hybrid_oc.discrete_kernels import jump_map_thresholds
    from hybrid_oc.engines import sampled_kernel as sk

    net, law, roles = aut.network, aut.law, aut.roles
    n, m = aut.n, aut.m
    Ts = opts.Ts
    M = tk.size - 1
    seg = aut.segment(0.0, disc, aut.command.value)
    dynamic_law = type(law) is OrchestratedCoupling
    if dynamic_law:
        nz1, nz2, npsi = -law.zeta1, -law.zeta2, -law.psi
        a_max, a_min, g_low, g_high = law.a_max, law.a_min, law.gamma_low, law.gamma_high
    else:
        nz1 = nz2 = npsi = a_max = a_min = g_low = g_high = 0.0
    thr_d, thr_e, has_eps = jump_map_thresholds(law, aut.delta, tie_rtol(opts.tie_reading))
    y = _f64(y)
    Y = np.empty((M + 1, aut.size))
    c_tk, c_gl0, c_gl1 = c_gl.at_tk, c_gl.gl0, c_gl.gl1  # filled up to each batch's end below
    graph = (_i64(net.indptr), _i64(net.src), _i64(net.dst), _i64(net.rev), _f64(net.k),
             _i64(roles.mirror), _i64(roles.maxrule), _f64(seg.own))  # fmt: skip
    lawp = (dynamic_law, float(nz1), float(nz2), float(npsi), float(a_max), float(a_min),
            float(g_low), float(g_high), thr_d, thr_e, has_eps, bool(law.exclusion))  # fmt: skip
    dstate = (disc.xs, disc.phi, disc.excluded, disc.recording, disc.active, disc.low)
    rel = _f64(seg.rel)
    rg, ri, gt = (_f64(a) for a in seg.targets)
    sq_err = np.zeros(n)
    scratch = (np.empty(m), np.empty(n), np.empty(n), np.empty(n, dtype=np.int64), np.empty(n),
               np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64), np.empty(n, dtype=np.int64))  # fmt: skip
    cap_max = opts.max_events + n
    cap = min(cap_max, 4096)
    ev = (
        np.empty(cap),
        np.empty(cap, dtype=np.int64),
        np.empty(cap, dtype=np.int64),
        np.empty(cap),
        np.empty(cap),
    )
    start_wall = _time.perf_counter()
    effort, n_jumps, n_ev = 0.0, 0, 0
    cause, message = TerminationCause.T_REACHED_END, "The horizon was reached."
    k, k_end = 0, M
    while k < M:
        if progress is None:
            stop = min(M, k + _CHUNK)
        else:  # the Python loop calls progress after sample p with p % 1000 == 0
            p = -(-k // 1000) * 1000
            stop = min(M, p + 1)
        c_gl.upto(stop)
        status, k_next, n_ev, n_jumps, effort = sk.run_samples(
            k, stop, tk, c_tk, c_gl0, c_gl1, Ts, 0.5 * Ts, aut.delta, y, Y,
            *graph, *lawp, *dstate, rel, rg, ri, gt, sq_err, effort, n_jumps, n_ev, opts.max_events,
            *ev, *scratch,
        )  # fmt: skip
        if status == sk.BUFFER_FULL:
            cap = min(cap_max, max(2 * cap, n_ev + n))
            ev = tuple(np.concatenate([a[:n_ev], np.empty(cap - n_ev, dtype=a.dtype)]) for a in ev)
            k = k_next
            continue
        if status != sk.RUNNING:
            k_end = k_next
            t = float(tk[k_end - 1])
            cause, message = _not_finite(t, Ts) if status == sk.NOT_FINITE else _budget(t, opts.max_events)
            break
        k = stop
        over = None
        if (stop - 1) % 1000 == 0:
            over = report_progress(progress, float(tk[stop - 1]), n_ev)
        over = over or wall_exceeded(float(tk[stop - 1]), start_wall, opts.max_wall)
        if over is not None:
            cause, message = over
            k_end = stop
            break
    return k_end, y, Y, EventTable.from_lists(*(a[:n_ev] for a in ev)), sq_err, effort, cause, message
