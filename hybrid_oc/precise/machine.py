"""State of the precise engine: the exact engine's closed forms, in ``mpmath`` numbers.

This is the method of :mod:`hybrid_oc.closedform` (docs/numerics.md, "Exact engine")
carried out at ``digits`` decimal digits:

* every directed edge keeps an anchor and the coefficients of its filters' closed form,
  built from the law's own construction in the mp number type
  (:meth:`hybrid_oc.coupling.CouplingLaw.filter_closed_form_parts`,
  ``aij_dynamics``, ``thetaij_dynamics``, ``edge_weight_dynamics``,
  ``gamma_update_rule``) and the law's inputs (:meth:`~hybrid_oc.coupling.CouplingLaw.filter_inputs`
  with ``num``);
* the command on the current half period is the command's closed form in mp
  (:meth:`hybrid_oc.command.FilteredSquareWave.expansion`);
* each node's ``u_i = sum_e a_e (w_e + k_i c)`` (``control_signal`` multiplied out with
  the offsets of :func:`hybrid_oc.flow.edge_offsets`) is an exponential polynomial of the
  time since the node's anchor, and ``x_i = x_i(anchor) + int u_i`` (``node_dynamics``)
  its closed-form integral;
* the next crossing of ``|x_i - xs_i| = delta`` (``outer_event_rule``) is found by a
  certified search: safe steps from a bound on ``|u_i'|`` and Newton's method where
  ``x_i - xs_i`` is monotone, never past the first crossing
  (:meth:`PreciseMachine.predict`);
* Remark 3 mirrors and Remark 4 ``max`` weights are read from the dynamic edges; the kinks
  of a ``max`` are located by exact root isolation in mp (:func:`hybrid_oc.precise.expoly.roots`);
* the jump map is :func:`hybrid_oc.discrete.apply_broadcasts_in_place` itself, on an
  object array of mp broadcasts, with thresholds and tolerance ``10^-(digits-10)`` in mp.

The bounds of the safe steps are computed in double precision from the mp coefficients
and inflated (relative ``1e-9``): a bound only has to be an upper bound.
"""

from __future__ import annotations

import heapq
import math
from typing import Any

import numpy as np

from hybrid_oc.automaton import HybridAutomaton
from hybrid_oc.coupling import HELD
from hybrid_oc.discrete import WorkingDiscreteState, _update_rows, apply_broadcasts_in_place
from hybrid_oc.errors import ConfigError, SimulationError
from hybrid_oc.precise import expoly as mpe
from hybrid_oc.precise.numbers import MPNumbers
from hybrid_oc.precise.options import PreciseOptions

__all__ = ["CHECK", "CROSS", "KINK", "PreciseMachine"]

CROSS, CHECK, KINK = 0, 1, 2
_INFLATE = 1.0 + 1e-9


class _MPThresholds:
    """The law, with its thresholds read as exact decimals (the jump map's view)."""

    def __init__(self, law: Any, nums: MPNumbers) -> None:
        self._law = law
        self._nums = nums

    def thresholds(self, delta: Any) -> dict:
        return {k: self._nums.num(v, k) for k, v in self._law.thresholds(float(delta)).items()}

    def __getattr__(self, name: str) -> Any:
        return getattr(self._law, name)


class _NodeForm:
    """``e(s) = x_i - xs_i`` and ``u_i(s)`` of one node interval (``s`` since the anchor)."""

    __slots__ = ("affine", "bound", "e0", "groups")

    def __init__(self, e0: Any, groups: list, bound: list, affine: Any) -> None:
        self.e0 = e0  # constant of e (x anchor - xs + sum of the integral constants)
        self.groups = groups  # [(lam, P (u), Q (x))]
        self.bound = bound  # [(lam float, [|coef| of u' per power] float)]
        self.affine = affine  # u constant: its value, else None


class PreciseMachine:
    """Per-node and per-edge closed forms in ``mpmath``, the event queue, the jump map.

    Parameters
    ----------
    aut : HybridAutomaton
        The closed loop (command with an ``expansion`` method: ``FilteredSquareWave`` or
        ``Constant``).
    x0 : list of mpf
        Exact initial states.
    horizon : mpf
    opts : PreciseOptions
    nums : MPNumbers
    """

    def __init__(self, aut: HybridAutomaton, x0: list, horizon: Any, opts: PreciseOptions, nums: MPNumbers):
        cmd = aut.command
        if not callable(getattr(cmd, "expansion", None)):
            raise ConfigError(
                "the precise engine needs a closed-form command (FilteredSquareWave or Constant); "
                f"got `command` {type(cmd).__name__}. Use engine='continuous' for this command."
            )
        self.aut = aut
        self.nums = nums
        self.opts = opts
        net = aut.network
        self.net = net
        self.n, self.m = net.n, net.m
        law = aut.law
        self.law = law
        self.law_mp = _MPThresholds(law, nums)
        num = nums.num
        self.delta = num(aut.delta, "delta")
        self.thresholds = self.law_mp.thresholds(self.delta)
        self.horizon = horizon
        self.rtol = nums.rtol
        self.tie_abs = self.delta * self.rtol
        # safe steps below this (relative to t) count as stalled
        self.xtol_rel = nums.mpf(10) ** (-(nums.digits - 6))
        # Newton stops at a step of 10^-(digits-2) t or a residual of 10^-(digits-2) delta:
        # the broadcast value x_i(t*) is then xs_i +- delta to ~10^-(digits-2) delta, eight
        # digits below the tie tolerance, so the delta lattice survives thousands of events
        self.newton_xtol = nums.mpf(10) ** (-(nums.digits - 2))
        self.newton_ftol = self.delta * nums.mpf(10) ** (-(nums.digits - 2))
        self.k = [int(v) for v in net.k]
        self.indptr = net.indptr.tolist()
        self.src = net.src.tolist()
        self.dst = net.dst.tolist()
        self.rev = net.rev.tolist()
        roles = aut.roles
        role = [0] * self.m
        for e in roles.mirror.tolist():
            role[e] = 1
        for e in roles.maxrule.tolist():
            role[e] = 2
        self.role = role
        self.own = roles.dynamic
        # ---- the law's closed form in mp: forms[mode][var] = {lam: [input vector per power]}
        eye = np.empty((5, 5), dtype=object)
        for r in range(5):
            for c in range(5):
                eye[r, c] = nums.one if r == c else nums.zero
        # close but distinct filter rates: the Taylor rewriting's truncation error stays
        # below this precision
        parts = law.filter_closed_form_parts(eye=eye, num=num, tol=num(10) ** -(nums.digits + 5))
        self.forms: dict[int, list[dict]] = {}
        for mode, variables in parts.items():
            self.forms[mode] = []
            for part in variables:
                g: dict = {}
                for (lam, p), vec in part.items():
                    poly = g.setdefault(lam, [])
                    while len(poly) <= p:
                        poly.append([nums.zero] * 5)
                    poly[p] = [a + b for a, b in zip(poly[p], list(vec), strict=True)]
                self.forms[mode].append(g)
        rates = [lam for f in self.forms.values() for var in f for lam in var if lam != 0]
        self.lam_min = min(rates) if rates else None
        ones = np.ones(self.m, dtype=bool)
        self.moving = (
            (law.filter_modes(self.own, ones) != HELD) | (law.filter_modes(self.own, ~ones) != HELD)
        ).tolist()
        kw = opts.kink_window if opts.kink_window is not None else (nums.digits + 5) * math.log(10.0)
        self.kink_window = nums.num(kw)
        # ---- command switches (mp), generic over the command's closed form
        self.switches: list = []
        self._cmd_starts: list = []  # the command's filter states per half period (mp)
        tt = nums.zero
        while True:
            _, te = cmd.expansion(tt, num=num, exp=nums.exp, starts=self._cmd_starts)
            if not te < horizon:
                break
            self.switches.append(te)
            tt = te
        self._cmd_cache: tuple | None = None
        # ---- discrete state (object array of mp broadcasts), R and A from xs(0)
        xs0 = np.empty(self.n, dtype=object)
        xs0[:] = list(x0)
        self.disc = WorkingDiscreteState(
            xs=xs0,
            phi=np.zeros(self.m, dtype=np.int64),
            excluded=np.zeros(self.m, dtype=bool),
            recording=np.zeros(self.n, dtype=bool),
            active=np.zeros(self.n, dtype=bool),
            low=np.zeros(self.m, dtype=bool),
        )
        _update_rows(net, self.law_mp, self.delta, self.disc, np.arange(self.n), None, rtol=self.rtol)
        # ---- edges
        a0 = num(law.initial_weight(), "a0")
        g0 = num(law.initial_gamma(), "gamma")
        self.edge_anchor = [nums.zero] * self.m
        self.edge_state = [[g0, a0, a0] for _ in range(self.m)]  # (gamma, theta, a)
        self.edge_forms: list = [None] * self.m  # per edge [gamma, theta, a] grouped EPs
        self.edge_coefs(list(range(self.m)))
        # ---- nodes
        self.node_anchor = [nums.zero] * self.n
        self.x_anchor = list(x0)
        self.node_forms: list = [None] * self.n
        self.valid_until = [horizon] * self.n
        self.version = [0] * self.n
        self.node_steps = [0] * self.n
        self.queue: list = []
        self.seq = 0
        self.maxpick = [-1] * self.m
        deps: list[list[int]] = [[] for _ in range(self.n)]
        for e in range(self.m):
            if role[e]:
                deps[self.dst[e]].append(self.src[e])
        self.deps = deps
        self.stats = {
            "predictions": 0,
            "safe_steps": 0,
            "newton_advances": 0,
            "root_solves": 0,
            "newton_iterations": 0,
            "evaluations": 0,
            "kink_searches": 0,
            "node_recomputes": 0,
        }
        self.grazing: list = []

    # ------------------------------------------------------------------ helpers
    def out_edges(self, i: int) -> range:
        return range(self.indptr[i], self.indptr[i + 1])

    def push(self, t: Any, kind: int, i: int) -> None:
        self.seq += 1
        heapq.heappush(self.queue, (t, kind, self.seq, i, self.version[i]))

    def command_at(self, t: Any) -> tuple[dict, Any]:
        if self._cmd_cache is None or self._cmd_cache[0] != t:
            ep, te = self.aut.command.expansion(t, num=self.nums.num, exp=self.nums.exp, starts=self._cmd_starts)
            g = mpe.grouped({k: v for k, v in ep.items() if v != 0})
            self._cmd_cache = (t, g, te)
        return self._cmd_cache[1], self._cmd_cache[2]

    # ------------------------------------------------------------------ edges
    def edge_coefs(self, E: list[int]) -> None:
        """Closed-form coefficients of edges ``E`` from their anchor states and targets."""
        if not E:
            return
        Ea = np.asarray(E, dtype=np.int64)
        anchor = np.empty((len(E), 3), dtype=object)
        for q, e in enumerate(E):
            anchor[q, :] = self.edge_state[e]
        inp = self.law.filter_inputs(anchor, self.disc.low[Ea], num=self.nums.num)
        modes = self.law.filter_modes(self.own[Ea], self.disc.active[self.aut.network.src[Ea]])
        for q, e in enumerate(E):
            x = list(inp[q])
            fm = self.forms[int(modes[q])]
            out = []
            for var in fm:
                g = {}
                for lam, vecs in var.items():
                    poly = [
                        sum((a * b for a, b in zip(v, x, strict=True) if a != 0), self.nums.zero)
                        for v in vecs
                    ]
                    poly = mpe.trim(poly)
                    if poly:
                        g[lam] = poly
                out.append(g)
            self.edge_forms[e] = out

    def edge_state_at(self, e: int, t: Any) -> list:
        s = t - self.edge_anchor[e]
        return [mpe.evaluate(g, s, self.nums.exp) for g in self.edge_forms[e]]

    def move_edge_anchors(self, E: list[int], t: Any) -> list[int]:
        """Evaluate the states of the moving edges among ``E`` at ``t`` and anchor them there."""
        moved = []
        for e in E:
            if self.moving[e] and self.edge_anchor[e] != t:
                self.edge_state[e] = self.edge_state_at(e, t)
                self.edge_anchor[e] = t
                moved.append(e)
        return moved

    def weight_form(self, e: int) -> dict:
        """Closed form of the weight *state* of edge ``e`` (in the time since its anchor)."""
        return self.edge_forms[e][2]

    # ------------------------------------------------------------------ Remark 4 max
    def pick_max(self, row: int) -> tuple[int, list[int]]:
        """Maximiser of ``a_row,r`` at the common anchor (value, then derivatives)."""
        cands = list(self.out_edges(row))
        forms = [self.weight_form(e) for e in cands]
        best = list(range(len(cands)))
        scale = max((abs(c) for f in forms for p in f.values() for c in p), default=self.nums.one)
        lam_max = max([self.nums.one, *[lam for f in forms for lam in f]])
        der = forms
        for k in range(6):
            vals = [sum((p[0] for p in der[b].values() if p), self.nums.zero) for b in best]
            top = max(vals)
            tol = self.rtol * scale * lam_max**k
            best = [b for b, v in zip(best, vals, strict=True) if v >= top - tol]
            if len(best) == 1:
                break
            der = [mpe.derivative(f) for f in der]
        return cands[best[0]], cands

    def kink(self, chosen: int, cands: list[int], s_hi: Any) -> Any:
        """First ``s`` in ``(0, s_hi]`` where a candidate overtakes ``chosen`` (inf if none)."""
        self.stats["kink_searches"] += 1
        nums = self.nums
        fc = self.weight_form(chosen)
        scale = max((abs(c) for p in fc.values() for c in p), default=nums.one)
        tiny = nums.mpf(10) ** (-(nums.digits - 12))
        first = nums.inf
        for r in cands:
            if r == chosen:
                continue
            d: dict = {}
            mpe.add_into(d, fc)
            mpe.add_into(d, self.weight_form(r), -nums.one)
            d = {lam: mpe.trim(p) for lam, p in d.items()}
            if all(abs(c) <= self.rtol * scale for p in d.values() for c in p):
                continue  # the same function to working precision
            c0 = d[nums.zero][0] if d.get(nums.zero) else nums.zero
            neg = nums.zero
            for lam, p in d.items():
                if lam == 0:
                    continue
                for q, c in enumerate(p):
                    peak = (nums.mpf(q) / lam) ** q * nums.exp(-q) if q else nums.one
                    if c < 0:
                        neg += c * peak
            if c0 + neg > 0 or (neg == 0 and c0 >= 0):
                continue
            for rt in mpe.roots([(lam, p) for lam, p in d.items() if p], nums.zero, s_hi, nums):
                if rt > tiny:
                    first = min(first, rt)
                    break
        return first

    # ------------------------------------------------------------------ nodes
    def node_eval(self, i: int, s: Any) -> tuple[Any, Any]:
        """``(x_i - xs_i, u_i)`` at ``s`` after node ``i``'s anchor."""
        self.stats["evaluations"] += 1
        f = self.node_forms[i]
        e = f.e0
        u = self.nums.zero
        exp = self.nums.exp
        for lam, P, Q in f.groups:
            pu = P[-1]
            for c in reversed(P[:-1]):
                pu = pu * s + c
            px = Q[-1]
            for c in reversed(Q[:-1]):
                px = px * s + c
            if lam == 0:
                u += pu
                e += px
            else:
                ex = exp(-lam * s)
                u += pu * ex
                e += px * ex
        return e, u

    def x_at(self, i: int, t: Any) -> Any:
        if self.node_forms[i] is None:  # before the first anchoring
            return self.x_anchor[i]
        e, _ = self.node_eval(i, t - self.node_anchor[i])
        return e + self.disc.xs[i]

    def recompute(self, nodes: list[int], t: Any, known: dict | None = None) -> None:
        """Re-anchor the closed forms of ``nodes`` at ``t`` and re-predict their crossings."""
        if not nodes:
            return
        nums = self.nums
        self.stats["node_recomputes"] += len(nodes)
        known = known or {}
        xnew = {i: known[i] if i in known else self.x_at(i, t) for i in nodes}
        for i in nodes:
            self.node_anchor[i] = t
            self.x_anchor[i] = xnew[i]
            self.node_steps[i] = 0
        read: set[int] = set()
        for i in nodes:
            for e in self.out_edges(i):
                r = self.role[e]
                if r == 0:
                    read.add(e)
                elif r == 1:
                    read.add(self.rev[e])
                else:
                    read.update(self.out_edges(self.dst[e]))
        moved = self.move_edge_anchors(sorted(read), t)
        self.edge_coefs(moved)
        xs = self.disc.xs
        kinks: dict[int, Any] = {}
        for i in nodes:
            SW: dict = {}
            DA: dict = {}
            for e in self.out_edges(i):
                r = self.role[e]
                if r == 0:
                    W = self.weight_form(e)
                elif r == 1:
                    W = self.weight_form(self.rev[e])
                else:
                    chosen, cands = self.pick_max(self.dst[e])
                    self.maxpick[e] = chosen
                    W = self.weight_form(chosen)
                    if self.lam_min is not None:
                        s_hi = min(self.kink_window / self.lam_min, self.horizon - t)
                        if s_hi > 0:
                            kinks[i] = min(kinks.get(i, nums.inf), self.kink(chosen, cands, s_hi))
                j = self.dst[e]
                w = -((xs[i] - xs[j]) + self.k[i] * xs[i])  # edge_offsets: u_i = sum_e a_e (w_e + k_i c)
                mpe.add_into(SW, W, w)
                if self.k[i]:
                    mpe.add_into(DA, W)
            end = self.horizon
            if self.k[i]:
                C, t_end = self.command_at(t)
                mpe.add_into(SW, mpe.mul(DA, C), nums.mpf(self.k[i]))
                end = min(end, t_end)
            self.node_forms[i] = self._node_form(i, SW)
            self.version[i] += 1
            if i in kinks and kinks[i] != nums.inf and t + kinks[i] < end:
                end = t + kinks[i]
                self.push(end, KINK, i)
            self.valid_until[i] = end
        for i in nodes:
            self.predict(i, t)

    def _node_form(self, i: int, U: dict) -> _NodeForm:
        """``u_i`` (grouped EP) -> the node's closed form, dropping terms below
        ``10^-(digits+8) delta`` for all ``s >= 0``."""
        nums = self.nums
        cut = nums.mpf(10) ** (-(nums.digits + 8)) * self.delta
        kept: dict = {}
        for lam, poly in U.items():
            p2 = []
            for p, c in enumerate(poly):
                if c == 0:
                    p2.append(c)
                    continue
                if lam != 0:
                    cap = math.factorial(p) / lam ** (p + 1)
                    peak = (nums.mpf(p) / lam) ** p * nums.exp(-p) if p else nums.one
                    if abs(c) * max(cap, peak * (1 + lam)) <= cut:
                        c = c * 0
                p2.append(c)
            p2 = mpe.trim(p2)
            if p2:
                kept[lam] = p2
        K, X = mpe.integral(kept)
        e0 = self.x_anchor[i] - self.disc.xs[i] + (K if K is not None else nums.zero)
        groups = []
        for lam in sorted(kept):
            P = kept[lam]
            Q = X.get(lam, [])
            n_ = max(len(P), len(Q))
            P = P + [nums.zero] * (n_ - len(P))
            Q = Q + [nums.zero] * (n_ - len(Q))
            groups.append((lam, P, Q))
        bound = []
        for lam, poly in mpe.derivative(kept).items():
            bound.append((float(lam), [abs(float(c)) * _INFLATE for c in poly]))
        affine = None
        if not kept:
            affine = nums.zero
        elif len(kept) == 1 and nums.zero in kept and len(kept[nums.zero]) == 1:
            affine = kept[nums.zero][0]
        return _NodeForm(e0, groups, bound, affine)

    # ------------------------------------------------------------------ crossing search
    def _bound(self, i: int, s1: float, s2: float) -> float:
        """``B2 >= max |u_i'|`` on ``[s1, s2]`` (double precision, inflated)."""
        b = 0.0
        for lam, coefs in self.node_forms[i].bound:
            if lam == 0.0:
                for p, c in enumerate(coefs):
                    b += c * (s2**p if p else 1.0)
                continue
            e1 = math.exp(-lam * s1)
            e2 = math.exp(-lam * s2)
            for p, c in enumerate(coefs):
                if c == 0.0:
                    continue
                pk = p / lam
                if pk <= s1:
                    v = (s1**p if p else 1.0) * e1
                elif pk >= s2:
                    v = (s2**p if p else 1.0) * e2
                else:
                    v = pk**p * math.exp(-p)
                b += c * v
        return b * _INFLATE + 1e-300

    def predict(self, i: int, t_from: Any) -> None:
        """Push node ``i``'s next crossing (or a check point) after ``t_from``.

        From a point certified crossing-free, with ``e = x_i - xs_i``, ``v = u_i`` and
        ``B2 >= |u_i'|`` on the look-ahead: where ``|v| > B2 h`` the error is monotone and
        the Newton point either brackets the only crossing (refined by safeguarded Newton)
        or is crossing-free; elsewhere a safe step ``|e| + |v| h + B2 h^2/2 < delta``.
        """
        st = self.stats
        st["predictions"] += 1
        nums = self.nums
        delta = self.delta
        ta = self.node_anchor[i]
        s = t_from - ta
        s_end = self.valid_until[i] - ta
        f = self.node_forms[i]
        if f.affine is not None:
            c = f.affine
            if c == 0:
                return
            e0 = f.e0
            root = ((delta if c > 0 else -delta) - e0) / c
            if root < s_end:
                st["root_solves"] += 1
                self.push(ta + max(root, s), CROSS, i)
            return
        e, v = self.node_eval(i, s)
        for _ in range(self.opts.budget):
            if s >= s_end:
                return
            self.node_steps[i] += 1
            if self.node_steps[i] > self.opts.max_steps:
                raise SimulationError(
                    f"the precise crossing search of node {i} took more than max_steps={self.opts.max_steps} "
                    f"steps after t = {nums.text(ta, 20)}: a near-grazing contact; raise `max_steps`."
                )
            av = abs(v)
            sig = 1 if (v > 0 or (v == 0 and e >= 0)) else -1
            dist = delta - sig * e
            if dist <= 0:
                self.push(ta + s, CROSS, i)
                return
            hn = dist / av if av != 0 else nums.inf
            hb = min(hn * nums.mpf(1.25), s_end - s)
            s_f, hb_f = float(s), float(hb)
            B2 = self._bound(i, s_f, s_f + hb_f)
            if float(av) > B2 * hb_f * _INFLATE:
                st["newton_advances"] += 1
                s_try = s + min(hn, hb)
                if not (s_try > s):
                    self.push(ta + s, CROSS, i)
                    return
                e2, v2 = self.node_eval(i, s_try)
                f2 = sig * e2 - delta
                if f2 >= 0:
                    root = self._newton(i, s, s_try, sig, f2, sig * v2)
                    self.push(ta + root, CROSS, i)
                    return
                s, e, v = s_try, e2, v2
                continue
            st["safe_steps"] += 1
            g = delta - abs(e)
            gf, avf = float(g), float(av)
            if B2 > 0:
                h = 2.0 * gf / (avf + math.sqrt(avf * avf + 2.0 * B2 * gf))
            else:
                h = gf / avf if avf > 0 else math.inf
            h = nums.mpf(h * (1.0 - 1e-9))
            h = min(h, hb)
            if not (h > self.xtol_rel * max(nums.one, abs(ta + s))):
                if g <= self.tie_abs:  # touches the band edge to working precision: a grazing event
                    self.grazing.append((ta + s, i))
                    self.push(ta + s, CROSS, i)
                    return
                raise SimulationError(
                    f"the precise crossing search of node {i} stalled at t = {nums.text(ta + s, 20)} "
                    f"(guard gap {float(g):.3g}, slope {float(v):.3g}): a grazing contact."
                )
            s = s + h
            e, v = self.node_eval(i, s)
        self.push(ta + s, CHECK, i)

    def _newton(self, i: int, lo: Any, hi: Any, sig: int, f_hi: Any, fp_hi: Any) -> Any:
        """Root of ``sig (x_i - xs_i) - delta`` (increasing) in ``[lo, hi]``; the bracket
        always holds the root."""
        st = self.stats
        st["root_solves"] += 1
        nums = self.nums
        delta = self.delta
        xtol = self.newton_xtol * max(nums.one, abs(self.node_anchor[i] + hi))
        ftol = self.newton_ftol
        if f_hi <= ftol:
            return hi
        s = hi - f_hi / fp_hi if fp_hi > 0 else (lo + hi) / 2
        if not (lo < s < hi):
            s = (lo + hi) / 2
        for _ in range(20 * nums.digits):
            st["newton_iterations"] += 1
            ee, vv = self.node_eval(i, s)
            fv = sig * ee - delta
            fp = sig * vv
            if abs(fv) <= ftol:
                return s
            if fv < 0:
                lo = s
            else:
                hi, f_hi, fp_hi = s, fv, fp
            s_new = s - fv / fp if fp > 0 else (lo + hi) / 2
            if not (lo < s_new < hi):
                s_new = hi - f_hi / fp_hi if fp_hi > 0 else (lo + hi) / 2
                if not (lo < s_new < hi):
                    s_new = (lo + hi) / 2
            if abs(s_new - s) <= xtol or hi - lo <= xtol:
                return min(max(s_new, lo), hi)
            s = s_new
        return s

    # ------------------------------------------------------------------ jumps
    def jump(self, nodes: list[int], t: Any, own: dict | None = None) -> tuple[list, list]:
        """Jump of ``nodes`` (ascending) at ``t``: ``(broadcast values, slopes)``.

        ``own`` maps a node to its own crossing time when it differs from ``t`` by no more
        than the tie tolerance (a true simultaneous crossing): its broadcast value and
        slope are taken there, so that ``xs_i`` moves by ``delta`` to working precision,
        as in exact arithmetic, instead of by ``delta - slope (t_i - t)``.
        """
        own = own or {}
        vals, slopes = [], []
        for i in nodes:
            e, u = self.node_eval(i, own.get(i, t) - self.node_anchor[i])
            vals.append(e + self.disc.xs[i])
            slopes.append(u)
        R = sorted(set(nodes) | {self.dst[e] for i in nodes for e in self.out_edges(i)})
        ER = [e for r in R for e in self.out_edges(r) if self.moving[e]]
        self.move_edge_anchors(ER, t)  # states at t under the old targets
        disc = self.disc
        Ra = np.asarray(R, dtype=np.int64)
        ERa = np.asarray(ER, dtype=np.int64)
        act_old = disc.active[Ra].copy()
        low_old = disc.low[ERa].copy() if ER else np.zeros(0, bool)
        values = np.empty(len(nodes), dtype=object)
        values[:] = vals
        apply_broadcasts_in_place(self.net, self.law_mp, self.delta, disc, nodes, values, rtol=self.rtol)
        changed = set(Ra[disc.active[Ra] != act_old].tolist())
        if ER:
            changed |= set(self.aut.network.src[ERa[disc.low[ERa] != low_old]].tolist())
        self.edge_coefs(ER)
        affected = set(R)
        for r in changed:
            affected.update(self.deps[r])
        self.recompute(sorted(affected), t, known=dict(zip(nodes, vals, strict=True)))
        return vals, slopes

    def switch(self, t: Any) -> None:
        """Command switch: re-anchor the leaders."""
        self.recompute([i for i in range(self.n) if self.k[i]], t)

    def rekink(self, i: int, t: Any) -> None:
        """A Remark 4 ``max`` kink of node ``i``: re-anchor it (a new maximiser)."""
        self.recompute([i], t)

    # ------------------------------------------------------------------ threshold tests
    def threshold_margins(self, edges: list[int]) -> list[tuple[int, str, Any]]:
        """``(e, threshold name, (|xs_i - xs_j| - thr) / thr)`` for the given edges."""
        xs = self.disc.xs
        out = []
        for e in edges:
            diff = abs(xs[self.src[e]] - xs[self.dst[e]])
            for name, thr in self.thresholds.items():
                out.append((e, name, (diff - thr) / thr))
        return out
