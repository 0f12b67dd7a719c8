"""Certified search for a node's next guard crossing (``outer_event_rule``).

Per node, from a point ``s`` already certified crossing-free, with ``e = x_i - xs_i``,
``v = u_i(s)``, ``h_N = (distance to the boundary e moves towards) / |v|`` and
``B2 >= max |u_i'|`` on ``[s, s + 1.25 h_N]`` (a sum of ``|coef| * max |basis'|``, each
basis term being unimodal):

* if ``|v| > B2 * 1.25 h_N``, ``u_i`` keeps its sign there and ``e`` is monotone: the
  Newton point ``s + h_N`` is either past the boundary (a bracket of the first and only
  crossing, refined by safeguarded Newton on the exact derivative ``u_i``) or short of
  it (no crossing up to it: advance, which converges quadratically);
* otherwise a *safe step*: no crossing while ``|e| + |v| h + B2 h^2 / 2 < delta``.

It never steps past the first crossing. A node whose closed form is affine (SETC
followers, settled weights) gets its crossing in closed form. A prediction that needs
more than ``ExactOptions.budget`` steps is parked as a *check* entry and resumed when
popped. The guard is the signed branch ``sigma (x_i - xs_i) - delta`` of
:func:`hybrid_oc.flow.guard` towards which ``x_i`` moves.

Other broadcast rules (:mod:`hybrid_oc.trigger`; Python loop only). The guard is
``|e| - thr(s)`` with a per-node *threshold piece* valid until the node's next
re-anchoring (set by ``ClosedFormMachine._threshold_pieces``):

* a float (a constant threshold: the constant rule with another ``delta``, the
  exponential rule with ``c1 = 0``, the relative rule ``sigma |z_i| + floor`` of a
  follower, or of a leader under a constant command, ``z_i`` being constant between
  broadcasts of ``i`` and its neighbours): the search above with that number as ``delta``;
* :class:`ExponentialPiece` (Seyboth, Dimarogonas, Johansson 2013: ``thr = c0 + c1
  exp(-alpha t)``) or :class:`LeaderRelativePiece` (Dimarogonas, Frazzoli, Johansson
  2012, a leader under a moving command: ``thr = sigma |p_i - q_i c(t)| + floor``):
  :meth:`CrossingSearch._predict_piece`, the same search with ``L >= sup |thr'|`` in the
  safe step (``|e| + (|v| + L) h + B2 h^2 / 2 < thr(s)``) and ``f = sig e - thr``,
  ``f' = sig u_i - thr'`` in the monotone branch.

In both cases a guard already ``>= 0`` when a prediction starts (after a jump that
lowered a relative threshold below ``|e_i|``) is a crossing at once: the node fires in a
later jump at the same instant.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hybrid_oc.closedform.queue import CHECK, CROSS
from hybrid_oc.errors import SimulationError
from hybrid_oc.expoly import int_power

#: Steps a crossing search may take past its budget while its time makes no progress in
#: absolute terms (see :meth:`CrossingSearch._count_step`) before it counts as stalled.
#: The compiled twin (kernels.py) reads it when it is compiled.
NO_PROGRESS_STEPS = 4096

__all__ = ["CrossingSearch", "ExponentialPiece", "LeaderRelativePiece", "derivative_bound"]


def _peak(p: int, lam: float, s1: float, s2: float) -> float:
    """``max s^p exp(-lam s)`` on ``[s1, s2]`` (unimodal: the peak ``p / lam`` clipped)."""
    if lam == 0.0:
        return int_power(s2, p)
    sp = min(max(p / lam, s1), s2)
    return int_power(sp, p) * math.exp(-lam * sp)


def derivative_bound(terms: list, s1: float, s2: float, order: int = 1) -> float:
    """``>= max |d^k/ds^k sum_b c_b s^p_b exp(-lam_b s)|`` on ``[s1, s2]``, ``k = order`` (1 or 2).

    ``terms`` is a list of ``(lam, p, c)``, ``0 <= s1 <= s2``. Term by term:
    ``(s^p e^(-lam s))' = (p s^(p-1) - lam s^p) e^(-lam s)`` and
    ``(s^p e^(-lam s))'' = (p (p-1) s^(p-2) - 2 lam p s^(p-1) + lam^2 s^p) e^(-lam s)``,
    each power times exponential bounded by its maximum on the interval (a unimodal
    function). ``order = 1`` is :meth:`CrossingSearch._bound` (``B2 >= max |u_i'|``), in the
    operation order of the compiled kernels' ``bound``, so that both loops take the same steps.
    """
    b = 0.0
    for lam, p, c in terms:
        if c == 0.0:
            continue
        if order == 1:  # in the operation order of the compiled kernels' bound
            if lam == 0.0:
                if p:
                    b += abs(c) * p * int_power(s2, p - 1)
                continue
            m_p = _peak(p, lam, s1, s2)
            if p:
                b += abs(c) * (p * _peak(p - 1, lam, s1, s2) + lam * m_p)
            else:
                b += abs(c) * lam * m_p
            continue
        m = p * (p - 1) * _peak(p - 2, lam, s1, s2) if p > 1 else 0.0
        if lam:
            m += (2 * lam * p * _peak(p - 1, lam, s1, s2) if p else 0.0) + lam * lam * _peak(p, lam, s1, s2)
        b += abs(c) * m
    return b


class ExponentialPiece:
    """``thr(s) = c0 + A exp(-alpha s)`` (``A > 0``), ``s`` the time since the node's anchor.

    The exponential rule's closed form (:meth:`hybrid_oc.trigger.ExponentialThreshold.closed_form_threshold`
    at the anchor ``t0``: ``A = c1 exp(-alpha t0)``), valid for all ``s``. Decreasing and
    convex: on ``[s1, s2]``, ``|thr'| <= alpha A exp(-alpha s1)`` and ``-thr' >= alpha A
    exp(-alpha s2)``.
    """

    __slots__ = ("alpha", "amp", "c0")

    def __init__(self, c0: float, amp: float, alpha: float) -> None:
        self.c0, self.amp, self.alpha = float(c0), float(amp), float(alpha)

    def value(self, s: float) -> tuple[float, float]:
        """``(thr(s), thr'(s))``."""
        ex = self.amp * math.exp(-self.alpha * s)
        return self.c0 + ex, -self.alpha * ex

    def slope_bounds(self, s1: float, s2: float) -> tuple[float, float]:
        """``(L, D)`` with ``|thr'| <= L`` and ``-thr' >= D`` on ``[s1, s2]``."""
        k = self.alpha * self.amp
        return k * math.exp(-self.alpha * s1), k * math.exp(-self.alpha * s2)


class LeaderRelativePiece:
    """``thr(s) = sigma |p - q c(s)| + floor`` for a leader under a moving command.

    The relative rule's threshold ``sigma |z_i| + floor`` with ``z_i = p_i - q_i c(t)``,
    ``p_i = sum_{j in N_i} (xs_i - xs_j) + k_i deg_i xs_i`` and ``q_i = k_i deg_i``
    (:class:`hybrid_oc.trigger.RelativeThreshold`), with the command's closed form
    ``c(s) = sum_b C_b s^p_b exp(-lam_b s)`` around the leader's anchor
    (:class:`hybrid_oc.closedform.command.CommandExpansion`, valid until the next
    switch, where leaders are re-anchored). Lipschitz with ``|thr'| <= sigma q
    sup |c'|`` (:func:`derivative_bound`), not differentiable where ``p = q c``; where
    ``w = p - q c`` keeps its sign on ``[s1, s2]`` (``|w(s1)| > q sup|c'| (s2 - s1)``),
    ``-thr' >= -thr'(s1) - sigma q sup|c''| (s2 - s1)``, else ``-thr' >= -L``.
    """

    __slots__ = ("cterms", "floor", "p", "q", "sigma")

    def __init__(self, sigma: float, floor: float, p: float, q: float, cterms: list) -> None:
        self.sigma, self.floor, self.p, self.q = float(sigma), float(floor), float(p), float(q)
        self.cterms = cterms

    def value(self, s: float) -> tuple[float, float]:
        """``(thr(s), thr'(s))`` (at ``p = q c`` the right derivative ``sigma q |c'|``)."""
        c = 0.0
        dc = 0.0
        for lam, p, cb in self.cterms:
            sp = int_power(s, p)
            ex = math.exp(-lam * s) if lam else 1.0
            c += cb * sp * ex
            dp = p * int_power(s, p - 1) if p else 0.0
            dc += cb * (dp - lam * sp) * ex
        w = self.p - self.q * c
        dw = -self.q * dc
        if w > 0 or (w == 0 and dw >= 0):
            return self.sigma * w + self.floor, self.sigma * dw
        return -self.sigma * w + self.floor, -self.sigma * dw

    def slope_bounds(self, s1: float, s2: float) -> tuple[float, float]:
        """``(L, D)`` with ``|thr'| <= L`` and ``-thr' >= D`` on ``[s1, s2]``."""
        q = abs(self.q)
        b1 = derivative_bound(self.cterms, s1, s2)
        L = self.sigma * q * b1
        c = 0.0
        for lam, p, cb in self.cterms:
            c += cb * int_power(s1, p) * (math.exp(-lam * s1) if lam else 1.0)
        if abs(self.p - self.q * c) > q * b1 * (s2 - s1):
            _, dthr = self.value(s1)
            D = -dthr - self.sigma * q * derivative_bound(self.cterms, s1, s2, order=2) * (s2 - s1)
            return L, max(D, -L)
        return L, -L


class CrossingSearch:
    """Mixin of :class:`~hybrid_oc.closedform.machine.ClosedFormMachine`: event prediction."""

    def _push(self, t: float, kind: int, i: int) -> None:
        self.queue.push(t, kind, i, int(self.version[i]))

    def _bound(self, i: int, s1: float, s2: float) -> float:
        """``B2 >= max |u_i'|`` on ``[s1, s2]`` (:func:`derivative_bound` of node ``i``'s terms)."""
        return derivative_bound([(lam, p, c) for lam, p, c, _ in self.terms[i][1]], s1, s2)

    def _predict(self, i: int, t_from: float) -> None:
        """Push node ``i``'s next crossing (or a check point) after ``t_from``.

        The paper's constant rule (``thr_piece is None``) runs :meth:`_predict_constant`
        with the automaton's ``delta``. Any other rule: node ``i``'s threshold piece (set
        by :meth:`_threshold_pieces` at its latest re-anchoring); a guard already
        ``>= 0`` (a neighbour's broadcast lowered a relative threshold below ``|e_i|``)
        fires at once; a piece that is a constant number runs :meth:`_predict_constant`
        with that number, any other :meth:`_predict_piece`.
        """
        pieces = self.thr_piece
        if pieces is None:
            self._predict_constant(i, t_from, self.delta)
            return
        piece = pieces[i]
        if type(piece) is float:
            e, _ = self.error_and_rate(i, t_from - self.node_anchor[i])
            if abs(e) >= piece:
                self.stats["predictions"] += 1
                self._push(t_from, CROSS, i)
                return
            self._predict_constant(i, t_from, piece)
            return
        self._predict_piece(i, t_from, piece)

    def _predict_constant(self, i: int, t_from: float, delta: float) -> None:
        """The search of the module docstring for a constant threshold ``delta``."""
        st = self.stats
        st["predictions"] += 1
        ta = self.node_anchor[i]
        s = t_from - ta
        s_end = self.valid_until[i] - ta
        e0, terms = self.terms[i]
        if not terms:
            return
        if len(terms) == 1 and terms[0][0] == 0.0 and terms[0][1] == 0:
            # affine: x_i - xs_i = e0 + c s, crossing in closed form
            c = terms[0][2]
            root = ((delta if c > 0 else -delta) - e0) / c
            if root < s_end:
                st["root_solves"] += 1
                self._push(ta + max(root, s), CROSS, i)
            return
        e, v = self.error_and_rate(i, s)
        steps = 0
        while steps < self.opts.budget or not (ta + s > t_from):
            steps = self._count_step(steps, i, ta, s, v, lambda e=e: delta - abs(e))
            if s >= s_end:
                return
            av = abs(v)
            sig = 1.0 if (v > 0 or (v == 0 and e >= 0)) else -1.0
            dist = delta - sig * e
            if dist <= 0.0:
                self._push(ta + s, CROSS, i)
                return
            hn = dist / av if av > 0 else math.inf
            hb = min(1.25 * hn, s_end - s)
            B2 = self._bound(i, s, s + hb)
            if av > B2 * hb:
                # e is monotone on [s, s + hb]: a (certified) Newton step towards the
                # boundary; past it -> bracket, short of it -> no crossing up to there
                s_try = s + min(hn, hb)
                if not (s_try > s):
                    self._push(ta + s, CROSS, i)
                    return
                e2, v2 = self.error_and_rate(i, s_try)
                f2 = sig * e2 - delta
                if f2 >= 0:
                    root = self._newton(i, s, s_try, sig, f2, sig * v2, delta)
                    self._push(ta + root, CROSS, i)
                    return
                s, e, v = s_try, e2, v2
                continue
            st["safe_steps"] += 1
            s = self._safe_step(i, ta, s, delta - abs(e), av, B2, hb, v)
            e, v = self.error_and_rate(i, s)
        self._push(ta + s, CHECK, i)

    def _count_step(self, steps: int, i: int, ta: float, s: float, v: float, gap: Any) -> int:
        """One more step of a search. After ``budget`` steps the search is parked as a
        check entry at ``ta + s``, but only once that time lies past ``t_from``: steps
        shorter than half an ulp of the absolute time (a node an ulp from its threshold
        long after its anchor) would park it at the same time again and again. Past
        :data:`NO_PROGRESS_STEPS` more steps without that progress, or past
        ``ExactOptions.max_iterations`` steps since the node's last re-anchoring, the
        search has stalled."""
        self.search_steps[i] += 1
        if steps >= self.opts.budget + NO_PROGRESS_STEPS or self.search_steps[i] > self.opts.max_iterations:
            raise stalled_error(i, ta + s, gap(), v)
        return steps + 1

    @staticmethod
    def _safe_step(i: int, ta: float, s: float, g: float, a: float, B2: float, hb: float, v: float) -> float:
        """The next point of a safe step: no crossing while ``|e| + a h + B2 h^2 / 2`` stays
        below the threshold, ``g > 0`` the guard gap at ``s`` and ``a`` the speed bound
        (``|u_i|``, plus ``sup |thr'|`` for a moving threshold); at most ``hb``."""
        h = 2.0 * g / (a + math.sqrt(a * a + 2.0 * B2 * g)) if B2 > 0 else (g / a if a > 0 else math.inf)
        h = min(h, hb)
        if not (s + h > s):
            raise stalled_error(i, ta + s, g, v)
        return s + h

    def _predict_piece(self, i: int, t_from: float, piece: object) -> None:
        """Certified search for a threshold piece ``thr`` that moves (see the class docstring).

        Guard ``g = |e| - thr(s)``, ``e = x_i - xs_i``, ``v = u_i``. From a point ``s`` with
        ``g(s) < 0``, ``B2 >= max |u_i'|`` and ``(L, D)`` (``|thr'| <= L``, ``-thr' >= D``)
        on ``[s, s + hb]``:

        * branch: ``f = sig e - thr`` for the ``sig`` whose Newton time
          ``(thr - sig e) / (sig v - thr')`` is the shortest (slope ``> 0``); ``hb = min(1.25
          h_N, s_end - s)``;
        * if ``sig v - B2 hb + D > 0``, ``f`` is increasing on ``[s, s + hb]``: the Newton
          point ``s + h`` is a bracket (``f >= 0`` there: safeguarded Newton on ``f' = sig
          u_i - thr'``) or no crossing of that branch up to it, provided the other branch
          stays below: ``-sig e + h max(0, -sig v + B2 h) < thr - L h``;
        * otherwise a safe step: no crossing while ``|e| + (|v| + L) h + B2 h^2 / 2 < thr(s)``.
        """
        st = self.stats
        st["predictions"] += 1
        ta = self.node_anchor[i]
        s = t_from - ta
        s_end = self.valid_until[i] - ta
        e, v = self.error_and_rate(i, s)
        steps = 0
        while steps < self.opts.budget or not (ta + s > t_from):
            steps = self._count_step(steps, i, ta, s, v, lambda s=s, e=e: piece.value(s)[0] - abs(e))
            if s >= s_end:
                return
            thr, dthr = piece.value(s)
            if abs(e) >= thr:
                self._push(ta + s, CROSS, i)
                return
            sig = 1.0 if (v > 0 or (v == 0 and e >= 0)) else -1.0
            hn = math.inf
            for sg in (1.0, -1.0):
                slope = sg * v - dthr
                if slope > 0:
                    h_sg = (thr - sg * e) / slope
                    if h_sg < hn:
                        hn, sig = h_sg, sg
            hb = min(1.25 * hn, s_end - s)
            B2 = self._bound(i, s, s + hb)
            L, D = piece.slope_bounds(s, s + hb)
            if sig * v - B2 * hb + D > 0:
                h = min(hn, hb)
                s_try = s + h
                if not (s_try > s):
                    self._push(ta + s, CROSS, i)
                    return
                if -sig * e + h * max(0.0, -sig * v + B2 * h) < thr - L * h:
                    e2, v2 = self.error_and_rate(i, s_try)
                    thr2, dthr2 = piece.value(s_try)
                    f2 = sig * e2 - thr2
                    if f2 >= 0:
                        root = self._newton(i, s, s_try, sig, f2, sig * v2 - dthr2, 0.0, piece)
                        self._push(ta + root, CROSS, i)
                        return
                    s, e, v = s_try, e2, v2
                    continue
            st["safe_steps"] += 1
            s = self._safe_step(i, ta, s, thr - abs(e), abs(v) + L, B2, hb, v)
            e, v = self.error_and_rate(i, s)
        self._push(ta + s, CHECK, i)

    def _newton(
        self,
        i: int,
        lo: float,
        hi: float,
        sig: float,
        f_hi: float,
        fp_hi: float,
        delta: float,
        piece: object | None = None,
    ) -> float:
        """Root of ``f = sig (x_i - xs_i) - delta`` in ``[lo, hi]``, where ``f`` is increasing
        (with a threshold ``piece``: ``f = sig (x_i - xs_i) - thr(s)``, ``thr, thr' =
        piece.value(s)``, and ``delta`` unused).

        ``f(lo) < 0 <= f(hi) = f_hi`` (slope ``fp_hi``). Newton steps from the latest point;
        a step that leaves the bracket is replaced by a Newton step from the upper end, then
        by bisection: the bracket always holds the root.
        """
        st = self.stats
        st["root_solves"] += 1
        xtol = self.opts.root_xtol + 4 * np.finfo(float).eps * abs(self.node_anchor[i] + hi)
        if fp_hi > 0 and f_hi <= fp_hi * xtol:
            return hi
        s = hi - f_hi / fp_hi if fp_hi > 0 else 0.5 * (lo + hi)
        if not (lo < s < hi):
            s = 0.5 * (lo + hi)
        for _ in range(100):
            st["newton_iterations"] += 1
            ee, vv = self.error_and_rate(i, s)
            if piece is None:
                f = sig * ee - delta
                fp = sig * vv
            else:
                thr, dthr = piece.value(s)
                f = sig * ee - thr
                fp = sig * vv - dthr
            if f == 0.0:
                return s
            if f < 0:
                lo = s
            else:
                hi, f_hi, fp_hi = s, f, fp
            s_new = s - f / fp if fp > 0 else 0.5 * (lo + hi)
            if not (lo < s_new < hi):
                s_new = hi - f_hi / fp_hi if fp_hi > 0 else 0.5 * (lo + hi)
                if not (lo < s_new < hi):
                    s_new = 0.5 * (lo + hi)
            if abs(s_new - s) <= xtol or hi - lo <= xtol:
                return min(max(s_new, lo), hi)
            s = s_new
        return s


def stalled_error(i: int, t: float, g: float, v: float) -> SimulationError:
    """The error of a crossing search that stalled (both loops raise it; the compiled one
    through :meth:`ClosedFormMachine.raise_stalled`)."""
    return SimulationError(
        f"the crossing search of node {i} stalled at t = {float(t)!r} "
        f"(guard gap {g:.3g}, slope {v:.3g}): a grazing contact."
    )
