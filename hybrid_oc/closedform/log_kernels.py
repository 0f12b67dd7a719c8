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

__all__ = ["log_square_peak", "lookup_pairs", "lookup_sorted", "rate_groups"]


@njit(cache=True, inline="always")
def _in_force(time, a, hi, tk):  # pragma: no cover - compiled
    """The last index in ``[a - 1, hi)`` whose ``time`` is at or before ``tk`` (``a - 1``
    when none of ``[a, hi)`` is): binary search, right side of equal times."""
    b = hi
    while a < b:
        mid = (a + b) >> 1
        if time[mid] <= tk:
            a = mid + 1
        else:
            b = mid
    return a - 1


@njit(cache=True)
def lookup_sorted(time, offsets, items, t, out):  # pragma: no cover - compiled
    """``out[k, j]``: the record of item ``items[j]`` in force at the sorted time ``t[k]``
    (the last one anchored at or before it; the item's first record before its first
    anchor): per item and time a binary search from the previous time's record,
    ``O(len(t) len(items) log records)``. ``time`` and ``offsets`` are an
    :class:`~hybrid_oc.closedform.history.AnchorLog`'s sorted arrays."""
    for j in range(items.size):
        i = items[j]
        r = offsets[i]
        for k in range(t.size):
            r = _in_force(time, r + 1, offsets[i + 1], t[k])
            out[k, j] = r


@njit(cache=True)
def lookup_pairs(time, offsets, items, t, out):  # pragma: no cover - compiled
    """``out[p]``: the record of item ``items[p]`` in force at ``t[p]`` (any order), one
    binary search per pair (:func:`lookup_sorted` for one item at many times)."""
    for q in range(t.size):
        i = items[q]
        out[q] = _in_force(time, offsets[i] + 1, offsets[i + 1], t[q])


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
def _value(rows, r, col0, rates, hcol, s):  # pragma: no cover - compiled
    """``sum_g e^{-rate_g s} (Horner in s of rate g's coefficients)`` of record ``r``."""
    G, P1 = hcol.shape
    acc = 0.0
    for g in range(G):
        top = P1 - 1
        while top > 0 and hcol[g, top] < 0:  # the group's highest power
            top -= 1
        poly = 0.0
        for p in range(top, -1, -1):
            q = hcol[g, p]
            poly = poly * s + (rows[r, col0 + q] if q >= 0 else 0.0)
        lam = rates[g]
        acc += poly if lam == 0.0 else poly * math.exp(-lam * s)
    return acc


@njit(cache=True, inline="always")
def _group(rtime, r, lo, hi, times):  # pragma: no cover - compiled
    """The records anchored at ``rtime[r]``'s instant: ``(the last of them, the instant,
    the next record's instant or inf, the first index of the sorted ``times`` at or after
    the instant)``, 0 for the item's first group: the times before it are the caller's
    to give the first record). The last of the group is in force until the next instant."""
    ta = rtime[r]
    first = r == lo
    while r + 1 < hi and rtime[r + 1] == ta:
        r += 1
    return r, ta, (rtime[r + 1] if r + 1 < hi else np.inf), (0 if first else np.searchsorted(times, ta))


@njit(cache=True, inline="always")
def _peak(peak, v):  # pragma: no cover - compiled
    """``max(peak, |v|)``, NaN once any value is NaN."""
    a = abs(v)
    if peak != peak or a != a:
        return np.nan
    return a if a > peak else peak


@njit(cache=True, inline="always")
def _bound(rows, r, col0, rates, hcol, L):  # pragma: no cover - compiled
    """``sum_q |c_q| max_{0 <= s <= L} s^p_q e^{-lam_q s}`` of record ``r``: a bound of its
    closed form on ``[t_a, t_a + L]`` (each term is unimodal, its peak at ``p / lam``)."""
    G, P1 = hcol.shape
    acc = 0.0
    for g in range(G):
        for p in range(P1):
            q = hcol[g, p]
            if q >= 0:
                acc += abs(rows[r, col0 + q]) * _term_max(rates[g], p, 0.0, L)
    return acc


@njit(cache=True, inline="always")
def _term_max(lam, p, a, b):  # pragma: no cover - compiled
    """``max_{a <= s <= b} s^p e^{-lam s}`` for ``0 <= a <= b`` (unimodal: the peak at
    ``p / lam``)."""
    sp = b if lam == 0.0 else min(max(p / lam, a), b)
    tm = 1.0
    for _ in range(p):
        tm *= sp
    return tm * math.exp(-lam * sp) if lam != 0.0 else tm


@njit(cache=True, inline="always")
def _slope_bound(rows, r, col0, rates, hcol, a, b):  # pragma: no cover - compiled
    """A bound of ``|f'|`` for ``s`` in ``[a, b]`` for record ``r``: ``(s^p e^{-lam s})' =
    (p s^{p-1} - lam s^p) e^{-lam s}``, each part bounded by its unimodal maximum."""
    G, P1 = hcol.shape
    acc = 0.0
    for g in range(G):
        lam = rates[g]
        for p in range(P1):
            q = hcol[g, p]
            if q < 0:
                continue
            d = lam * _term_max(lam, p, a, b) if lam != 0.0 else 0.0
            if p > 0:
                d += p * _term_max(lam, p - 1, a, b)
            acc += abs(rows[r, col0 + q]) * d
    return acc


#: Times per block of the dense pass of :func:`log_square_peak` (one value and a slope
#: bound decide whether the rest of a block can hold a new maximum).
BLOCK = 16

#: Relative margin of the skip tests of :func:`log_square_peak`: a computed value of a
#: record's closed form is within a few ulp (times the number of terms) of the exact one,
#: relative to ``sum_q |c_q s^p e^{-lam s}|``, which :func:`_bound` bounds.
RTOL = 1e-9


@njit(cache=True)
def log_square_peak(tg, tf, t_left, offsets, rtime, rows, col0, rates, hcol, sq, peak, peak_all):  # pragma: no cover
    """Per item ``i``, without storing the values (memory ``O(items)``):

    * ``sq[i]``: the sum of ``f_i(t)^2`` over the sorted times ``tg`` (compensated;
      ``inf`` if a square overflows);
    * ``peak[i]``: ``max |f_i|`` over ``tg``;
    * ``peak_all[i]``: ``max |f_i|`` over ``tg``, the sorted times ``tf`` and the left
      limits at the times of the sorted ``t_left`` where item ``i`` has a record
      (elsewhere ``f_i`` is continuous: its left limit is its value, which is among
      ``tg`` and ``tf`` when ``t_left`` is).

    The record in force at a time is the last one anchored at or before it
    (right-continuous), for a left limit the last one anchored strictly before it; times
    before an item's first instant take its first record (as its left limit there does).
    ``offsets`` (items + 1,) delimits each item's records in ``rtime``/``rows`` (in time
    order); the coefficients are ``rows[r, col0 + q]``.

    The times ``tf`` are evaluated only where they can raise the peak found so far: not
    at all in a record's interval when a bound ``b`` of its closed form there
    (:func:`_bound`) does not exceed it, else in blocks of :data:`BLOCK` times, each skipped
    after its first value ``f(s_a)`` when ``|f(s_a)| + D (s_b - s_a)`` (``D`` a bound of
    ``|f'|``, :func:`_slope_bound`) plus the rounding allowance ``RTOL b`` does not exceed
    it; nothing is skipped once the peak is not finite. A skipped value cannot change the
    maximum, so the result is the one of evaluating them all, at ``O(items * len(tg) +
    records)`` plus the blocks that can hold a new maximum. A NaN value makes the peaks
    NaN; an item without records gets NaN.
    """
    for i in range(offsets.size - 1):
        lo, hi = offsets[i], offsets[i + 1]
        acc = 0.0
        comp = 0.0
        pk = 0.0
        pa = 0.0
        if lo == hi:
            sq[i] = peak[i] = peak_all[i] = np.nan
            continue
        # the grid, record by record (the last of the records anchored at one instant is
        # in force from it); left limits where a group of records starts
        r = lo
        while r < hi:
            g0 = r
            r, ta, t_end, k = _group(rtime, r, lo, hi, tg)
            while k < tg.size and tg[k] < t_end:
                rk = r if tg[k] >= ta else lo  # before the item's first instant: its first record
                v = _value(rows, rk, col0, rates, hcol, tg[k] - rtime[rk])
                y = v * v  # Neumaier's compensated sum
                tot = acc + y
                if math.isfinite(tot):
                    comp += (acc - tot) + y if abs(acc) >= abs(y) else (y - tot) + acc
                acc = tot
                pk = _peak(pk, v)
                k += 1
            j = np.searchsorted(t_left, ta)
            if j < t_left.size and t_left[j] == ta:
                prev = g0 - 1 if g0 > lo else lo
                pa = _peak(pa, _value(rows, prev, col0, rates, hcol, ta - rtime[prev]))
            r += 1
        pa = _peak(pa, pk)
        # the other times, only in the intervals whose bound exceeds the peak so far
        r = lo
        while r < hi:
            r, ta, t_end, k = _group(rtime, r, lo, hi, tf)
            while k < tf.size and tf[k] < ta:  # before the item's first instant: its first record
                pa = _peak(pa, _value(rows, lo, col0, rates, hcol, tf[k] - rtime[lo]))
                k += 1
            if k < tf.size and tf[k] < t_end:
                L = min(t_end, tf[tf.size - 1]) - ta
                b = _bound(rows, r, col0, rates, hcol, L)
                # a computed value exceeds its exact one by at most a few ulp of
                # sum |c_q term_q| <= b: RTOL covers it; nothing is skipped once the
                # peak is not finite (a NaN must still come out)
                if not (b * (1.0 + RTOL) <= pa and math.isfinite(pa)):
                    # blocks [s_a, s_b]: |f| <= |f(s_a)| + D (s_b - s_a), D >= |f'| on [0, L];
                    # the rounding of the computed values: RTOL of b, not of |f(s_a)|
                    D = _slope_bound(rows, r, col0, rates, hcol, 0.0, L)
                    slack = RTOL * b
                    while k < tf.size and tf[k] < t_end:
                        sa = tf[k] - ta
                        va = _value(rows, r, col0, rates, hcol, sa)
                        pa = _peak(pa, va)
                        k1 = k + 1
                        kb = min(k + BLOCK, tf.size)
                        while kb > k1 and tf[kb - 1] >= t_end:
                            kb -= 1
                        if kb <= k1:
                            k = kb
                            continue
                        sb = tf[kb - 1] - ta
                        if not ((abs(va) + D * (sb - sa)) * (1.0 + RTOL) + slack <= pa and math.isfinite(pa)):
                            for kk in range(k1, kb):
                                pa = _peak(pa, _value(rows, r, col0, rates, hcol, tf[kk] - ta))
                        k = kb
            r += 1
        sq[i] = acc + comp if math.isfinite(acc) else acc
        peak[i] = pk
        peak_all[i] = pa
