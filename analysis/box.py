"""The weight box ``[lo, hi]`` and points in it.

Every directed weight of the orchestrated law stays in
``[lo, hi] = [min(a0, a_min, gamma_low a_max), max(a0, a_min, gamma_high a_max)]`` for
all time (:meth:`hybrid_oc.coupling.OrchestratedCoupling.weight_box`: each of ``a``,
``theta``, ``gamma`` is a first-order filter towards a target inside its range, and
``theta``'s target is ``a_min`` while idle, which may lie above ``gamma_high a_max``; the
algebraic weights copy or take maxima of such weights). A-priori
statements "for every trajectory" are statements about ``F(a)`` for ``a`` in this box.

Two readings of the box:

* ``"directed"``: the ``m`` directed weights vary independently (what the law allows
  in general; Remark 3 and 4 make some of them equal, which only shrinks the set);
* ``"symmetric"``: ``a_ij = a_ji`` (SETC-like, for comparison with docs/numerics.md).

Row ``i`` of ``F`` depends on node ``i``'s own weights only, and affinely: the
directed box is a *row-product* set, which is what makes the row-wise worst corner
of :func:`worst_corner` exact.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from hybrid_oc.coupling import CouplingLaw
from hybrid_oc.errors import ConfigError
from hybrid_oc.network import Network

__all__ = [
    "box_points",
    "box_vertices",
    "check_box",
    "weight_box",
    "worst_corner",
    "worst_corner_rates",
]


def check_box(lo: Any, hi: Any) -> tuple[float, float]:
    """Validate ``0 < lo <= hi < inf``; return floats.

    Raises
    ------
    ConfigError
        Naming ``lo``/``hi`` and the values.
    """
    try:
        lo_f, hi_f = float(lo), float(hi)
    except (TypeError, ValueError):
        raise ConfigError(f"`lo` and `hi` must be real numbers (got {lo!r}, {hi!r}).") from None
    if not (math.isfinite(lo_f) and math.isfinite(hi_f)):
        raise ConfigError(f"`lo` and `hi` must be finite (got {lo!r}, {hi!r}).")
    if not 0 < lo_f <= hi_f:
        raise ConfigError(f"the weight box needs 0 < `lo` <= `hi` (got lo={lo_f!r}, hi={hi_f!r}).")
    return lo_f, hi_f


def weight_box(law: CouplingLaw) -> tuple[float, float]:
    """``(lo, hi)`` of a coupling law (:meth:`~hybrid_oc.coupling.CouplingLaw.weight_box`), checked.

    Examples
    --------
    >>> import hybrid_oc as hoc
    >>> weight_box(hoc.OrchestratedCoupling(a_min=0.3, a_max=18.0))
    (0.3, 18.0)
    >>> weight_box(hoc.StaticCoupling(2.0))
    (2.0, 2.0)
    """
    if not isinstance(law, CouplingLaw):
        raise ConfigError(f"`law` must be a CouplingLaw (got {law!r}).")
    return check_box(*law.weight_box())


def _undirected_index(network: Network) -> np.ndarray:
    """For each directed edge, the index of its undirected edge (``e`` and ``rev[e]``
    share it)."""
    e = np.arange(network.m)
    key = np.minimum(e, network.rev)
    _, inv = np.unique(key, return_inverse=True)
    return inv


def box_vertices(
    network: Network,
    lo: float,
    hi: float,
    *,
    symmetric: bool = False,
    max_bits: int = 16,
    n_random: int = 4096,
    seed: int = 0,
) -> tuple[np.ndarray, bool]:
    """Vertices of the weight box, shape (K, m).

    Returns all ``2^q`` vertices (``q = m`` directed, ``q = m / 2`` symmetric) when
    ``q <= max_bits``, else ``n_random`` random vertices; the flag says whether the list
    is complete.
    """
    lo, hi = check_box(lo, hi)
    und = _undirected_index(network)
    q = int(und.max()) + 1 if symmetric else network.m
    if q <= max_bits:
        bits = np.array(list(itertools.product((0, 1), repeat=q)), dtype=bool)
        complete = True
    else:
        rng = np.random.default_rng(seed)
        bits = rng.random((n_random, q)) < 0.5
        complete = False
    vals = np.where(bits, hi, lo)
    if symmetric:
        vals = vals[:, und]
    return vals, complete


def box_points(
    network: Network,
    lo: float,
    hi: float,
    n: int,
    *,
    symmetric: bool = False,
    seed: int = 0,
) -> np.ndarray:
    """``n`` uniform random points of the box, shape (n, m)."""
    lo, hi = check_box(lo, hi)
    rng = np.random.default_rng(seed)
    und = _undirected_index(network)
    q = int(und.max()) + 1 if symmetric else network.m
    u = lo + (hi - lo) * rng.random((n, q))
    return u[:, und] if symmetric else u


def worst_corner(network: Network, v: Any, lo: float, hi: float) -> np.ndarray:
    """Row-wise worst corner of the box for ``v``: the weights minimising every
    ``(F v)_i`` at once, shape (m,).

    ``(F v)_i = sum_j a_ij c_ij`` with ``c_ij = (1 + k_i) v_i - v_j``; it is minimised
    by ``a_ij = lo`` where ``c_ij >= 0`` and ``a_ij = hi`` where ``c_ij < 0``. Rows are
    independent, so one weight vector minimises all rows: for every corner ``a``,
    ``F(a) v >= F(worst) v`` entrywise.
    """
    lo, hi = check_box(lo, hi)
    v = np.asarray(v, dtype=float)
    c = (1.0 + network.k[network.src]) * v[network.src] - v[network.dst]
    return np.where(c >= 0, lo, hi)


def worst_corner_rates(network: Network, v: Any, lo: float, hi: float) -> np.ndarray:
    """``min over the box of (F v)_i / v_i`` for every row ``i``, shape (n,)."""
    v = np.asarray(v, dtype=float)
    a = worst_corner(network, v, lo, hi)
    c = (1.0 + network.k[network.src]) * v[network.src] - v[network.dst]
    Fv = np.bincount(network.src, weights=a * c, minlength=network.n)
    return Fv / v
