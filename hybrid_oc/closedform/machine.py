"""The exact engine's state: per-node closed forms between broadcasts.

Between two broadcasts every target of the flow is constant, so each node's control
``u_i`` (``control_signal``, multiplied out with :func:`hybrid_oc.flow.edge_offsets`) is an
exponential polynomial of the time since the node's *anchor*, and
``x_i = x_i(anchor) + int u_i`` follows with incomplete gamma functions. Every closed form
is expanded around its own anchor, never around ``t = 0``.

After a jump of nodes ``J`` at ``t*``:

1. the weight states of the rows ``R = J + N(J)`` (the only rows the jump map can
   change) are re-anchored at ``t*`` with the old targets, then the jump map runs;
2. the nodes re-anchored are ``R`` plus every node whose *algebraic* weight reads a row
   of ``R`` whose targets actually changed (a leader, Remark 3, or a leaf, Remark 4, next
   to it). Every other closed form stays exact.

The same class serves the engine (with predictions, :mod:`~hybrid_oc.closedform.crossing`)
and the replay of an exact arc (no predictions), through the same code path, so a replay
reproduces the run bit for bit. The metric integral ``int |u|^2`` is closed-form: the Gram
matrix of each node interval's basis.

Two implementations of the hot paths share this state (the same arrays): the
pure-Python reference below and the compiled kernels of
:mod:`hybrid_oc.closedform.kernels` (``ExactOptions(compiled=True)``, the default), which
repeat its operations in the same order and give the same results bit for bit.
The kernels implement the paper's constant broadcast rule only; any other rule with a
closed form (:mod:`hybrid_oc.trigger`: a constant rule with another ``delta``, the
exponential and the relative rule) runs on the Python reference, with a threshold piece
per node (:meth:`ClosedFormMachine._threshold_pieces`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from hybrid_oc.automaton import HybridAutomaton
from hybrid_oc.closedform.command import CommandExpansion
from hybrid_oc.closedform.crossing import CrossingSearch, ExponentialPiece, LeaderRelativePiece, stalled_error
from hybrid_oc.closedform.edges import EdgeFilterForms
from hybrid_oc.closedform.history import AnchorLog
from hybrid_oc.closedform.options import ExactOptions
from hybrid_oc.closedform.queue import KINK, EventQueue
from hybrid_oc.discrete import apply_broadcasts_in_place
from hybrid_oc.errors import ConfigError
from hybrid_oc.expoly import Basis, int_power, product_keys, reg_gamma
from hybrid_oc.flow import edge_offsets

__all__ = ["ClosedFormMachine"]


class ClosedFormMachine(EdgeFilterForms, CrossingSearch):
    """State of the exact engine: per-node closed forms, per-edge filter states, queue.

    Used both by :func:`hybrid_oc.engines.exact.simulate_exact` (with predictions) and by
    :class:`hybrid_oc.trajectories.ExactTrajectory` (replay of the logged operations, no
    predictions).
    """

    def __init__(self, aut: HybridAutomaton, x0: Any, horizon: float, opts: ExactOptions, *, predict: bool):
        self.aut = aut
        net = aut.network
        self.net = net
        self.law = aut.law
        self.horizon = float(horizon)
        self.opts = opts
        self.predict_on = predict
        self.delta = aut.delta
        # The paper's constant rule runs with thr_piece None (both loops); any other rule
        # (closed form: hybrid_oc.trigger.TriggerRule.closed_form_kind) on the Python loop
        # with a threshold piece per node (closedform/crossing.py).
        self.rule = aut.trigger
        self.general_rule = not aut.constant_trigger
        if self.general_rule and self.rule.closed_form_kind not in ("constant", "exponential", "piecewise_constant"):
            raise ConfigError(
                f"`trigger`: the exact engine has no closed form for the rule {self.rule.label()!r} "
                f"(it runs constant, exponential and relative); use the continuous or sampled engine."
            )
        use_compiled = bool(opts.compiled) and not self.general_rule
        self.thr_piece: list | None = [0.0] * aut.n if (self.general_rule and predict) else None
        self.command_ep = CommandExpansion(aut.command, self.horizon)
        n, m = net.n, net.m
        self.n, self.m = n, m
        y0, disc = aut.initial_state(x0)
        self.disc = disc.thaw()
        self._build_edge_forms()
        # u basis: weight basis and its products with the command basis
        ka, kc = self.weight_basis.keys, self.command_ep.keys
        pkeys, self.product_map = product_keys(ka, kc)
        self.u_basis = Basis(list(set(pkeys) | set(ka)))
        # re-index the product map onto the u basis
        pm = np.zeros((len(ka) * len(kc), self.u_basis.nb))
        for r, c in zip(*np.nonzero(self.product_map), strict=True):
            pm[r, self.u_basis.index[pkeys[c]]] = 1.0
        self.product_map = pm
        self.weight_in_u = np.array([self.u_basis.index[k] for k in ka], dtype=np.int64)
        nb = self.u_basis.nb
        nbw = self.weight_basis.nb
        # one record per node and one per edge (views below): what a jump touches of a
        # node or an edge lies in one or two cache lines
        self.node_records = np.zeros((n, 5 + nb))
        self.node_anchor = self.node_records[:, 0]
        self.x_anchor = self.node_records[:, 1]
        self.x_anchor[:] = np.asarray(y0[:n], dtype=float)
        self.valid_until = self.node_records[:, 2]
        self.valid_until[:] = self.horizon
        self.xs_built = self.node_records[:, 3]  # xs_i when node i's term list was built
        self.term_e0 = self.node_records[:, 4]  # x_i - xs_i at the anchor (compiled kernels)
        self.u_coef = self.node_records[:, 5:]
        self.version = np.zeros(n, dtype=np.int64)
        self.search_steps = np.zeros(n, dtype=np.int64)  # since the node's last re-anchoring
        self.maxpick = np.full(m, -1, dtype=np.int64)  # chosen candidate edge of max edges
        # edge filter states at their anchor times
        _, a, th, ga = aut.split(y0)
        self.edge_records = np.zeros((m, 4 + 3 * nbw))
        self.edge_anchor = self.edge_records[:, 0]
        self.anchor_state = self.edge_records[:, 1:4]
        self.anchor_state[:] = np.stack([ga, th, a], axis=1)
        self.gamma_coef = self.edge_records[:, 4 : 4 + nbw]
        self.theta_coef = self.edge_records[:, 4 + nbw : 4 + 2 * nbw]
        self.weight_coef = self.edge_records[:, 4 + 2 * nbw :]
        history = predict and opts.history
        self.node_log = AnchorLog(n, 1 + nb) if history else None
        self.edge_log = AnchorLog(m, 3 * self.weight_basis.nb) if history else None
        # filter mode * 2 + low of each edge's last record in the edge log: a re-anchoring
        # that keeps them restates the same closed form, and is not logged again
        self.edge_log_key = np.full(m, np.iinfo(np.int64).min, dtype=np.int64)
        if not use_compiled:  # the compiled path computes them in the kernels (no BLAS threads)
            self._edge_coefs(np.arange(m))
        # dependents: nodes whose algebraic weight reads row j
        roles = aut.roles
        alg = np.concatenate([roles.mirror, roles.maxrule]).astype(np.int64)
        self.role = np.zeros(m, dtype=np.int8)  # 0 dynamic/static, 1 mirror, 2 max
        self.role[roles.mirror] = 1
        self.role[roles.maxrule] = 2
        deps_rows = net.dst[alg]
        deps_nodes = net.src[alg]
        order = np.argsort(deps_rows, kind="stable")
        self.dep_nodes = deps_nodes[order]
        self.dep_ptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(deps_rows, minlength=n), out=self.dep_ptr[1:])
        self.any_alg = alg.size > 0
        self.queue = EventQueue()
        # per-node term lists for the scalar hot loop: a term whose contribution to x and
        # u stays below term_tol for all s >= 0 is dropped (it is below rounding)
        ub = self.u_basis
        with np.errstate(divide="ignore", invalid="ignore"):
            peak = np.where(ub.pos, (ub.pw / np.where(ub.pos, ub.lam, 1.0)) ** ub.pw * np.exp(-ub.pw), 1.0)
        self.term_cap = np.where(ub.pos, np.maximum(ub.fact, peak * (1.0 + ub.lam)), 0.0)
        self.term_tol = 1e-18 * self.delta
        self.lam_list = ub.lam.tolist()
        self.pw_list = [int(v) for v in ub.pw]
        self.fact_list = ub.fact.tolist()
        self.terms: list = [(0.0, [])] * n
        self.xs_built[:] = self.disc.xs
        self.stats = {
            "events": 0,
            "jumps": 0,
            "intervals": 1,
            "kinks": 0,
            "switches": 0,
            "node_recomputes": 0,
            "predictions": 0,
            "safe_steps": 0,
            "root_solves": 0,
            "newton_iterations": 0,
            "closed_form_evaluations": 0,
            "kink_searches": 0,
            "queue_compactions": 0,
        }
        # integrals
        self.effort = 0.0
        self._effort_buffer: list[tuple[np.ndarray, np.ndarray]] = []
        g2keys, self.effort_map = product_keys(self.u_basis.keys, self.u_basis.keys)
        self.effort_basis = Basis(g2keys)
        self.cmd_coef: np.ndarray | None = None
        self.cmd_end = -math.inf
        self.cmd_start = math.nan
        self._jump_map: Callable[..., None] = apply_broadcasts_in_place
        # the compiled kernels' state is built on first use (an arc evaluated from its
        # anchor logs builds a machine only for its bases)
        self.kstate = None
        self.compiled = use_compiled
        self.stats["compiled"] = int(self.compiled)
        self.phases: _PhaseClock | None = None
        self._clock0: tuple[int, float] | None = None
        if opts.profile and not self.compiled:
            self._instrument()

    def _use_kernels(self) -> bool:
        """Whether the compiled kernels run this machine (built on the first call)."""
        if self.compiled and self.kstate is None:
            self.compiled = self._build_kernels()
            self.stats["compiled"] = int(self.compiled)
            if self.compiled:
                self._k.k_edge_coefs_all(self.kstate)
                self.drain_logs()
            else:
                self._edge_coefs(np.arange(self.m))
            if self.opts.profile:
                if self.compiled:
                    self._clock0 = (self._k.k_cycles(), time.perf_counter())
                else:
                    self._instrument()
        return self.compiled

    def x_at(self, nodes: np.ndarray, t: float) -> np.ndarray:
        if self._use_kernels():
            nodes = np.ascontiguousarray(nodes, dtype=np.int64)
            x, u = np.empty(nodes.size), np.empty(nodes.size)
            self._k.k_eval_nodes(self.kstate, nodes, float(t), x, u)
            return x
        if nodes.size <= 32:
            xsb = self.xs_built
            ta = self.node_anchor
            return np.array([self.error_and_rate(i, t - ta[i])[0] + xsb[i] for i in nodes.tolist()])
        return self.x_dense(nodes, t)

    def x_dense(self, nodes: np.ndarray, t: float) -> np.ndarray:
        s = t - self.node_anchor[nodes]
        return self.x_anchor[nodes] + np.einsum("nb,nb->n", self.u_coef[nodes], self.u_basis.integrals(s))

    def u_at(self, nodes: np.ndarray, t: float) -> np.ndarray:
        s = t - self.node_anchor[nodes]
        return np.einsum("nb,nb->n", self.u_coef[nodes], self.u_basis.values(s))

    def error_and_rate(self, i: int, s: float) -> tuple[float, float]:
        """``(x_i - xs_i, u_i)`` at ``s`` after node ``i``'s anchor (pure-Python term loop)."""
        self.stats["closed_form_evaluations"] += 1
        e0, terms = self.terms[i]
        x = e0
        u = 0.0
        for lam, p, c, fact in terms:
            sp = int_power(s, p)
            if lam == 0.0:
                u += c * sp
                x += c * sp * s / (p + 1)
            else:
                xx = lam * s
                ex = math.exp(-xx)
                u += c * sp * ex
                x += c * fact * reg_gamma(p, xx, ex)
        return x, u

    def _command(self, t: float) -> tuple[np.ndarray, float]:
        if self.cmd_start != t:
            self.cmd_coef, self.cmd_end = self.command_ep.coef(t)
            self.cmd_start = t
        return self.cmd_coef, self.cmd_end

    def recompute(self, nodes: np.ndarray, t: float) -> None:
        """Re-anchor the closed forms of ``nodes`` at ``t`` and re-predict their crossings."""
        if nodes.size == 0:
            return
        if self._use_kernels():
            nodes = np.ascontiguousarray(nodes, dtype=np.int64)
            self._check(self._k.k_recompute(self.kstate, nodes, float(t)))
            self.drain_logs()
            return
        st = self.stats
        st["node_recomputes"] += nodes.size
        net = self.net
        # close the old intervals
        x_new = self.x_at(nodes, t)
        if self.predict_on and self.opts.integrals:
            self._effort_buffer.append((self.u_coef[nodes].copy(), t - self.node_anchor[nodes]))
            if len(self._effort_buffer) >= 256:
                self._flush_effort()
        self.node_anchor[nodes] = t
        self.x_anchor[nodes] = x_new
        E, offsets = self._rows(nodes)
        src, dst = net.src[E], net.dst[E]
        role = self.role[E]
        # weights read by these nodes, anchored at t
        read = [E[role == 0], net.rev[E[role == 1]]]
        mx = E[role == 2]
        if mx.size:
            read.append(self._rows(np.unique(net.dst[mx]))[0])
        self._reanchor_edges(np.unique(np.concatenate(read)), t)
        eff = E.copy()
        if self.any_alg:
            mir = role == 1
            eff[mir] = net.rev[E[mir]]
            kinks: dict[int, float] = {}
            # a row that several max edges read (the leaves of one hub) is decided once
            decided: dict[int, tuple[int, float]] = {}
            for q in np.flatnonzero(role == 2):
                e, row = int(E[q]), int(dst[q])
                if row not in decided:
                    chosen, cands = self._pick_max(row)
                    kink = math.inf
                    if self.predict_on:
                        s_hi = min(self.opts.kink_window / self.lam_min, self.horizon - t)
                        kink = self._kink(chosen, cands, s_hi) if s_hi > 0 else math.inf
                    decided[row] = (chosen, kink)
                chosen, kink = decided[row]
                eff[q] = chosen
                self.maxpick[e] = chosen
                if self.predict_on:
                    kinks[int(src[q])] = kink
        A = self.weight_coef[eff]
        xs = self.disc.xs
        k = net.k
        w = edge_offsets(net, xs, E)  # u_i = sum_e a_e (w_e + k_i c): control_signal
        SA = np.add.reduceat(A * w[:, None], offsets, axis=0)
        V = np.zeros((nodes.size, self.u_basis.nb))
        V[:, self.weight_in_u] = SA
        lead = np.flatnonzero(net.is_leader[nodes])
        s_end = np.full(nodes.size, self.horizon)
        if lead.size:
            C, t_end = self._command(t)
            DA = np.add.reduceat(A, offsets, axis=0)[lead]
            outer = (DA[:, :, None] * C[None, None, :]).reshape(lead.size, -1)
            V[lead] += (k[nodes[lead]][:, None] * outer) @ self.product_map
            s_end[lead] = min(self.horizon, t_end)
        self.u_coef[nodes] = V
        if self.node_log is not None:
            self.node_log.record(nodes, t, np.column_stack([x_new, V]))
        self.valid_until[nodes] = s_end
        self.version[nodes] += 1
        self.search_steps[nodes] = 0
        ub = self.u_basis
        keep = (np.abs(V) * self.term_cap > self.term_tol) | ((V != 0) & ~ub.pos)
        e0 = self.x_anchor[nodes] - self.disc.xs[nodes]
        self.xs_built[nodes] = self.disc.xs[nodes]
        lam, pw, fact = self.lam_list, self.pw_list, self.fact_list
        for q, i in enumerate(nodes.tolist()):
            Vq = V[q]
            self.terms[i] = (
                float(e0[q]),
                [(lam[b], pw[b], float(Vq[b]), fact[b]) for b in np.flatnonzero(keep[q]).tolist()],
            )
        if not self.predict_on:
            return
        if self.thr_piece is not None:
            self._threshold_pieces(nodes, t)
        for q, i in enumerate(nodes.tolist()):
            end = s_end[q]
            if self.any_alg and i in kinks and math.isfinite(kinks[i]):
                tk = t + kinks[i]
                if tk < end:
                    self._push(tk, KINK, i)
                    end = tk
            self.valid_until[i] = end
            self._predict(i, t)

    def _threshold_pieces(self, nodes: np.ndarray, t: float) -> None:
        """Threshold pieces of ``nodes`` re-anchored at ``t`` (a rule other than the paper's).

        A float where the threshold is constant until the node's next re-anchoring, else an
        :class:`~hybrid_oc.closedform.crossing.ExponentialPiece` or a
        :class:`~hybrid_oc.closedform.crossing.LeaderRelativePiece`:

        * ``constant`` (a ``delta`` other than the automaton's): ``delta``;
        * ``exponential``: ``c0 + A exp(-alpha (t' - t))`` from
          :meth:`~hybrid_oc.trigger.TriggerRule.closed_form_threshold` at ``t`` (``c1 = 0``
          gives the float ``c0``);
        * ``relative``: ``sigma |z_i| + floor`` with ``z`` from
          :meth:`~hybrid_oc.trigger.TriggerRule.disagreement` on the broadcasts after the
          jump (:meth:`recompute` runs on ``i`` and its neighbours at every broadcast of
          either): a float for followers and, under a constant command, for leaders; a
          leader under a moving command gets the command's closed form around ``t``.
        """
        rule = self.rule
        pieces = self.thr_piece
        kind = rule.closed_form_kind
        idx = nodes.tolist()
        if kind == "constant":
            v = float(rule.threshold(t))
            for i in idx:
                pieces[i] = v
        elif kind == "exponential":
            off, amp, rate = rule.closed_form_threshold(t)
            off, amp = float(off), float(amp)
            piece = off if amp == 0.0 else ExponentialPiece(off, amp, rate)
            for i in idx:
                pieces[i] = piece
        else:
            net = self.net
            xs = self.disc.xs
            moving = self.command_ep.moving
            c_now = 0.0 if moving else float(self.command_ep.cmd.level)
            thr = rule.threshold(t, np.abs(rule.disagreement(net, xs, c_now)))
            for i in idx:
                pieces[i] = float(thr[i])
            lead = nodes[net.is_leader[nodes]] if moving else nodes[:0]
            if lead.size:
                C, _ = self.command_ep.coef(t)
                keys = self.command_ep.keys
                cterms = [(float(lam), int(p), float(C[b])) for b, (lam, p) in enumerate(keys)]
                # z_i = p_i - q_i c with p_i the disagreement at c = 0 (thr above used c = 0)
                p_all = rule.disagreement(net, xs, 0.0)
                q_all = net.row_sum(net.k[net.src])
                for i in lead.tolist():
                    pieces[i] = LeaderRelativePiece(rule.sigma, rule.floor, float(p_all[i]), float(q_all[i]), cterms)

    def jump(
        self, nodes: np.ndarray, t: float, values: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Jump of ``nodes`` (ascending) at ``t``; returns ``(x values, slopes)``."""
        if self._use_kernels():
            nodes = np.ascontiguousarray(nodes, dtype=np.int64)
            xv, sl = np.empty(nodes.size), np.empty(nodes.size)
            have = values is not None
            vals = np.ascontiguousarray(values, dtype=float) if have else xv
            self._check(self._k.k_jump(self.kstate, nodes, float(t), have, vals, xv, sl))
            self.drain_logs()
            return xv, sl
        net = self.net
        disc = self.disc
        xv = self.x_at(nodes, t) if values is None else values
        if self.predict_on:
            ta = self.node_anchor
            slopes = np.array([self.error_and_rate(i, t - ta[i])[1] for i in nodes.tolist()])
        else:
            slopes = np.zeros(nodes.size)
        E0, _ = self._rows(nodes)
        R = np.union1d(nodes, net.dst[E0])
        ER, _ = self._rows(R)
        ER = ER[self.moving[ER]]
        # states at t with the old targets; the coefficients follow the new ones below
        self._edge_state(ER[self.edge_anchor[ER] != t], t)
        act_old = disc.active[R].copy()
        low_old = disc.low[ER].copy()
        self._jump_map(net, self.law, self.delta, disc, nodes, xv)
        affected = R
        changed_e = disc.low[ER] != low_old
        rows_changed = R[disc.active[R] != act_old]
        if changed_e.any():
            rows_changed = np.union1d(rows_changed, net.src[ER[changed_e]])
        self._edge_coefs(ER)
        if self.any_alg and rows_changed.size:
            p = self.dep_ptr
            deps = [self.dep_nodes[p[r] : p[r + 1]] for r in rows_changed]
            affected = np.union1d(R, np.concatenate(deps))
        self.recompute(affected, t)
        return xv, slopes

    def switch(self, t: float) -> None:
        self.recompute(np.asarray(self.net.leaders, dtype=np.int64), t)

    def kink(self, i: int, t: float) -> None:
        self.recompute(np.array([i], dtype=np.int64), t)

    def _flush_effort(self) -> None:
        if not self._effort_buffer:
            return
        V = np.concatenate([b[0] for b in self._effort_buffer])
        S = np.concatenate([b[1] for b in self._effort_buffer])
        self._effort_buffer.clear()
        G = self.effort_basis.integrals(S) @ self.effort_map.T  # (K, nb*nb)
        nb = self.u_basis.nb
        self.effort += float(np.einsum("ki,kij,kj->", V, G.reshape(-1, nb, nb), V))

    def close_effort(self, t: float) -> None:
        if self._use_kernels():
            ks = self._kview
            self._k.k_close_effort(self.kstate, float(t))
            self.effort = float(ks.fsc[self._k.X_EFFORT] + ks.fsc[self._k.X_EFFORT_C])
            return
        self._effort_buffer.append((self.u_coef.copy(), t - self.node_anchor))
        self._flush_effort()

    def states_at(self, ts: np.ndarray, want_x: bool, want_edges: bool) -> np.ndarray:
        """States ``y(t)`` at times ``ts`` within the current anchors, shape (K, n + 3m).

        Vectorised over the times (in blocks that bound the memory); rows not asked for
        are NaN.
        """
        n, m = self.n, self.m
        ts = np.asarray(ts, dtype=float)
        y = np.full((ts.size, n + 3 * m), np.nan)
        width = max(n * self.u_basis.nb if want_x else 0, m * self.weight_basis.nb if want_edges else 0, 1)
        block = max(1, 2_000_000 // width)
        for lo in range(0, ts.size, block):
            t = ts[lo : lo + block]
            if want_x:
                s = t[:, None] - self.node_anchor[None, :]
                y[lo : lo + block, :n] = self.x_anchor + np.einsum(
                    "nb,knb->kn", self.u_coef, self.u_basis.integrals(s)
                )
            if want_edges:
                B = self.weight_basis.values(t[:, None] - self.edge_anchor[None, :])
                y[lo : lo + block, n : n + m] = np.einsum("eb,keb->ke", self.weight_coef, B)
                y[lo : lo + block, n + m : n + 2 * m] = np.einsum("eb,keb->ke", self.theta_coef, B)
                y[lo : lo + block, n + 2 * m :] = np.einsum("eb,keb->ke", self.gamma_coef, B)
        return y

    # ------------------------------------------------------------------ compiled backend
    def _build_kernels(self) -> bool:
        """The flat arrays of the compiled kernels (the machine's own arrays, shared).

        Tabulates the law's filter inputs and modes per edge; returns False (Python path)
        when the law's :meth:`~hybrid_oc.coupling.CouplingLaw.filter_inputs` or
        :meth:`~hybrid_oc.coupling.CouplingLaw.filter_modes` are not of the tabulated
        form (anchor states passed through, the rest a function of the edge and of
        ``low``; modes a function of the edge and of the source's active flag).
        """
        from hybrid_oc.closedform import kernels as K
        from hybrid_oc.discrete_kernels import jump_map_thresholds

        net, law, n, m = self.net, self.law, self.n, self.m
        opts = self.opts
        own = self.own
        zeros_b, ones_b = np.zeros(m, dtype=bool), np.ones(m, dtype=bool)
        mode_tab = np.stack([law.filter_modes(own, zeros_b), law.filter_modes(own, ones_b)], axis=1)
        inp_tab = np.stack(
            [law.filter_inputs(np.zeros((m, 3)), zeros_b)[:, 3:5], law.filter_inputs(np.zeros((m, 3)), ones_b)[:, 3:5]],
            axis=1,
        )
        rng = np.random.default_rng(12345)
        probe = rng.uniform(0.1, 2.0, (m, 3))
        low = rng.random(m) < 0.5
        act = rng.random(m) < 0.5
        inp = law.filter_inputs(probe, low)
        if not (
            inp.shape == (m, 5)
            and np.array_equal(inp[:, :3], probe)
            and np.array_equal(inp[:, 3:5], inp_tab[np.arange(m), low.astype(int)])
            and np.array_equal(law.filter_modes(own, act), mode_tab[np.arange(m), act.astype(int)])
        ):
            return False
        # per-edge law tables -> a class per edge and one row per class
        tab = np.concatenate([mode_tab.astype(float), inp_tab.reshape(m, 4)], axis=1)
        uniq, eclass = _row_classes(tab)
        mode_cls = uniq[:, :2].astype(np.int64)
        inp_cls = uniq[:, 2:].reshape(-1, 2, 2)
        cf = self.filter_form
        nbw = self.weight_basis.nb
        imap = np.array(cf.input_map.reshape(5, 3, 3, nbw), dtype=float, order="C")
        pm = np.ascontiguousarray(self.product_map)
        prod_u = np.ascontiguousarray(np.argmax(pm, axis=1), dtype=np.int64)
        nb = self.u_basis.nb
        wb_ = self.weight_basis
        probe = _machine_orders(K, cf, imap, wb_, pm, prod_u, nb)
        use_fma, vmath, fe, fp, prod_seq, vpow1, gemv1, exact = probe
        if not exact:
            self.stats["bit_identical"] = 0  # the kernels agree with numpy to rounding only
        # command table: the filter deviations at the start of every half period
        cmd = self.aut.command
        cep = self.command_ep
        nbc = len(cep.keys)
        cmd_const = int(not cep.moving)
        if cmd_const:
            cmd_tab = np.zeros((1, 4))
            cmd_idx = np.zeros(4, dtype=np.int64)
            half = tau = mu = 1.0
            level = float(cmd.level)
        else:
            half, tau, mu, level = float(cmd.half), float(cmd.tau), float(cep.mu), 0.0
            kmax = int(math.floor(self.horizon / half)) + 2
            cmd_tab = np.zeros((kmax + 1, 4))
            s_k, z_k, _ = cmd.local_expansions(np.arange(kmax + 1) * cmd.half)
            cmd_tab[:, 0] = s_k
            cmd_tab[:, 1:] = z_k
            bi = cep.basis.index
            cmd_idx = np.array([bi[(0.0, 0)], bi[(mu, 0)], bi[(mu, 1)], bi[(mu, 2)]], dtype=np.int64)
        eb = self.effort_basis
        pair_key = np.ascontiguousarray(np.argmax(self.effort_map, axis=1).reshape(nb, nb), dtype=np.int64)
        d_thr, e_thr, has_eps = jump_map_thresholds(law, self.delta)
        predict = self.predict_on
        history = self.node_log is not None
        ev_cap = 2 * n + 65536 if predict else 1
        fpar = np.zeros(K.N_FPAR)
        fpar[K.F_DELTA] = self.delta
        fpar[K.F_HORIZON] = self.horizon
        fpar[K.F_TIE] = opts.tie_tol
        fpar[K.F_XTOL] = opts.root_xtol
        fpar[K.F_KINK_WINDOW] = opts.kink_window
        fpar[K.F_LAM_MIN] = self.lam_min
        fpar[K.F_TERM_TOL] = self.term_tol
        fpar[K.F_ZENO_WINDOW] = opts.zeno_window
        fpar[K.F_HALF], fpar[K.F_TAU], fpar[K.F_MU], fpar[K.F_LEVEL] = half, tau, mu, level
        fpar[K.F_DTHR], fpar[K.F_ETHR] = d_thr, e_thr
        ipar = np.zeros(K.N_IPAR, dtype=np.int64)
        ipar[K.I_BUDGET] = opts.budget
        ipar[K.I_MAX_ITER] = opts.max_iterations
        ipar[K.I_MAX_EVENTS] = opts.max_events
        ipar[K.I_ZENO_JUMPS] = opts.zeno_jumps
        ipar[K.I_PREDICT] = int(predict)
        ipar[K.I_INTEGRALS] = int(opts.integrals)
        ipar[K.I_HISTORY] = int(history)
        ipar[K.I_HAS_EPS] = int(has_eps)
        ipar[K.I_EXCLUSION] = int(bool(law.exclusion))
        ipar[K.I_ANY_ALG] = int(self.any_alg)
        ipar[K.I_CMD_CONST] = cmd_const
        ipar[K.I_COMPACT_AT] = queue_compaction_at(n)
        ipar[K.I_PROFILE] = int(opts.profile)
        ipar[K.I_FMA_COEF] = use_fma
        ipar[K.I_PROD_SEQ] = prod_seq
        ipar[K.I_NSW] = len(cep.switches)
        ipar[K.I_VMATH], ipar[K.I_VEXP], ipar[K.I_VPOW] = vmath, fe, fp
        ipar[K.I_VPOW1], ipar[K.I_GEMV1] = vpow1, gemv1
        # lanes of the edge states' vector calls: pow for the powers other than 0 (and 1
        # where numpy's pow(s, 1) is s), exp once per distinct positive rate
        wlam, wpw = self.weight_basis.lam, self.weight_basis.pw
        qpow = np.full(nbw, -1, dtype=np.int64)
        qexp = np.full(nbw, -1, dtype=np.int64)
        need = (wpw != 0) & ~((wpw == 1) & bool(vpow1))
        qpow[need] = np.arange(int(need.sum()))
        rates = np.unique(wlam[wlam > 0])
        qexp[wlam > 0] = np.searchsorted(rates, wlam[wlam > 0])
        ipar[K.I_NPOW], ipar[K.I_NEXP] = int(need.sum()), rates.size
        ipar[K.I_LANES] = max(1, 8 // max(int(need.sum()), rates.size, 1))
        # a block of I_LANES edges fills at most max(8, lanes per edge) lanes; the vector
        # calls read and write 8 lanes at a time, so pad to a multiple of 8
        lanes = -(-max(8, int(need.sum()), rates.size) // 8) * 8
        hcap = 6 * n + 8192 if predict else 1
        nl_cap = 2 * n + 65536 if history else 0
        el_cap = 2 * m + 65536 if history else 0
        ub, wb = self.u_basis, self.weight_basis
        i64, f64 = np.int64, np.float64

        def c(a: Any, dtype: Any = None) -> np.ndarray:
            return np.array(a, dtype=dtype, copy=True, order="C")

        d = self.disc
        heap_buf = np.zeros((hcap, 3))
        # the overtaking-search memo: only Remark 4 max edges search (one slot otherwise)
        ot_slots = K.OT_SLOTS if bool((self.role == 2).any()) else 1
        fields = {
            "indptr": c(net.indptr, i64), "src": c(net.src, i64), "dst": c(net.dst, i64), "rev": c(net.rev, i64),
            "kf": c(net.k, f64), "is_leader": c(net.is_leader, bool),
            "einfo": c(self.role.astype(np.int64) | (self.moving.astype(np.int64) << 2) | (eclass << 3), np.int32),
            "dep_ptr": c(self.dep_ptr, i64), "dep_nodes": c(self.dep_nodes, i64),
            "leaders": c(sorted(net.leaders), i64),
            "mode_cls": c(mode_cls, i64), "inp_cls": c(inp_cls, f64), "imap": imap,
            "imap2": np.array(cf.input_map, dtype=float, order="C"),
            "imapT": np.array(imap.reshape(5, 3, 3 * nbw).transpose(1, 2, 0), order="C"),
            "w_qpow": qpow, "w_qexp": qexp,
            "wlam": c(wb.lam, f64), "wpw": c(wb.pw, f64), "a_const": c(self.a_const, f64),
            "a_peak_pos": c(self.a_peak_pos, f64), "wD": c(wb.D, f64),
            "ulam": c(ub.lam, f64), "upw": c(ub.pw, f64), "ufact": c(ub.fact, f64), "upos": c(ub.pos, bool),
            "term_cap": c(self.term_cap, f64), "weight_in_u": c(self.weight_in_u, i64), "prod_u": prod_u, "pm": pm,
            "cmd_tab": cmd_tab, "cmd_idx": cmd_idx, "switches": c(cep.switches, f64).reshape(-1),
            "pair_key": pair_key, "elam": c(eb.lam, f64), "epw": c(eb.pw, i64), "efact": c(eb.fact, f64),
            "egrp": c(np.unique(eb.lam, return_inverse=True)[1], i64),
            "xs": d.xs, "phi": d.phi, "excluded": d.excluded, "recording": d.recording, "active": d.active,
            "low": d.low,
            "node_anchor": self.node_anchor, "x_anchor": self.x_anchor, "u_coef": self.u_coef,
            "e0": self.term_e0, "xs_built": self.xs_built,
            "valid_until": self.valid_until, "version": self.version,
            "edge_anchor": self.edge_anchor, "anchor_state": self.anchor_state, "gamma_coef": self.gamma_coef,
            "theta_coef": self.theta_coef, "weight_coef": self.weight_coef, "maxpick": self.maxpick,
            "el_key": self.edge_log_key,
            "h_f": heap_buf, "h_i": heap_buf.view(i64),
            "ev_t": np.zeros(ev_cap), "ev_i": np.zeros(ev_cap, i64), "ev_j": np.zeros(ev_cap, i64),
            "ev_s": np.zeros(ev_cap), "ev_x": np.zeros(ev_cap), "ops": np.zeros((65536 if predict else 1, 3)),
            "jt_ring": np.zeros(opts.zeno_jumps),
            "nl_item": np.zeros(nl_cap, i64), "nl_time": np.zeros(nl_cap), "nl_rows": np.zeros((nl_cap, 1 + nb)),
            "el_item": np.zeros(el_cap, i64), "el_time": np.zeros(el_cap), "el_rows": np.zeros((el_cap, 3 * nbw)),
            "mark_a": np.zeros(n, i64), "mark_b": np.zeros(n, i64), "mark_c": np.zeros(n, i64),
            "mark_e": np.zeros(m, i64), "buf_r": np.zeros(n, i64), "buf_er": np.zeros(m, i64),
            "buf_aff": np.zeros(n, i64), "buf_chg": np.zeros(n, i64), "buf_nodes": np.zeros(n, i64),
            "buf_read": np.zeros(m, i64), "buf_def_t": np.zeros(n), "buf_def_k": np.zeros(n, i64),
            "buf_def_i": np.zeros(n, i64), "buf_def_v": np.zeros(n, i64), "f_xv": np.zeros(n), "f_sl": np.zeros(n),
            "f_xnew": np.zeros(n), "f_send": np.zeros(n), "f_kink": np.zeros(n), "act_old": np.zeros(n, bool),
            "buf_es": np.zeros(m, i64), "w_la": np.zeros(lanes), "w_lb": np.zeros(lanes), "w_lr": np.zeros(lanes),
            "w_lr2": np.zeros(lanes), "w_sv": np.zeros(lanes), "w_spow": np.zeros(int(ub.pw.max()) + 2),
            "w_spok": np.zeros(int(ub.pw.max()) + 2, i64), "w_nz": np.zeros(nb, i64),
            "w_gval": np.zeros(eb.nb), "w_gstamp": np.zeros(eb.nb, i64),
            "low_old": np.zeros(m, bool), "w_row": np.zeros(nbw), "w_v": np.zeros(max(nb, nbw)),
            "w_pw": np.zeros(int(net.degree.max()) + 1), "w_c": np.zeros(nbc), "w_kout": np.zeros(nbw * nbc),
            "w_ival": np.zeros(eb.nb), "w_istamp": np.zeros(eb.nb, i64), "one": np.zeros(1, i64),
            "fpar": fpar, "ipar": ipar, "fsc": np.zeros(K.N_FSC), "isc": np.zeros(K.N_ISC, i64),
            "stats": np.zeros(len(K.STAT_KEYS), i64), "prof": np.zeros(K.N_PROF),
            "mx_mark": np.zeros(n, i64), "mx_pick": np.zeros(n, i64), "mx_kink": np.zeros(n),
            "search_steps": np.zeros(n, i64),
            "ot_keys": np.zeros((ot_slots, nbw + 1), i64), "ot_vals": np.zeros(ot_slots),
            "ot_full": np.zeros(ot_slots, bool), "w_okey": np.zeros(nbw + 1),
        }  # fmt: skip
        for name, arr in fields.items():
            if not (isinstance(arr, np.ndarray) and arr.flags.writeable):
                raise AssertionError(f"kernel array {name} must be a writable array")
        missing = [name for name, _ in K.KERNEL_FIELDS if name not in fields]
        if missing or len(fields) != len(K.KERNEL_FIELDS):
            raise AssertionError(f"kernel arrays do not match KERNEL_FIELDS: {missing}")
        fields["isc"][K.H_COMPACT_AT] = ipar[K.I_COMPACT_AT]
        self._k = K
        self.karrays = fields  # the same arrays the kernels update (counters, buffers)
        self.kstate = K.make_state(tuple(fields[name] for name, _ in K.KERNEL_FIELDS))
        self._kview = _ArrayView(fields)
        # the term masks of the initial (empty) term lists
        return True

    def _check(self, status: int) -> None:
        """Raise the Python path's error for a stalled crossing search in a kernel."""
        if status:
            ks, K = self._kview, self._k
            i, t = int(ks.isc[K.ERR_NODE]), float(ks.fsc[K.X_ERR_T])
            g, v = float(ks.fsc[K.X_ERR_G]), float(ks.fsc[K.X_ERR_V])
            raise stalled_error(i, t, g, v)

    def drain_logs(self) -> None:
        """Move the kernels' anchor-log records into the anchor logs: a buffer more than
        half full goes over as it is (the kernels get a fresh one), else its records are
        copied."""
        if self.node_log is None:
            return
        arr, K = self.karrays, self._k
        isc = arr["isc"]
        swap = False
        for log, pre, used in ((self.node_log, "nl", K.NL_USED), (self.edge_log, "el", K.EL_USED)):
            k = int(isc[used])
            if not k:
                continue
            item, time_, rows = arr[f"{pre}_item"], arr[f"{pre}_time"], arr[f"{pre}_rows"]
            if 2 * k > item.size:
                log.append_owned(item[:k], time_[:k], rows[:k])
                arr[f"{pre}_item"] = np.empty_like(item)
                arr[f"{pre}_time"] = np.empty_like(time_)
                arr[f"{pre}_rows"] = np.empty_like(rows)
                swap = True
            else:
                log.record(item[:k], time_[:k], rows[:k])
            isc[used] = 0
        if swap:
            K.k_set_log_buffers(
                self.kstate, *(arr[f"{pre}_{f}"] for pre in ("nl", "el") for f in ("item", "time", "rows"))
            )
            self._kview = _ArrayView(arr)

    def take_events(self) -> tuple[np.ndarray, ...]:
        """``(time, node, jump, slope, x)`` of the events in the kernels' buffer (emptied)."""
        ks, K = self._kview, self._k
        k = int(ks.isc[K.N_EV])
        out = tuple(a[:k].copy() for a in (ks.ev_t, ks.ev_i, ks.ev_j, ks.ev_s, ks.ev_x))
        ks.isc[K.N_EV] = 0
        return out

    def take_ops(self) -> np.ndarray:
        """Operation-log rows ``(t, kind, arg)`` in the kernels' buffer (emptied)."""
        ks, K = self._kview, self._k
        k = int(ks.isc[K.N_OPS])
        out = ks.ops[:k].copy()
        ks.isc[K.N_OPS] = 0
        return out

    @property
    def current_time(self) -> float:
        """Time of the compiled loop's latest operation."""
        return float(self.karrays["fsc"][self._k.X_T])

    def raise_stalled(self) -> None:
        """Raise the error of the compiled loop's stalled crossing search."""
        self._check(1)

    def configure_batches(self, progress: bool, min_events_for_projection: int, projection_limit: float) -> None:
        """Whether the compiled loop returns after every batch of jumps (a progress
        callback), from how many events on it projects the event count by the horizon,
        and the projected count that stops the run."""
        ip = self.karrays["ipar"]
        ip[self._k.I_PROGRESS] = int(progress)
        ip[self._k.I_MIN_PROJ] = int(min_events_for_projection)
        self.karrays["fpar"][self._k.F_PROJ_LIMIT] = float(projection_limit)

    def run_events(self, max_jumps: int) -> int:
        """One call of the compiled event loop (:func:`~hybrid_oc.closedform.kernels.run_events`)."""
        return int(self._k.run_events(self.kstate, int(max_jumps)))

    def sync_stats(self) -> None:
        """Copy the kernels' counters into :attr:`stats`."""
        if self.compiled:
            for key, v in zip(self._k.STAT_KEYS, self.karrays["stats"].tolist(), strict=True):
                self.stats[key] = int(v)

    # ------------------------------------------------------------------ profile
    def _instrument(self) -> None:
        """Time the phases of the Python path (``ExactOptions(profile=True)``)."""
        clock = self.phases = _PhaseClock()
        self._predict = clock.wrap(self._predict, "prediction")
        self._jump_map = clock.wrap(self._jump_map, "jump_map")
        self._flush_effort = clock.wrap(self._flush_effort, "effort")
        self.recompute = clock.wrap(self.recompute, "update")
        self.jump = clock.wrap(self.jump, "update")
        q = self.queue
        for name in ("push", "pop", "drop_stale_head", "compact"):
            setattr(q, name, clock.wrap(getattr(q, name), "queue"))

    def phase_seconds(self, total: float) -> dict[str, float]:
        """``{phase: seconds}`` of the run (``ExactOptions(profile=True)``); ``total`` is
        the run's wall time, the rest of it is reported as ``other``."""
        if self.compiled:
            K, pr = self._k, self.karrays["prof"]
            c0, w0 = self._clock0
            hz = (K.k_cycles() - c0) / max(time.perf_counter() - w0, 1e-9)  # time-stamp counter rate
            pred = pr[K.P_PRED] / hz
            jm = pr[K.P_JMAP] / hz
            eff = pr[K.P_EFFORT] / hz
            upd = (pr[K.P_UPDATE] - pr[K.P_PRED_IN_UPDATE] - pr[K.P_JMAP] - pr[K.P_EFFORT]) / hz
            out = {"prediction": pred, "queue": pr[K.P_QUEUE] / hz, "jump_map": jm, "update": upd, "effort": eff}
            self.stats["subphase_edges_s"] = float(pr[K.P_ESTATE] / hz)
            self.stats["subphase_edge_coefs_s"] = float(pr[K.P_ECOEF] / hz)
            self.stats["subphase_x_eval_s"] = float(pr[K.P_XEVAL] / hz)
            self.stats["loop_s"] = float(pr[K.P_LOOP] / hz)
        elif self.phases is not None:
            out = dict.fromkeys(("prediction", "queue", "jump_map", "update", "effort"), 0.0)
            out.update(self.phases.acc)
        else:
            return {}
        out["other"] = max(total - sum(out.values()), 0.0)
        return {k: float(v) for k, v in out.items()}


def queue_compaction_at(n: int) -> int:
    """Queue size at which the kernels first compact their event queue (drop every
    superseded prediction; the pop order never changes; the Python loop compacts at
    8n + 4096).

    About n entries are valid (one prediction per node) and a jump supersedes a handful:
    compacting early keeps the heap near n entries and drops the superseded ones in one
    sequential pass instead of one root-to-leaf pop each (WS n = 10^5: 2n -> 1.25n about
    4 % per event; 1.1n no better). After a compaction the next one waits for at least
    ``n // 4 + 4096`` more entries, however many stay valid (a node may also hold a kink).
    """
    return n + n // 4 + 4096


def _row_classes(tab: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(distinct rows, class of each row)`` of ``tab``: a few classes in O(rows x classes)
    (a law has a handful), ``np.unique`` beyond that."""
    rows: list[np.ndarray] = []
    cls = np.full(tab.shape[0], -1, dtype=np.int64)
    left = np.ones(tab.shape[0], dtype=bool)
    while left.any():
        if len(rows) == 16:
            uniq, inv = np.unique(tab, axis=0, return_inverse=True)
            return uniq, inv.reshape(-1).astype(np.int64)
        row = tab[int(np.argmax(left))]
        hit = left & (tab == row).all(axis=1)
        cls[hit] = len(rows)
        rows.append(row)
        left &= ~hit
    return np.array(rows).reshape(-1, tab.shape[1]), cls


_ORDERS: dict = {}


def _machine_orders(K: Any, cf: Any, imap: np.ndarray, wb: Basis, pm: np.ndarray, prod_u: np.ndarray, nb: int):
    """How numpy computes on this machine what the kernels must reproduce, found once per
    process and law: ``(fma coefficients, numpy vector math, exp address, pow address,
    sequential leader products, vector pow(x, 1) exact, all found)``.

    * batched filter coefficients (``inputs @ input_map``, BLAS): a fused multiply-add
      chain or plain sums (batches of one edge go through numpy itself);
    * the edge states' ``Basis.values``: numpy's own vector ``exp``/``pow`` or libm's;
    * a leader's ``kout @ product_map``: its rows summed in order, or numpy itself;
    * whether numpy's vector ``pow(x, 1)`` is exactly ``x``, a shortcut the kernels then
      take. (The scalar closed forms need no probe: both loops take ``x`` and ``x * x``
      for the powers 1 and 2, :func:`hybrid_oc.expoly.int_power`.)
    """
    key = (cf.input_map.tobytes(), tuple(wb.keys), pm.tobytes())
    if key in _ORDERS:
        return _ORDERS[key]
    rng = np.random.default_rng(12345)
    exact = True
    fma_ok, plain_ok = True, True
    for E in (2, 3, 5, 97, 1000):
        pin = np.column_stack([rng.uniform(0.1, 20.0, (E, 3)), rng.choice([0.3, 1.0], E), rng.uniform(0.1, 1, E)])
        pmodes = rng.integers(0, 3, E)
        ref = cf.coefficients(pin, pmodes)
        fma_ok &= np.array_equal(K.coefficient_probe(pin, pmodes, imap, True), ref)
        plain_ok &= np.array_equal(K.coefficient_probe(pin, pmodes, imap, False), ref)
    use_fma = int(fma_ok or not plain_ok)
    exact &= fma_ok or plain_ok
    fe, fp = K.vector_math_addresses()
    s_probe = np.concatenate([rng.exponential(0.004, 4000), rng.uniform(0.0, 2.0, 1000), [0.0]])
    ref_b = wb.values(s_probe)
    lam, pw = np.ascontiguousarray(wb.lam, dtype=float), np.ascontiguousarray(wb.pw, dtype=float)
    vmath = 0
    if fe and np.array_equal(K.basis_values_probe(s_probe, lam, pw, True, fe, fp), ref_b):
        vmath = 1
    elif not np.array_equal(K.basis_values_probe(s_probe, lam, pw, False, 0, 0), ref_b):
        exact = False
        vmath = int(bool(fe))
    prod_seq = 1
    for _ in range(16):
        kout = rng.standard_normal(pm.shape[0]) * np.exp(rng.uniform(-20, 20, pm.shape[0]))
        if not np.array_equal(K.product_probe(kout, prod_u, nb, True), (kout[None, :] @ pm)[0]):
            prod_seq = 0
    x_probe = np.concatenate([rng.uniform(0.0, 30.0, 20000), rng.exponential(0.01, 20000)])
    vpow1 = int(bool(vmath) and K.vpow1_probe(x_probe[:4000], fp))
    # batches of one edge: numpy's single-row order (BLAS gemv), checked row by row
    E = 300
    pin = np.column_stack([rng.uniform(0.05, 1.5, E), rng.uniform(0.05, 30.0, (E, 2)), rng.choice([0.3, 1.0], E), rng.uniform(0.1, 1, E)])
    pmodes = rng.integers(0, 3, E)
    nbw_ = imap.shape[3]
    imapT = np.array(imap.reshape(5, 3, 3 * nbw_).transpose(1, 2, 0), order="C")
    mine = K.single_row_probe(pin, pmodes, imapT)
    gemv1 = int(all(np.array_equal(mine[e], cf.coefficients(pin[e : e + 1], pmodes[e : e + 1]).reshape(-1)) for e in range(E)))
    out = (use_fma, vmath, fe, fp, prod_seq, vpow1, gemv1, exact)
    _ORDERS[key] = out
    return out


class _PhaseClock:
    """Exclusive wall time per phase of nested calls (the Python path's profile)."""

    def __init__(self) -> None:
        self.acc: dict[str, float] = {}
        self.stack: list[float] = []

    def wrap(self, fn: Callable[..., Any], phase: str) -> Callable[..., Any]:
        acc, stack, clock = self.acc, self.stack, time.perf_counter

        def timed(*args: Any, **kw: Any) -> Any:
            t0 = clock()
            stack.append(0.0)
            try:
                return fn(*args, **kw)
            finally:
                dt = clock() - t0
                child = stack.pop()
                acc[phase] = acc.get(phase, 0.0) + dt - child
                if stack:
                    stack[-1] += dt

        return timed


class _ArrayView:
    """Attribute access to the kernels' arrays from Python (``view.isc`` is ``arrays["isc"]``)."""

    def __init__(self, arrays: dict[str, np.ndarray]) -> None:
        self.__dict__.update(arrays)
