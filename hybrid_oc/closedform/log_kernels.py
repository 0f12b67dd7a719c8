"""Compiled evaluation of an anchor log's closed forms at sorted times (numba).

An :class:`~hybrid_oc.closedform.history.AnchorLog` keeps, per item (node or edge), every
re-anchoring of its closed form: a record ``(t_a, row)`` whose coefficients ``c_q`` on a
:class:`~hybrid_oc.expoly.Basis` give ``f(t) = sum_q c_q (t - t_a)^{p_q} e^{-lam_q (t - t_a)}``
until the item's next record. :func:`log_square_peak` evaluates that sum for every item
at sorted times in one forward scan per item, ``O(items * (log records + times) +
records)``, with one exponential per distinct rate and the powers of each rate by
Horner's rule (no ``pow``):

``f = sum_g e^{-lam_g s} (c_{g,P} s + ... ) s + c_{g,0}``, rates ``lam_g`` ascending.

and reduces it to the sums of squares and peaks the metrics need. It is the exact arcs'
evaluation of the control signal ``u`` for the metrics (:mod:`hybrid_oc.metrics`);
:func:`rate_groups` tabulates a basis for it. tests/test_log_kernels.py checks it against
``control_signal`` of the evaluated weights (to rounding).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hybrid_oc.expoly import Basis

__all__ = ["log_square_peak", "rate_groups"]


def rate_groups(basis: Basis) -> tuple[np.ndarray, np.ndarray]:
    """``(rates, hcol)``: the basis's distinct rates (ascending) and, per rate and power
    ``p = 0..P``, the column of the term ``s^p e^{-rate s}`` (-1: no such term)."""
    rates = np.unique(basis.lam)
    pmax = int(basis.pw.max()) if basis.nb else 0
    hcol = np.full((rates.size, pmax + 1), -1, dtype=np.int64)
    for q, (lam, p) in enumerate(basis.keys):
        hcol[int(np.searchsorted(rates, lam)), int(p)] = q
    return rates.astype(float), hcol


@njit(cache=True, inline="always")
def _record_at(rtime, lo, hi, tk, left):  # pragma: no cover - compiled
    """The record in force at ``tk``: the last anchored at ``t_a <= tk`` (``t_a < tk`` if
    ``left``), or the item's first record before it (binary search in ``[lo, hi)``)."""
    if left:
        r = lo + np.searchsorted(rtime[lo:hi], tk, side="left") - 1
    else:
        r = lo + np.searchsorted(rtime[lo:hi], tk, side="right") - 1
    return max(lo, r)


@njit(cache=True, inline="always")
def _value(rows, r, col0, rates, hcol, s):  # pragma: no cover - compiled
    """``sum_g e^{-rate_g s} (Horner in s of rate g's coefficients)`` of record ``r``."""
    G, P1 = hcol.shape
    acc = 0.0
    for g in range(G):
        poly = 0.0
        for p in range(P1 - 1, -1, -1):
            q = hcol[g, p]
            poly = poly * s + (rows[r, col0 + q] if q >= 0 else 0.0)
        lam = rates[g]
        acc += poly if lam == 0.0 else poly * math.exp(-lam * s)
    return acc


@njit(cache=True, inline="always")
def _peak(peak, v):  # pragma: no cover - compiled
    """``max(peak, |v|)``, NaN once any value is NaN."""
    a = abs(v)
    if peak != peak or a != a:
        return np.nan
    return a if a > peak else peak


@njit(cache=True)
def log_square_peak(t, on_grid, t_left, offsets, rtime, rows, col0, rates, hcol, sq, peak, peak_all):  # pragma: no cover
    """Per item ``i``, without storing the values (memory ``O(items)``):

    * ``sq[i]``: the sum of ``f_i(t_k)^2`` over the times with ``on_grid[k]``
      (compensated; ``inf`` if a square overflows);
    * ``peak[i]``: ``max |f_i(t_k)|`` over those times;
    * ``peak_all[i]``: ``max |f_i|`` over all of ``t`` and the left limits at the times of
      the sorted ``t_left`` where item ``i`` has a record (elsewhere ``f_i`` is continuous
      and its left limit is its value, already among ``t`` when ``t_left`` is part of it).

    ``t`` is sorted. The record in force at a time is the last one anchored at or before
    it (right-continuous), for a left limit the last one anchored strictly before it;
    before an item's first record, its first record. ``offsets`` (items + 1,) delimits
    each item's records in ``rtime``/``rows`` (in time order); the coefficients are
    ``rows[r, col0 + q]``. A NaN value makes the peaks NaN; an item without records gets
    NaN.
    """
    K = t.size
    for i in range(offsets.size - 1):
        lo, hi = offsets[i], offsets[i + 1]
        acc = 0.0
        comp = 0.0
        pk = 0.0
        pa = 0.0
        if lo == hi:
            acc = pk = pa = np.nan
        else:
            if K:
                r = _record_at(rtime, lo, hi, t[0], False)
                for k in range(K):
                    tk = t[k]
                    while r + 1 < hi and rtime[r + 1] <= tk:
                        r += 1
                    v = _value(rows, r, col0, rates, hcol, tk - rtime[r])
                    if on_grid[k]:  # Neumaier's compensated sum
                        y = v * v
                        tot = acc + y
                        if math.isfinite(tot):
                            comp += (acc - tot) + y if abs(acc) >= abs(y) else (y - tot) + acc
                        acc = tot
                        pk = _peak(pk, v)
                    pa = _peak(pa, v)
            # left limits at the instants of t_left where a group of records starts: the
            # record before the group (the item's first record for the first group)
            for r in range(lo, hi):
                ta = rtime[r]
                if r > lo and ta == rtime[r - 1]:
                    continue
                j = np.searchsorted(t_left, ta)
                if j < t_left.size and t_left[j] == ta:
                    prev = r - 1 if r > lo else lo
                    pa = _peak(pa, _value(rows, prev, col0, rates, hcol, ta - rtime[prev]))
        sq[i] = acc + comp if math.isfinite(acc) else acc
        peak[i] = pk
        peak_all[i] = pa
