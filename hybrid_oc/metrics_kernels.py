"""Compiled pass of the metrics over the event table (numba): the broadcast errors on the grid.

``xs_i`` is piecewise constant, set by node ``i``'s events (right-continuous). For the
paper's RMSE, :func:`grid_square_errors` sums ``(xs_i(t_k) - c(t_k))^2`` over the grid
per node in one forward scan of the node's events, ``O(n M + events)`` with no
``(M, n)`` array; :func:`hybrid_oc.metrics.arc_metrics` calls it for every engine's arc.
"""

from __future__ import annotations

from numba import njit

__all__ = ["grid_square_errors"]


@njit(cache=True)
def grid_square_errors(tk, c, order, bounds, ev_t, ev_x, pos, val, sq):  # pragma: no cover - compiled
    """Add ``sum_k (xs_i(t_k) - c_k)^2`` over the sorted block ``tk`` to ``sq[i]``.

    Node ``i``'s events are ``order[bounds[i]:bounds[i + 1]]`` (time order) of
    ``ev_t``/``ev_x``; ``xs_i(t)`` is the value of its last event at or before ``t``.
    ``pos[i]`` (events of node ``i`` applied so far) and ``val[i]`` (its ``xs`` after
    them; ``x0_i`` at the start) carry the scan from one block of the grid to the next.
    """
    M = tk.size
    for i in range(bounds.size - 1):
        lo, hi = bounds[i], bounds[i + 1]
        p = lo + pos[i]
        v = val[i]
        acc = sq[i]
        for k in range(M):
            t = tk[k]
            while p < hi and ev_t[order[p]] <= t:
                v = ev_x[order[p]]
                p += 1
            e = v - c[k]
            acc += e * e
        pos[i] = p - lo
        val[i] = v
        sq[i] = acc
