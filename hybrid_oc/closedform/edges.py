"""Per-edge filter closed forms of the exact engine, and Remark 4's ``max`` kinks.

Every directed edge keeps an *anchor* (time and ``(gamma, theta, a)`` there) and the
coefficients of its closed form on the law's basis
(:meth:`hybrid_oc.coupling.CouplingLaw.filter_closed_form`): the weight is
``weight_coef[e] . basis(t - edge_anchor[e])``. A leaf's ``max`` weight (Remark 4) is
the largest of its neighbour's weights; :meth:`EdgeFilterForms._pick_max` chooses the
maximiser at an anchor and :meth:`EdgeFilterForms._kink` finds, by exact root isolation
(:func:`hybrid_oc.expoly.ep_roots`), the first time another candidate overtakes it.
"""

from __future__ import annotations

import math

import numpy as np

from hybrid_oc.coupling import HELD
from hybrid_oc.expoly import ep_roots, int_power

__all__ = ["EdgeFilterForms", "first_overtake"]

#: Entries of the Python loop's memo of :func:`first_overtake` before it is cleared.
OVERTAKE_MEMO_CAP = 65536


def first_overtake(d: np.ndarray, lam: np.ndarray, pw: np.ndarray, s_hi: float) -> float:
    """First root after ``1e-12`` of ``sum_q d_q s^pw_q e^{-lam_q s}`` on ``[0, s_hi]``
    (``inf`` if none), by exact root isolation (:func:`hybrid_oc.expoly.ep_roots`).

    The one implementation of the Remark 4 overtaking search: :meth:`EdgeFilterForms._kink`
    and the compiled kernels (through an object-mode block) call it.
    """
    top = int(np.max(pw)) + 1
    groups: dict[float, np.ndarray] = {}
    for q in range(len(d)):
        g = groups.setdefault(float(lam[q]), np.zeros(top))
        g[int(pw[q])] += d[q]
    for rt in ep_roots(list(groups.items()), 0.0, s_hi):
        if rt > 1e-12:
            return rt
    return math.inf


class EdgeFilterForms:
    """Mixin of :class:`~hybrid_oc.closedform.machine.ClosedFormMachine`: the edge filters."""

    def _build_edge_forms(self) -> None:
        """The law's filter closed form, and which edges' filters can move."""
        cf = self.law.filter_closed_form()
        self.filter_form = cf
        self.weight_basis = cf.basis
        self.own = self.aut.roles.dynamic
        ones = np.ones(self.m, dtype=bool)
        self.moving = (self.law.filter_modes(self.own, ones) != HELD) | (
            self.law.filter_modes(self.own, ~ones) != HELD
        )
        self.lam_min = cf.slowest_rate
        ab = self.weight_basis
        with np.errstate(divide="ignore", invalid="ignore"):
            peak = np.where(ab.pos, (ab.pw / np.where(ab.pos, ab.lam, 1.0)) ** ab.pw * np.exp(-ab.pw), 0.0)
        self.a_peak_pos = peak  # max_s b_q(s) of the decaying terms (0 for constants)
        self.a_const = (~ab.pos & (ab.pw == 0)).astype(float)  # selects the constant term
        # first_overtake is a pure function of (d, s_hi), and a hub's candidates repeat the
        # same coefficient differences: memoised (the compiled kink_time keeps its own memo)
        self._overtakes: dict[tuple[bytes, float], float] = {}

    def _edge_modes(self, E: np.ndarray) -> np.ndarray:
        """The law's filter mode of edges ``E`` in the current discrete state."""
        return self.law.filter_modes(self.own[E], self.disc.active[self.net.src[E]])

    def _edge_coefs(self, E: np.ndarray) -> None:
        """Coefficients of the filter closed forms of edges ``E`` from their anchor states
        and the law's targets."""
        if E.size == 0:
            return
        low = self.disc.low[E]
        modes = self._edge_modes(E)
        inp = self.law.filter_inputs(self.anchor_state[E], low)
        coef = self.filter_form.coefficients(inp, modes)  # (|E|, var, nb)
        self.gamma_coef[E], self.theta_coef[E], self.weight_coef[E] = coef[:, 0], coef[:, 1], coef[:, 2]
        if self.edge_log is not None:
            # a record only where the filter changed (mode or target): a re-anchoring alone
            # restates the same closed form at a later anchor
            key = modes.astype(np.int64) * 2 + low
            new = key != self.edge_log_key[E]
            if new.any():
                self.edge_log_key[E[new]] = key[new]
                self.edge_log.record(E[new], self.edge_anchor[E[new]], coef[new].reshape(int(new.sum()), -1))

    def _edge_state(self, E: np.ndarray, t: float) -> None:
        """Move the anchors of edges ``E`` to ``t`` (state from the current closed forms)."""
        if E.size == 0:
            return
        B = self.weight_basis.values(t - self.edge_anchor[E])
        self.anchor_state[E] = np.stack(
            [(self.gamma_coef[E] * B).sum(1), (self.theta_coef[E] * B).sum(1), (self.weight_coef[E] * B).sum(1)], axis=1
        )
        self.edge_anchor[E] = t

    def _reanchor_edges(self, E: np.ndarray, t: float) -> None:
        """Move the anchors of the filters among ``E`` that can move to ``t``."""
        E = E[self.moving[E]]
        E = E[self.edge_anchor[E] != t]
        if E.size:
            self._edge_state(E, t)
            self._edge_coefs(E)

    def _rows(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ip = self.net.indptr
        starts = ip[rows]
        counts = ip[rows + 1] - starts
        offsets = np.zeros(rows.size, dtype=np.int64)
        np.cumsum(counts[:-1], out=offsets[1:])
        edges = np.repeat(starts - offsets, counts) + np.arange(int(counts.sum()))
        return edges, offsets

    def _pick_max(self, row: int) -> tuple[int, np.ndarray]:
        """Maximiser of ``a_row,r`` at the anchor (value, then derivatives); candidate edges."""
        E, _ = self._rows(np.array([row]))
        A = self.weight_coef[E]
        D = self.weight_basis.D
        best = np.arange(E.size)
        der = A.copy()
        # tolerance of the k-th derivative: round-off of a value of size `scale` after k
        # differentiations at the fastest rate (so ties decided by noise are not "wins")
        scale = max(float(np.abs(A).max()), 1e-300)
        lam_max = max(float(self.weight_basis.lam.max()), 1.0)
        v0 = self.weight_basis.values(0.0)
        for k in range(4):
            vals = der[best] @ v0
            top = vals.max()
            best = best[vals >= top - 1e-12 * scale * int_power(lam_max, k)]
            if best.size == 1:
                break
            der = der @ D.T
        return int(E[best[0]]), E

    def _kink(self, chosen: int, cands: np.ndarray, s_hi: float) -> float:
        """First time after the anchor where a candidate overtakes ``chosen`` (inf if none)."""
        self.stats["kink_searches"] += 1
        A = self.weight_coef
        ab = self.weight_basis
        scale = np.abs(A[chosen]).max()
        first = math.inf
        for r in cands:
            if r == chosen:
                continue
            d = A[chosen] - A[r]
            if np.abs(d).max() <= 1e-14 * scale:
                continue
            # cheap exclusion: d = c0 + sum_q d_q b_q(s) with b_q >= 0 on s >= 0, so
            # d >= c0 + (sum of the negative transients' peaks): no sign change if that
            # bound is positive, or if no term at all is negative (d >= 0, touches only)
            c0 = float(d @ self.a_const)
            neg = float(np.minimum(d * self.a_peak_pos, 0.0).sum())
            if c0 + neg > 0.0 or (neg == 0.0 and c0 >= 0.0):
                continue
            key = (d.tobytes(), s_hi)
            rt = self._overtakes.get(key)
            if rt is None:
                rt = first_overtake(d, ab.lam, ab.pw, s_hi)
                if len(self._overtakes) >= OVERTAKE_MEMO_CAP:
                    self._overtakes.clear()
                self._overtakes[key] = rt
            first = min(first, rt)
        return first
