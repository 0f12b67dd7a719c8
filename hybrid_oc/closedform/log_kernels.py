"""Compiled evaluation of an anchor log's closed forms at sorted times (numba).

An :class:`~hybrid_oc.closedform.history.AnchorLog` keeps, per item (node or edge), every
re-anchoring of its closed form: a record ``(t_a, row)`` whose coefficients ``c_q`` on a
:class:`~hybrid_oc.expoly.Basis` give ``f(t) = sum_q c_q (t - t_a)^{p_q} e^{-lam_q (t - t_a)}``
until the item's next record. :func:`log_values` evaluates that sum for every item at
sorted times in one forward scan per item, ``O(items * (log records + times))`` plus the records passed, with one
exponential per distinct rate and the powers of each rate by Horner's rule (no ``pow``):

``f = sum_g e^{-lam_g s} (c_{g,P} s + ... ) s + c_{g,0}``, rates ``lam_g`` ascending.

It is the exact arcs' evaluation of the control signal ``u`` for the metrics
(:mod:`hybrid_oc.metrics`); :func:`rate_groups` tabulates a basis for it.
tests/test_log_kernels.py checks it against ``Basis.values`` (to rounding).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hybrid_oc.expoly import Basis

__all__ = ["log_square_peak", "log_values", "rate_groups"]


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
def log_values(t, left, offsets, rtime, rows, col0, rates, hcol, out):  # pragma: no cover - compiled
    """``out[k, i]`` = item ``i``'s closed form at ``t[k]`` (``t`` sorted).

    The record in force is the last one anchored at ``t_a <= t`` (right-continuous), or
    at ``t_a < t`` when ``left`` (the left limit at a jump); before an item's first
    record, its first record. ``offsets`` (items + 1,) delimits each item's records in
    ``rtime``/``rows`` (in time order); the coefficients are ``rows[r, col0 + q]``.
    An item without records gives NaN.
    """
    K = t.size
    for i in range(offsets.size - 1):
        lo, hi = offsets[i], offsets[i + 1]
        if lo == hi:
            for k in range(K):
                out[k, i] = np.nan
            continue
        if K == 0:
            continue
        r = _record_at(rtime, lo, hi, t[0], left)
        for k in range(K):
            tk = t[k]
            if left:
                while r + 1 < hi and rtime[r + 1] < tk:
                    r += 1
            else:
                while r + 1 < hi and rtime[r + 1] <= tk:
                    r += 1
            out[k, i] = _value(rows, r, col0, rates, hcol, tk - rtime[r])


@njit(cache=True)
def log_square_peak(t, on_grid, t_left, offsets, rtime, rows, col0, rates, hcol, sq, peak, peak_all):  # pragma: no cover
    """Per item ``i``, without storing the values (memory ``O(items)``):

    * ``sq[i]``: the sum of ``f_i(t_k)^2`` over the times with ``on_grid[k]`` (compensated);
    * ``peak[i]``: ``max |f_i(t_k)|`` over those times;
    * ``peak_all[i]``: ``max |f_i|`` over all of ``t`` (right-continuous) and the left
      limits at the sorted times ``t_left``.

    Values as in :func:`log_values`; a NaN value makes the peaks NaN (and ``sq``).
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
                        comp += (acc - tot) + y if abs(acc) >= abs(y) else (y - tot) + acc
                        acc = tot
                        pk = _peak(pk, v)
                    pa = _peak(pa, v)
            if t_left.size:
                r = _record_at(rtime, lo, hi, t_left[0], True)
                for k in range(t_left.size):
                    tk = t_left[k]
                    while r + 1 < hi and rtime[r + 1] < tk:
                        r += 1
                    pa = _peak(pa, _value(rows, r, col0, rates, hcol, tk - rtime[r]))
        sq[i] = acc + comp
        peak[i] = pk
        peak_all[i] = pa
