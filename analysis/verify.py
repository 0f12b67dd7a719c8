"""One report on a simulated arc: Theorem 1's hypotheses, the max-norm certificate and
Theorem 2's Zeno bound.

:func:`verify_arc` samples the arc (every jump, its left limit and a grid that resolves
the weight filters' transients), then runs

1. the spectrum of ``F(G(t))`` with an M-matrix certificate per sample
   (:mod:`analysis.spectrum`);
2. Gao's conditions i-iii along the arc, both readings of ``beta1, beta2``
   (:mod:`analysis.gao`), and their a-priori versions over the weight box, directed and
   symmetric;
3. the weighted max-norm certificate on the box, its ultimate bound and a check of the
   simulated ``e(t) = x(t) - c(t) 1`` against it (:mod:`analysis.certificate`);
4. the Zeno evidence (:mod:`analysis.zeno`): Theorem 2's bound ``delta / sup|u_i|`` for
   the paper's constant rule; for any other broadcast rule (:mod:`hybrid_oc.trigger`) the
   rule's own inter-event bound and the accumulation test
   (:func:`analysis.triggers.check_trigger_bounds`) take the place of Theorem 2's checks,
   and the ultimate bound of step 3 uses the rule's largest threshold where it has one
   (constant, exponential ``c0 + c1``), else it is not formed;
5. the sympy identity ``node_base_error_dynamics == error_dynamics`` for this graph.

Every check reads the arc on ``[0, t_final]`` only. The first check, ``run.complete``,
fails when the arc did not reach its horizon (termination cause other than
``t_reached_end``: an event budget, a wall-time limit, a Zeno stop, a non-finite state,
an interrupted run): the other verdicts then say nothing about the rest of the horizon.

:func:`main_verify` prints the report and writes ``verify.json`` and the figures; it is
what ``hybrid-oc verify`` calls.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from analysis._results import (
    ConditionCheck,
    Evidence,
    ResultMixin,
    format_checks,
    format_rows,
    to_jsonable,
)
from analysis.box import weight_box
from analysis.certificate import (
    MaxNormCertificate,
    TrajectoryBoundCheck,
    UltimateBound,
    check_error_bound,
    maxnorm_certificate,
    ultimate_bound,
)
from analysis.gao import GaoBox, GaoReport, gao_box, gao_conditions
from analysis.spectrum import SpectrumTrace, sample_times, spectrum_along
from analysis.symbolic import SymbolicCheck, check_error_dynamics
from analysis.triggers import TriggerBoundReport, check_trigger_bounds
from analysis.zeno import ZenoReport, apriori_xi, zeno_report
from hybrid_oc.errors import ConfigError

__all__ = ["VerifyOptions", "VerifyReport", "main_verify", "verify_arc"]


@dataclass(frozen=True)
class VerifyOptions:
    """Options of :func:`verify_arc` (all keyword arguments there).

    Attributes
    ----------
    tau : float or None
        Shortest filter time constant; default ``1 / max(zeta1, zeta2, psi)`` (2 ms for the
        paper's 500), or ``dt_max`` for a static law.
    fine_per_tau, fine_span, growth, dt_max : see :func:`analysis.spectrum.sample_times`.
    solver : {"auto", "dense", "sparse"}
    certificate_method : {"lp", "policy"}
        The other method runs as a cross-check.
    box_random : int
        Random box points for the sampled a-priori constants.
    windows : tuple of float
        Sliding-window lengths for condition (iii).
    envelope_samples : int
        Matrices entering the measured ``m(lambda0)``.
    zeno_min_run, zeno_max_ratio : int, float
        Accumulation test thresholds.
    symbolic_max_n : int
        Run the sympy identity when ``n <= symbolic_max_n``.
    lyap_max : int
        Dense Lyapunov solves and the measured envelope ``m, lambda0`` only for
        ``n <= lyap_max`` (they cost ``O(n^3)`` per sample); beyond, those entries are
        ``nan`` and the report says so.
    box_rtol : float
        Relative tolerance for sampled weights outside ``[lo, hi]`` (integration error).
    """

    tau: float | None = None
    fine_per_tau: int = 4
    fine_span: float = 10.0
    growth: float = 1.5
    dt_max: float = 0.02
    solver: str = "auto"
    certificate_method: str = "lp"
    box_random: int = 2000
    windows: tuple = (0.01, 0.1, 1.0, 10.0)
    envelope_samples: int = 120
    zeno_min_run: int = 6
    zeno_max_ratio: float = 0.9
    symbolic_max_n: int = 8
    lyap_max: int = 60
    box_rtol: float = 1e-6

    def __post_init__(self) -> None:
        if self.tau is not None and not (self.tau > 0 and math.isfinite(self.tau)):
            raise ConfigError(f"`tau` must be > 0 and finite (got {self.tau!r}).")
        if not (self.dt_max > 0 and math.isfinite(self.dt_max)):
            raise ConfigError(f"`dt_max` must be > 0 and finite (got {self.dt_max!r}).")
        if self.certificate_method not in ("lp", "policy"):
            raise ConfigError(
                f"`certificate_method` must be 'lp' or 'policy' (got {self.certificate_method!r})."
            )
        if self.solver not in ("auto", "dense", "sparse"):
            raise ConfigError(f"`solver` must be 'auto', 'dense' or 'sparse' (got {self.solver!r}).")
        object.__setattr__(self, "windows", tuple(float(w) for w in self.windows))


@dataclass(frozen=True)
class VerifyReport(ResultMixin):
    """Everything :func:`verify_arc` found, with one verdict list.

    Attributes
    ----------
    meta : dict
        Scenario, law, box, horizon, sample counts, timings.
    checks : list of ConditionCheck
        Every verdict (see :meth:`format_table`).
    spectrum : SpectrumTrace
    gao : GaoReport
    box_directed, box_symmetric : GaoBox
    certificate : MaxNormCertificate
    certificate_cross_rate : float
        Rate from the other certificate method (LP vs policy iteration).
    ultimate : UltimateBound or None
        ``None`` when the certificate does not hold (then no bound follows).
    trajectory : TrajectoryBoundCheck or None
    zeno : ZenoReport
        Inter-event statistics; its checks (Theorem 2) are in :attr:`checks` only for the
        paper's constant rule.
    symbolic : SymbolicCheck or None
    options : VerifyOptions
    trigger : TriggerBoundReport or None
        The rule's own bound and accumulation test, for a rule other than the paper's.
    """

    meta: dict
    checks: list
    spectrum: SpectrumTrace
    gao: GaoReport
    box_directed: GaoBox
    box_symmetric: GaoBox
    certificate: MaxNormCertificate
    certificate_cross_rate: float
    ultimate: UltimateBound | None
    trajectory: TrajectoryBoundCheck | None
    zeno: ZenoReport
    symbolic: SymbolicCheck | None
    options: VerifyOptions = field(default_factory=VerifyOptions)
    trigger: TriggerBoundReport | None = None

    @property
    def failed(self) -> list[ConditionCheck]:
        """Checks that do not hold (``holds is False``)."""
        return [c for c in self.checks if c.holds is False]

    def check(self, name: str) -> ConditionCheck:
        """The check called ``name``."""
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def to_dict(self, *, series: bool = False) -> dict[str, Any]:
        """JSON-ready report; time series are omitted unless ``series=True``."""
        out = {
            "type": "VerifyReport",
            "meta": to_jsonable(self.meta),
            "checks": [c.to_dict() for c in self.checks],
            "summary": to_jsonable(self.summary()),
            "spectrum": self.spectrum.to_dict(series=series),
            "gao": self.gao.to_dict(series=series),
            "box_directed": self.box_directed.to_dict(series=series),
            "box_symmetric": self.box_symmetric.to_dict(series=series),
            "certificate": self.certificate.to_dict(series=series),
            "certificate_cross_rate": to_jsonable(self.certificate_cross_rate),
            "ultimate": None if self.ultimate is None else self.ultimate.to_dict(series=series),
            "trajectory": None if self.trajectory is None else self.trajectory.to_dict(series=series),
            "zeno": self.zeno.to_dict(series=series),
            "symbolic": None if self.symbolic is None else self.symbolic.to_dict(),
            "options": to_jsonable(self.options.__dict__),
            "trigger": None if self.trigger is None else self.trigger.to_dict(series=series),
        }
        return out

    def summary(self) -> dict[str, Any]:
        """Headline numbers (what the final message of a verify run quotes)."""
        g, b, bs = self.gao, self.box_directed, self.box_symmetric
        z = self.zeno
        return {
            "termination": self.meta.get("termination"),
            "complete": None
            if self.meta.get("termination") is None
            else self.meta.get("termination") == "t_reached_end",
            "t_final": self.meta.get("t_final"),
            "horizon": self.meta.get("horizon"),
            "L": g.L,
            "sigma_s_trajectory": g.sigma_s,
            "sigma_s_box_certified": b.sigma_cert,
            "sigma_s_box_sampled_directed": b.sigma_sampled,
            "sigma_s_box_sampled_symmetric": bs.sigma_sampled,
            "beta1_lyap": g.beta1_lyap,
            "beta2_lyap": g.beta2_lyap,
            "mu_star_lyap": g.mu_lyap,
            "m": g.m,
            "lambda0": g.lambda0,
            "beta1_paper": g.beta1_paper,
            "beta2_paper": g.beta2_paper,
            "mu_star_paper": g.mu_paper,
            "mu_star_box_directed_sampled": b.mu_sampled,
            "mu_star_box_symmetric_sampled": bs.mu_sampled,
            "mu_star_box_certified": b.mu_cert,
            "mean_variation": g.mean_variation,
            "total_variation": g.total_variation,
            "alpha_H": g.alpha_lyap,
            "condition_iii_holds": bool(g.mean_variation <= g.mu_lyap),
            "certificate_rate": self.certificate.rate,
            "ultimate_bound_inf": None if self.ultimate is None else self.ultimate.ultimate_inf,
            "ultimate_bound_per_node": None if self.ultimate is None else self.ultimate.per_node,
            "max_abs_e_after_transient": self.meta.get("max_abs_e_second_half"),
            "min_inter_event": z.min_tau,
            "bound_measured": z.bound_measured if self.trigger is None else self.trigger.bound,
            "bound_apriori": z.bound_apriori if self.trigger is None else None,
            "zeno_verdict": z.verdict if self.trigger is None else self.trigger.accumulation.reason,
        }

    def format_table(self) -> str:
        """Text report: header, verdict table, then each section's table."""
        m = self.meta
        stopped = m.get("termination") not in (None, "t_reached_end")
        head = (
            f"verify: {m.get('scenario')}  {m.get('law')}  n={m.get('n')}  "
            f"delta={m.get('delta'):g}  T={m.get('t_final'):g}"
            + (f" of {m.get('horizon'):g} (stopped: {m.get('termination')})" if stopped else "")
            + f"  box=[{m.get('lo'):g}, "
            f"{m.get('hi'):g}]  samples={m.get('samples')}  ({m.get('wall_s', 0):.1f} s)"
        )
        parts = [
            head,
            "",
            format_checks(self.checks),
            "",
            "== spectrum of F(G(t)) ==",
            self.spectrum.format_table(),
            "",
            "== Gao's Theorem 2 along the arc ==",
            self.gao.format_table(),
            "",
            "== a-priori constants over the weight box (directed) ==",
            self.box_directed.format_table(),
            "",
            "== a-priori constants over the weight box (symmetric a_ij = a_ji) ==",
            self.box_symmetric.format_table(),
            "",
            "== max-norm certificate ==",
            self.certificate.format_table()
            + f"\ncross-check rate ({'policy' if self.certificate.method == 'lp' else 'lp'}): "
            f"{self.certificate_cross_rate:.6g}",
            "",
            "== ultimate bound on e = x - c 1 ==",
            self._bound_table(),
            "",
            *(
                ["== Zeno (Theorem 2) ==", self.zeno.format_table()]
                if self.trigger is None
                else [
                    f"== inter-event bound of the rule {self.meta.get('trigger')} (Theorem 2 is the "
                    "constant rule's) ==",
                    self.trigger.format_table(),
                ]
            ),
        ]
        if self.symbolic is not None:
            parts += [
                "",
                f"sympy: node_base_error_dynamics == error_dynamics for this graph: {self.symbolic.holds}",
            ]
        return "\n".join(parts)

    def _bound_table(self) -> str:
        if self.meta.get("delta_effective") is None:
            return f"no bound: the rule {self.meta.get('trigger')} has no largest threshold"
        if self.ultimate is None or self.trajectory is None:
            return "no bound: the max-norm certificate does not hold on this box"
        tr = self.trajectory
        rows = [
            ["max_t ||e(t)||_v", float(np.max(tr.e_v))],
            ["max_t ||e||_v / envelope", float(np.max(tr.e_v / tr.envelope))],
            ["max_t ||e||_v / posterior", float(np.max(tr.e_v / tr.posterior))],
            ["max |e| on the second half", self.meta.get("max_abs_e_second_half")],
        ]
        return self.ultimate.format_table() + "\n" + format_rows(["trajectory", "value"], rows)

    def plot(self, out_dir: str | Path) -> list[Path]:
        """Write the figures to ``out_dir``; returns their paths."""
        from analysis.plots import plot_report

        return plot_report(self, Path(out_dir))


def _largest_threshold(rule: Any) -> float | None:
    """``sup_t`` of the rule's threshold where it is bounded a priori, else ``None``."""
    from hybrid_oc.trigger import ConstantThreshold, ExponentialThreshold

    if isinstance(rule, ConstantThreshold):
        return float(rule.delta)
    if isinstance(rule, ExponentialThreshold):  # c0 + c1 exp(-alpha t), t >= 0
        return float(rule.c0 + max(rule.c1, 0.0))
    return None  # relative, dynamic: the threshold follows the state


def _run_complete(arc: Any) -> tuple[ConditionCheck, dict[str, Any]]:
    """``run.complete``: the arc reached its horizon (termination ``t_reached_end``).

    Returns the check and the meta entries ``horizon``, ``termination`` and
    ``termination_message``. An arc that does not record its termination gives an
    undecided check (``holds = None``).
    """
    T = float(arc.t_final)
    horizon = getattr(arc, "horizon", None)
    horizon = T if horizon is None else float(horizon)
    cause = getattr(arc, "termination", None)
    value = getattr(cause, "value", cause)
    message = getattr(arc, "message", None)
    meta = {"horizon": horizon, "termination": value, "termination_message": message}
    if value is None:
        holds, detail = None, "the arc does not record why it stopped; every check covers [0, t_final] only"
    elif value == "t_reached_end":
        holds, detail = True, f"the arc reached its horizon (termination t_reached_end, t_final = {T:.10g})"
    else:
        holds = False
        detail = (
            f"the arc stopped early: termination {value} at t_final = {T:.10g} of the horizon "
            f"{horizon:.10g}" + (f" ({message})" if message else "")
            + "; every other check covers [0, t_final] only"
        )
    check = ConditionCheck(
        "run.complete",
        holds,
        T,
        horizon,
        T - horizon,
        ">=",
        Evidence.MEASURED,
        "hybrid time domain [0, T]",
        detail,
    )
    return check, meta


def _law_tau(law: Any, dt_max: float) -> float:
    rate = law.fastest_rate()
    return 1.0 / rate if rate > 0 else dt_max


def verify_arc(
    arc: Any,
    *,
    tau: float | None = None,
    fine_per_tau: int = 4,
    fine_span: float = 10.0,
    growth: float = 1.5,
    dt_max: float = 0.02,
    solver: str = "auto",
    certificate_method: str = "lp",
    box_random: int = 2000,
    windows: tuple = (0.01, 0.1, 1.0, 10.0),
    envelope_samples: int = 120,
    zeno_min_run: int = 6,
    zeno_max_ratio: float = 0.9,
    symbolic_max_n: int = 8,
    lyap_max: int = 60,
    box_rtol: float = 1e-6,
) -> VerifyReport:
    """Check Theorem 1's hypotheses, the max-norm certificate and Theorem 2 on an arc.

    Parameters
    ----------
    arc : hybrid_oc.HybridArc
        A simulated arc (uses ``network, law, command, delta, x0, t_final, jump_times,
        events, weights(t), weight_rates(t), x(t), xs(t), u(t), c(t)``).
    tau, fine_per_tau, fine_span, growth, dt_max
        Sample grid (:func:`analysis.spectrum.sample_times`).
    solver : {"auto", "dense", "sparse"}
        Eigen-solver for the spectrum.
    certificate_method : {"lp", "policy"}
        Search method of the max-norm certificate (the other one cross-checks).
    box_random, windows, envelope_samples, zeno_min_run, zeno_max_ratio, symbolic_max_n
    lyap_max, box_rtol
        See :class:`VerifyOptions`.

    Returns
    -------
    VerifyReport
    """
    opts = VerifyOptions(
        tau=tau,
        fine_per_tau=fine_per_tau,
        fine_span=fine_span,
        growth=growth,
        dt_max=dt_max,
        solver=solver,
        certificate_method=certificate_method,
        box_random=box_random,
        windows=windows,
        envelope_samples=envelope_samples,
        zeno_min_run=zeno_min_run,
        zeno_max_ratio=zeno_max_ratio,
        symbolic_max_n=symbolic_max_n,
        lyap_max=lyap_max,
        box_rtol=box_rtol,
    )
    wall0 = time.perf_counter()
    timings: dict[str, float] = {}

    def lap(name: str, t0: float) -> float:
        t1 = time.perf_counter()
        timings[name] = round(t1 - t0, 3)
        return t1

    net = arc.network
    law = arc.law
    delta = float(arc.delta)
    run_check, run_meta = _run_complete(arc)
    rule = arc.automaton.trigger
    paper_rule = arc.automaton.constant_trigger
    # |x_i - xs_i| stays below the rule's threshold: its largest value bounds the error term
    thr_sup = delta if paper_rule else _largest_threshold(rule)
    T = float(arc.t_final)
    lo, hi = weight_box(law)
    c1 = float(arc.command.derivative_bound())
    jumps = np.asarray(arc.jump_times, dtype=float)
    tau_eff = opts.tau if opts.tau is not None else _law_tau(law, opts.dt_max)
    t = sample_times(
        T,
        jumps,
        tau=tau_eff,
        fine_per_tau=opts.fine_per_tau,
        fine_span=opts.fine_span,
        growth=opts.growth,
        dt_max=opts.dt_max,
    )
    t0 = time.perf_counter()
    W = np.asarray(arc.weights(t), dtype=float)
    R = np.asarray(arc.weight_rates(t), dtype=float)
    t0 = lap("weights", t0)
    checks: list[ConditionCheck] = [run_check]
    wmin, wmax = float(W.min()), float(W.max())
    excess = max(wmax - hi, lo - wmin, 0.0)
    checks.append(
        ConditionCheck(
            "weights.in_box",
            bool(excess <= opts.box_rtol * hi),
            excess,
            opts.box_rtol * hi,
            opts.box_rtol * hi - excess,
            "<=",
            Evidence.MEASURED,
            "weight box",
            f"sampled weights in [{wmin:.10g}, {wmax:.10g}] vs the box [{lo:g}, {hi:g}]: excess "
            f"{excess:.3g} (tolerance {opts.box_rtol:g} hi for integration error; the box results "
            "apply to the arc only within it)",
        )
    )

    spec = spectrum_along(net, t, W, solver=opts.solver)
    t0 = lap("spectrum", t0)
    gao = gao_conditions(
        net,
        t,
        W,
        R,
        spectrum=spec,
        windows=opts.windows,
        envelope_samples=opts.envelope_samples,
        lyap_max=opts.lyap_max,
    )
    t0 = lap("gao", t0)
    cert = maxnorm_certificate(net, lo, hi, method=opts.certificate_method)
    other = "policy" if opts.certificate_method == "lp" else "lp"
    cross = maxnorm_certificate(net, lo, hi, method=other).rate
    t0 = lap("certificate", t0)
    box_d = gao_box(
        net, lo, hi, symmetric=False, n_random=opts.box_random, certificate=cert, lyap_max=opts.lyap_max
    )
    box_s = gao_box(
        net, lo, hi, symmetric=True, n_random=opts.box_random, certificate=cert, lyap_max=opts.lyap_max
    )
    t0 = lap("box", t0)

    x = np.asarray(arc.x(t), dtype=float)
    xs = np.asarray(arc.xs(t), dtype=float)
    c = np.asarray(arc.c(t), dtype=float)
    cd = np.asarray(arc.command.derivative(t), dtype=float)
    e = x - c[:, None]
    x0 = np.asarray(arc.x0, dtype=float)
    e0 = x0 - float(np.asarray(arc.c(np.array([0.0])))[0])
    # xi_i = sup |u_i| on the samples, the jump instants and their left limits.
    u = np.abs(np.asarray(arc.u(t), dtype=float))
    xi = u.max(axis=0)
    if jumps.size:
        left = jumps - 1e-9
        left = left[left > 0]
        extra = np.abs(np.asarray(arc.u(np.unique(np.concatenate([left, jumps]))), dtype=float))
        xi = np.maximum(xi, extra.max(axis=0))
    # A sampled engine checks the guard every Ts only: |x~_i| <= delta + Ts sup|u_i|.
    Ts = 0.0
    if getattr(arc, "engine", None) == "sampled":
        Ts = float(getattr(arc, "options", {}).get("Ts", 0.0) or 0.0)
    overshoot = Ts * float(np.max(xi))
    delta_eff = None if thr_sup is None else thr_sup + overshoot

    ub: UltimateBound | None = None
    traj: TrajectoryBoundCheck | None = None
    # a blown-up arc (|u| not finite) gives no finite error term: no bound is formed
    if cert.holds and delta_eff is not None and math.isfinite(delta_eff):
        ub = ultimate_bound(net, cert, delta_eff, c1, e0=e0)
        traj = check_error_bound(net, ub, t, e, x - xs, cd, W)
    t0 = lap("bound", t0)

    def refine(i: int, ta: float, tb: float) -> float:
        grid = np.linspace(ta, max(ta, tb - 1e-12), 513)
        return float(np.max(np.abs(np.asarray(arc.u(grid))[:, i])))

    xi_a = apriori_xi(net, hi, delta_eff, ub.v, ub.sup_v) if ub is not None else None
    ev = arc.events
    zeno = zeno_report(
        ev.time,
        ev.node,
        net.n,
        delta,
        T,
        xi,
        xi_apriori=xi_a,
        slopes=getattr(ev, "slope", None),
        event_x=getattr(ev, "x", None),
        refine=refine,
        x0=x0,
        guard_tol=overshoot,
        min_run=opts.zeno_min_run,
        max_ratio=opts.zeno_max_ratio,
    )
    trig = None
    if not paper_rule:
        trig = check_trigger_bounds(arc, rule, min_run=opts.zeno_min_run, max_ratio=opts.zeno_max_ratio)
    if xi_a is not None and paper_rule:
        checks.append(
            ConditionCheck.le(
                "zeno.xi_apriori",
                float(np.max(xi / xi_a)),
                1.0,
                rtol=1e-9,
                evidence=Evidence.CERTIFIED,
                equation="zeno_first_bound",
                detail="measured sup|x_i'| / a-priori xi_i (box + ultimate bound), must be <= 1",
            )
        )
    t0 = lap("zeno", t0)
    sym = check_error_dynamics(net) if net.n <= opts.symbolic_max_n else None
    t0 = lap("symbolic", t0)

    checks += spec.checks()
    checks += gao.checks(L_bound=box_d.L_cert)
    checks += box_d.checks() + box_s.checks()
    checks.append(cert.check())
    checks.append(
        ConditionCheck.le(
            "certificate.cross_check",
            abs(cert.rate - cross),
            1e-6 * max(cert.rate, 1e-300) + 1e-12,
            evidence=Evidence.MEASURED,
            equation="exponential_stability",
            detail=f"{cert.method} rate {cert.rate:.8g} vs {other} rate {cross:.8g}",
        )
    )
    checks.append(
        ConditionCheck.ge(
            "certificate.vs_trajectory",
            spec.sigma_s,
            cert.rate,
            rtol=1e-9,
            evidence=Evidence.MEASURED,
            equation="Collatz-Wielandt",
            detail="trajectory sigma_s must be >= the box's certified rate",
        )
    )
    if traj is not None:
        checks += traj.checks()
    checks += zeno.checks() if trig is None else trig.checks()
    if sym is not None:
        checks.append(
            ConditionCheck(
                "symbolic.error_dynamics",
                sym.holds,
                0.0,
                0.0,
                0.0,
                "==",
                Evidence.CERTIFIED,
                "node_base_error_dynamics = error_dynamics",
                "sympy: e' from control_signal equals -F e + F x~ - 1 c' for this graph",
            )
        )
    second = t >= T / 2
    meta = {
        "scenario": getattr(arc, "scenario_name", None),
        "law": law.label(),
        "n": net.n,
        "m": net.m,
        "delta": delta,
        "trigger": rule.label(),
        "delta_effective": delta_eff,
        "engine": getattr(arc, "engine", None),
        "Ts": Ts or None,
        "t_final": T,
        **run_meta,
        "lo": lo,
        "hi": hi,
        "c1": c1,
        "jumps": int(jumps.size),
        "events": int(len(ev.time)),
        "samples": int(t.size),
        "tau": tau_eff,
        "solver": spec.solver_detail,
        "max_abs_e_second_half": float(np.max(np.abs(e[second]))) if second.any() else None,
        "timings_s": timings,
        "wall_s": time.perf_counter() - wall0,
        "reconstruction_note": "graphs, initial states, horizon and command filter are this "
        "project's reconstruction (docs/model.md), not given by the paper",
    }
    return VerifyReport(
        meta=meta,
        checks=checks,
        spectrum=spec,
        gao=gao,
        box_directed=box_d,
        box_symmetric=box_s,
        certificate=cert,
        certificate_cross_rate=float(cross),
        ultimate=ub,
        trajectory=traj,
        zeno=zeno,
        symbolic=sym,
        options=opts,
        trigger=trig,
    )


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def main_verify(arc: Any, out_dir: str | Path, **options: Any) -> VerifyReport:
    """Verify ``arc``, print the report, write ``out_dir/verify.json`` and the figures.

    Parameters
    ----------
    arc : hybrid_oc.HybridArc
    out_dir : str or Path
        Created if missing.
    **options
        Keyword options of :func:`verify_arc` (unknown names raise ``TypeError``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report = verify_arc(arc, **options)
    print(report.format_table())
    from hybrid_oc.conditioning import assess

    cond = assess(arc)
    print("\nConditioning of the event sequence")
    print(cond.format_table())
    path = out / "verify.json"
    doc = report.to_dict(series=False)
    doc["conditioning"] = cond.to_dict()
    tmp = path.with_name(path.name + ".tmp")
    try:  # written beside and renamed: an interruption leaves no truncated verify.json
        with tmp.open("w") as fh:
            json.dump(doc, fh, indent=1, allow_nan=False, default=_json_safe)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    figs = report.plot(out)
    print(f"\nwrote {path} and {len(figs)} figures to {out}")
    return report
