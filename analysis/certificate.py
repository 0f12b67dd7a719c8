"""A stability certificate that needs no slow variation (weighted max-norm).

Claim. If ``v > 0`` and ``F(a) v >= eps v`` for every ``a`` in the weight box, then
for *any* measurable time variation of the weights inside the box the unforced error
``e' = -F(G(t)) e`` (eq. ``exponential_stability``) satisfies
``||e(t)||_v <= exp(-eps t) ||e(0)||_v`` with ``||e||_v = max_i |e_i| / v_i``.

Proof sketch (it is what the tests check numerically). ``-F`` is Metzler (``a_ij >= 0``).
Let ``i`` attain ``rho = ||e||_v`` with ``e_i = rho v_i > 0`` (the other sign is
symmetric). Then ``e_i' = -F_ii e_i + sum_j a_ij e_j + w_i <= -rho (F v)_i + w_i
<= -eps rho v_i + |w_i|``, so the upper Dini derivative of ``||e||_v`` is at most
``-eps ||e||_v + ||w||_v``. With the input ``w = F x~ - 1 c'`` of eq.
``error_dynamics``, ``|x~_i| <= delta`` (eq. ``outer_event_rule``) and ``|c'| <= C1``::

    ||e(t)||_v <= exp(-eps t) ||e(0)||_v + (1 - exp(-eps t)) W / eps,
    W = max_i (hi deg_i (2 + k_i) delta + C1) / v_i,

an explicit ultimate bound ``|e_i| <= v_i W / eps``.

Finding ``v``. ``(F(a) v)_i = sum_j a_ij c_ij(v)`` with ``c_ij = (1 + k_i) v_i - v_j`` is
affine in row ``i``'s own weights, so the ``2^{deg i}`` corner constraints of row ``i``
reduce to one: ``sum_j min(lo c_ij, hi c_ij) >= eps v_i`` (the worst corner is explicit,
``a_ij = lo`` if ``c_ij >= 0`` else ``hi``). The left side is concave in ``v``, so the
constraint is convex and has an *exact* LP epigraph form with one auxiliary
``s_ij <= lo c_ij``, ``s_ij <= hi c_ij`` per directed edge: no sign pattern has to be
guessed. For fixed ``eps`` the LP maximises a common slack ``r`` over
``v >= 0, sum v = n``; ``eps`` is found by bisection (``method="lp"``, with
:func:`scipy.optimize.linprog`, HiGHS). ``method="policy"`` iterates instead: Perron
vector of the current worst corner, new worst corner for it, until the corner repeats;
because the box is a row-product set this converges to ``min over the box of
tau(F)``, which is also the optimum of the LP. Either way the returned ``v`` is
verified a posteriori at its worst corner (in floating point, and in exact rational
arithmetic of the floats when ``exact=True``): the reported ``rate`` is that verified
value, not the LP's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
import scipy.sparse as sps
from scipy.optimize import linprog

from analysis._results import ConditionCheck, Evidence, ResultMixin, format_rows
from analysis.box import check_box, worst_corner, worst_corner_rates
from analysis.matrices import closed_loop_dense, closed_loop_sparse
from hybrid_oc.errors import ConfigError
from hybrid_oc.network import Network

__all__ = [
    "MaxNormCertificate",
    "TrajectoryBoundCheck",
    "UltimateBound",
    "check_error_bound",
    "maxnorm_certificate",
    "ultimate_bound",
    "verify_rate_exact",
]


@dataclass(frozen=True)
class MaxNormCertificate(ResultMixin):
    """``v > 0`` with ``F(a) v >= rate * v`` for every ``a`` in ``[lo, hi]^m``.

    Attributes
    ----------
    rate : float
        Verified ``min_i min_{a in box} (F(a) v)_i / v_i`` (evaluated at the explicit
        worst corner); the certified decay rate and a certified lower bound on
        ``inf_{a in box} min Re lambda(F(a))``.
    v : ndarray, shape (n,)
        The weight vector, normalised to ``max v = 1``.
    lo, hi : float
        The box.
    method : str
        ``"lp"`` or ``"policy"``.
    lp_rate : float
        The rate the search reached before verification.
    upper_rate : float
        ``tau(F)`` at the worst corner of ``v``: no ``v`` can certify more than this.
    exact_rate : float or None
        The verified rate recomputed in exact rational arithmetic (``None`` if skipped).
    worst : ndarray, shape (m,)
        The worst corner for ``v``.
    iterations : int
        LP solves (bisection) or policy steps.
    holds : bool
        ``rate > 0``: the certificate proves exponential stability.
    detail : str
    """

    rate: float
    v: np.ndarray
    lo: float
    hi: float
    method: str
    lp_rate: float
    upper_rate: float
    exact_rate: float | None
    worst: np.ndarray
    iterations: int
    holds: bool
    detail: str

    @property
    def kappa(self) -> float:
        """``max v / min v``: converts ``||.||_v`` to ``||.||_inf``."""
        return float(np.max(self.v) / np.min(self.v))

    def check(self) -> ConditionCheck:
        return ConditionCheck.ge(
            "certificate.rate",
            self.rate,
            0.0,
            evidence=Evidence.CERTIFIED,
            equation="exponential_stability",
            detail=f"F(a) v >= eps v on the whole box [{self.lo:g}, {self.hi:g}] "
            f"({self.method}; upper {self.upper_rate:.4g}); " + self.detail,
        )

    def format_table(self) -> str:
        rows = [
            ["box [lo, hi]", f"[{self.lo:g}, {self.hi:g}]"],
            ["certified rate eps", self.rate],
            ["exact-arithmetic rate", self.exact_rate],
            ["search rate", self.lp_rate],
            ["tau(F) at worst corner", self.upper_rate],
            ["kappa(v) = max v / min v", self.kappa],
            ["v", np.array2string(self.v, precision=4)],
            ["method, iterations", f"{self.method}, {self.iterations}"],
        ]
        return format_rows(["quantity", "value"], rows, max_width=100)


def _tau(network: Network, a: np.ndarray) -> tuple[float, np.ndarray]:
    """``tau(F(a))`` and its Perron vector (positive, max 1)."""
    if network.n <= 200:
        F = closed_loop_dense(network, a)
        w, V = np.linalg.eig(F)
        k = int(np.argmin(w.real))
        v = np.real(V[:, k])
        lam = float(w[k].real)
    else:
        import scipy.sparse.linalg as spla

        lam_c, vec = spla.eigs(closed_loop_sparse(network, a).tocsc(), k=1, sigma=0.0)
        v = np.real(vec[:, 0])
        lam = float(lam_c[0].real)
    v = v * np.sign(v[np.argmax(np.abs(v))])
    return lam, v / np.max(v)


def verify_rate_exact(network: Network, v: Any, lo: float, hi: float) -> float:
    """``min_i min_{a in box} (F(a) v)_i / v_i`` in exact rational arithmetic.

    ``v``, ``lo`` and ``hi`` are taken as the exact rationals their floats represent,
    so the result (rounded to float at the end) carries no rounding error of the
    verification itself. Cost ``O(m)`` fraction operations.
    """
    lo_q, hi_q = Fraction(float(lo)), Fraction(float(hi))
    vq = [Fraction(float(x)) for x in np.asarray(v, dtype=float)]
    if any(x <= 0 for x in vq):
        raise ConfigError("`v` must be entrywise positive.")
    k = network.k
    acc = [Fraction(0)] * network.n
    for i, j in zip(network.src.tolist(), network.dst.tolist(), strict=True):
        c = (1 + int(k[i])) * vq[i] - vq[j]
        acc[i] += (lo_q if c >= 0 else hi_q) * c
    return float(min(acc[i] / vq[i] for i in range(network.n)))


def _lift(v: Any) -> np.ndarray:
    """Make ``v`` strictly positive (the LP may return zeros where the slack allowed
    them; a small lift keeps the inequalities strict, verification decides)."""
    v = np.maximum(np.asarray(v, dtype=float), 0.0)
    if np.any(v <= 0):
        v = v + 1e-9 * np.max(v) if np.max(v) > 0 else np.ones_like(v)
    return v / np.max(v)


def _policy(
    network: Network, lo: float, hi: float, a: np.ndarray, max_iter: int
) -> tuple[np.ndarray, float, int]:
    """Policy iteration: Perron vector of the corner ``a``, then the worst corner of that
    vector, until a corner repeats. Returns the best verified ``v``, the last ``tau`` and
    the number of steps."""
    seen: set[bytes] = set()
    best_v = None
    best_rate = -math.inf
    lam = -math.inf
    steps = 0
    for _ in range(max_iter):
        steps += 1
        lam, v = _tau(network, a)
        if np.all(v > 0):
            r = float(np.min(worst_corner_rates(network, v, lo, hi)))
            if r > best_rate:
                best_rate, best_v = r, v
        else:
            v = np.abs(v) + 1e-300
        a_new = worst_corner(network, v, lo, hi)
        key = a_new.tobytes()
        if key in seen or np.array_equal(a_new, a):
            break
        seen.add(key)
        a = a_new
    return (best_v if best_v is not None else np.ones(network.n)), lam, steps


def _lp_feasible(network: Network, lo: float, hi: float, eps: float) -> tuple[float, np.ndarray]:
    """Max common slack ``r`` of ``sum_j s_ij - eps v_i >= r`` (see module doc)."""
    n, m = network.n, network.m
    src, dst = network.src, network.dst
    kk = 1.0 + network.k[src]
    rows_e = np.arange(m)
    # Variables: v (n), s (m), r (1).  Constraints A_ub z <= 0.
    # s_e - lo*(kk v_i - v_j) <= 0   and   s_e - hi*(kk v_i - v_j) <= 0
    blocks = []
    for g in (lo, hi):
        A_v = sps.csr_matrix(
            (
                np.concatenate([-g * kk, g * np.ones(m)]),
                (np.concatenate([rows_e, rows_e]), np.concatenate([src, dst])),
            ),
            shape=(m, n),
        )
        A_s = sps.identity(m, format="csr")
        blocks.append(sps.hstack([A_v, A_s, sps.csr_matrix((m, 1))]))
    # -sum_{e in row i} s_e + eps v_i + r <= 0
    A_row_s = sps.csr_matrix((-np.ones(m), (src, rows_e)), shape=(n, m))
    A_row = sps.hstack([eps * sps.identity(n), A_row_s, sps.csr_matrix(np.ones((n, 1)))])
    A_ub = sps.vstack([*blocks, A_row]).tocsr()
    b_ub = np.zeros(A_ub.shape[0])
    A_eq = sps.hstack([sps.csr_matrix(np.ones((1, n))), sps.csr_matrix((1, m + 1))]).tocsr()
    c = np.zeros(n + m + 1)
    c[-1] = -1.0
    bounds = [(0.0, None)] * n + [(None, None)] * m + [(None, 1.0)]
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[float(n)], bounds=bounds, method="highs")
    if res.status != 0:
        return -math.inf, np.ones(n)
    return float(res.x[-1]), np.asarray(res.x[:n])


def maxnorm_certificate(
    network: Network,
    lo: float,
    hi: float,
    *,
    method: str = "lp",
    rtol: float = 1e-6,
    max_iter: int = 100,
    exact: bool | None = None,
) -> MaxNormCertificate:
    """Largest ``eps`` with a common ``v > 0``, ``F(a) v >= eps v`` on the whole box.

    Parameters
    ----------
    network : Network
    lo, hi : float
        The weight box (``lo == hi`` gives ``tau(F(lo 1))``, the Collatz-Wielandt max-min).
    method : {"lp", "policy"}
        LP with bisection on ``eps`` (default) or policy iteration on the worst corner.
    rtol : float
        Relative bisection tolerance on ``eps``.
    max_iter : int
        Cap on LP solves / policy steps.
    exact : bool, optional
        Recompute the verified rate in exact rational arithmetic (default: when
        ``m <= 20000``).

    Returns
    -------
    MaxNormCertificate

    Examples
    --------
    >>> from hybrid_oc.network import Network
    >>> net = Network(4, [(0, 1), (1, 2), (2, 3)], leaders=[0])
    >>> cert = maxnorm_certificate(net, 1.0, 1.0)
    >>> round(cert.rate, 6), round(float(np.min(np.linalg.eigvals(
    ...     closed_loop_dense(net, np.ones(6))).real)), 6)
    (0.120615, 0.120615)
    """
    lo, hi = check_box(lo, hi)
    if method not in ("lp", "policy"):
        raise ConfigError(f"`method` must be 'lp' or 'policy' (got {method!r}).")
    if not (0 < rtol < 1):
        raise ConfigError(f"`rtol` must be in (0, 1) (got {rtol!r}).")
    m = network.m
    # Upper bracket: tau at the all-lo corner (any v certifies at most that).
    tau_lo, _ = _tau(network, np.full(m, lo))
    iterations = 0
    polished = False
    if method == "policy":
        v, search, k = _policy(network, lo, hi, np.full(m, lo), max_iter)
        iterations += k
    else:
        lo_e, hi_e = 0.0, max(tau_lo, 0.0)
        v = np.ones(network.n)
        search = 0.0
        r0, v0 = _lp_feasible(network, lo, hi, 0.0)
        iterations += 1
        if r0 > 0:
            v = v0
            while hi_e - lo_e > rtol * max(hi_e, 1e-300) and iterations < max_iter:
                mid = 0.5 * (lo_e + hi_e)
                r, vm = _lp_feasible(network, lo, hi, mid)
                iterations += 1
                if r > 0:
                    lo_e, v = mid, vm
                else:
                    hi_e = mid
            search = lo_e
        else:
            search = -math.inf
        v = _lift(v)
        # Polish: policy iteration from the LP's worst corner. HiGHS works to ~1e-7
        # feasibility, so rates below that (large graphs, wide boxes) need it; the
        # better verified vector is kept.
        v_p, _, k = _policy(network, lo, hi, worst_corner(network, v, lo, hi), max_iter)
        iterations += k
        r_lp = float(np.min(worst_corner_rates(network, v, lo, hi)))
        if float(np.min(worst_corner_rates(network, v_p, lo, hi))) > r_lp:
            v, polished = v_p, True
    v = _lift(v)
    worst = worst_corner(network, v, lo, hi)
    rate = float(np.min(worst_corner_rates(network, v, lo, hi)))
    upper, _ = _tau(network, worst)
    if exact is None:
        exact = m <= 20000
    exact_rate = verify_rate_exact(network, v, lo, hi) if exact else None
    if exact_rate is not None:
        rate = min(rate, exact_rate)
    holds = rate > 0
    if holds:
        detail = "verified at the row-wise worst corner" + (
            " (LP vector polished by policy iteration)" if polished else ""
        )
    else:
        detail = (
            "no v > 0 with F v > 0 on the whole box was found "
            f"(search rate {search:.3g}, tau at all-lo corner {tau_lo:.3g})"
        )
    return MaxNormCertificate(
        rate=rate,
        v=v,
        lo=lo,
        hi=hi,
        method=method,
        lp_rate=float(search),
        upper_rate=float(upper),
        exact_rate=exact_rate,
        worst=worst,
        iterations=iterations,
        holds=holds,
        detail=detail,
    )


# --------------------------------------------------------------------------- bounds on e
@dataclass(frozen=True)
class UltimateBound(ResultMixin):
    """Explicit bound on ``e = x - c 1`` from a :class:`MaxNormCertificate`.

    Attributes
    ----------
    rate : float
        ``eps``.
    W : float
        ``sup_t ||F x~ - 1 c'||_v <= max_i (hi deg_i (2 + k_i) delta + C1) / v_i``.
    ultimate_v : float
        ``W / eps``: ``limsup ||e||_v``.
    per_node : ndarray, shape (n,)
        ``v_i W / eps``: ultimate bound on ``|e_i|``.
    ultimate_inf : float
        ``max_i v_i W / eps`` = ``W / eps`` (``max v = 1``).
    e0_v : float
        ``||e(0)||_v`` (``nan`` when no initial state was given).
    sup_v : float
        ``max(||e(0)||_v, W / eps)``: bound on ``||e(t)||_v`` for all ``t``.
    delta, c1 : float
        Inputs.
    """

    rate: float
    v: np.ndarray
    W: float
    ultimate_v: float
    per_node: np.ndarray
    ultimate_inf: float
    e0_v: float
    sup_v: float
    delta: float
    c1: float
    hi: float

    def envelope(self, t: Any) -> np.ndarray:
        """``exp(-eps t) ||e0||_v + (1 - exp(-eps t)) W / eps``, shape of ``t``."""
        t = np.asarray(t, dtype=float)
        d = np.exp(-self.rate * t)
        return d * self.e0_v + (1 - d) * self.ultimate_v

    def format_table(self) -> str:
        rows = [
            ["rate eps", self.rate],
            ["W = sup ||F x~ - 1 c'||_v (a priori)", self.W],
            ["ultimate bound ||e||_v <= W/eps", self.ultimate_v],
            ["ultimate |e_i| <= v_i W/eps", np.array2string(self.per_node, precision=4)],
            ["||e(0)||_v", self.e0_v],
            ["sup_t ||e(t)||_v <=", self.sup_v],
        ]
        return format_rows(["quantity", "value"], rows, max_width=100)


def ultimate_bound(
    network: Network,
    certificate: MaxNormCertificate,
    delta: float,
    c1: float,
    *,
    e0: Any = None,
) -> UltimateBound:
    """Ultimate bound on ``e`` given ``|x~_i| <= delta`` and ``sup |c'| <= c1``.

    Parameters
    ----------
    network : Network
    certificate : MaxNormCertificate
        Must hold (``rate > 0``).
    delta : float
        Broadcast threshold (eq. ``outer_event_rule``).
    c1 : float
        ``sup_t |c'(t)|`` (``command.derivative_bound()``).
    e0 : array_like, shape (n,), optional
        ``x(0) - c(0) 1`` for the transient envelope.
    """
    if not certificate.holds:
        raise ConfigError("`certificate` does not hold (rate <= 0): no ultimate bound follows from it.")
    for name, val in (("delta", delta), ("c1", c1)):
        if not (math.isfinite(val) and val >= 0):
            raise ConfigError(f"`{name}` must be finite and >= 0 (got {val!r}).")
    v = certificate.v
    num = certificate.hi * network.degree * (2.0 + network.k) * delta + c1
    W = float(np.max(num / v))
    ult = W / certificate.rate
    if e0 is None:
        e0v = math.nan
        sup = math.nan
    else:
        e0 = np.asarray(e0, dtype=float)
        if e0.shape != (network.n,):
            raise ConfigError(f"`e0` must have shape ({network.n},) (got {e0.shape}).")
        e0v = float(np.max(np.abs(e0) / v))
        sup = max(e0v, ult)
    return UltimateBound(
        rate=certificate.rate,
        v=v,
        W=W,
        ultimate_v=ult,
        per_node=v * ult,
        ultimate_inf=float(np.max(v * ult)),
        e0_v=e0v,
        sup_v=sup,
        delta=float(delta),
        c1=float(c1),
        hi=certificate.hi,
    )


@dataclass(frozen=True)
class TrajectoryBoundCheck(ResultMixin):
    """A simulated ``e(t)`` against the a-priori envelope and an a-posteriori bound.

    Attributes
    ----------
    times : ndarray, shape (N,)
    e_v : ndarray, shape (N,)
        ``||e(t)||_v`` of the simulation.
    envelope : ndarray, shape (N,)
        A-priori ``exp(-eps t) ||e0||_v + (1 - exp(-eps t)) W / eps``.
    posterior : ndarray, shape (N,)
        Comparison-lemma bound with the measured rate ``eps(t) = min_i (F(t) v)_i / v_i``
        and the measured input norm ``||w(t)||_v`` (trapezoid quadrature on the grid).
    w_v : ndarray, shape (N,)
        Measured ``||F x~ - 1 c'||_v``.
    max_xtilde : float
        ``max_{t,i} |x~_i(t)|`` (must be ``<= delta``).
    """

    times: np.ndarray
    e_v: np.ndarray
    envelope: np.ndarray
    posterior: np.ndarray
    w_v: np.ndarray
    rate_t: np.ndarray
    max_xtilde: float
    delta: float
    W: float

    def checks(self) -> list[ConditionCheck]:
        r_env = float(np.max(self.e_v / self.envelope))
        r_post = float(np.max(self.e_v / self.posterior))
        return [
            ConditionCheck.le(
                "bound.xtilde",
                self.max_xtilde,
                self.delta,
                rtol=1e-6,
                evidence=Evidence.MEASURED,
                equation="outer_event_rule",
                detail="max |x_i - xs_i| over samples vs the bound's delta (delta + Ts sup|u| for a sampled engine)",
            ),
            ConditionCheck.le(
                "bound.input",
                float(np.max(self.w_v)),
                self.W,
                rtol=1e-9,
                evidence=Evidence.MEASURED,
                equation="error_dynamics",
                detail="measured ||F x~ - 1 c'||_v against the a-priori W",
            ),
            ConditionCheck.le(
                "bound.envelope",
                r_env,
                1.0,
                rtol=1e-9,
                evidence=Evidence.MEASURED,
                equation="error_dynamics",
                detail="max_t ||e(t)||_v / a-priori envelope (must be <= 1)",
            ),
            ConditionCheck.le(
                "bound.posterior",
                r_post,
                1.0,
                rtol=1e-3,
                evidence=Evidence.MEASURED,
                equation="error_dynamics",
                detail="max_t ||e(t)||_v / a-posteriori comparison bound (sampled quadrature)",
            ),
        ]


def check_error_bound(
    network: Network,
    bound: UltimateBound,
    times: Any,
    e: Any,
    xtilde: Any,
    cdot: Any,
    weights: Any,
) -> TrajectoryBoundCheck:
    """Compare a simulated error with the certificate's bounds.

    Parameters
    ----------
    network : Network
    bound : UltimateBound
        From :func:`ultimate_bound` (with ``e0``).
    times : array_like, shape (N,)
        Sorted sample times starting at 0.
    e : array_like, shape (N, n)
        ``x(t) - c(t) 1``.
    xtilde : array_like, shape (N, n)
        ``x(t) - xs(t)``.
    cdot : array_like, shape (N,)
        ``c'(t)``.
    weights : array_like, shape (N, m)
        Effective weights (for the measured input and rate).
    """
    t = np.asarray(times, dtype=float)
    E = np.asarray(e, dtype=float)
    X = np.asarray(xtilde, dtype=float)
    cd = np.asarray(cdot, dtype=float)
    W = np.asarray(weights, dtype=float)
    N = t.size
    for name, arr, shape in (
        ("e", E, (N, network.n)),
        ("xtilde", X, (N, network.n)),
        ("cdot", cd, (N,)),
        ("weights", W, (N, network.m)),
    ):
        if arr.shape != shape:
            raise ConfigError(f"`{name}` must have shape {shape} (got {arr.shape}).")
    v = bound.v
    src, dst = network.src, network.dst
    kk = 1.0 + network.k[src]
    # (F y)_i = sum_j a_ij ((1 + k_i) y_i - y_j), vectorised over time.
    Fx = np.add.reduceat(W * (kk * X[:, src] - X[:, dst]), network.indptr[:-1], axis=1)
    w = Fx - cd[:, None]
    w_v = np.max(np.abs(w) / v, axis=1)
    c_v = kk * v[src] - v[dst]
    rate_t = np.min(np.add.reduceat(W * c_v, network.indptr[:-1], axis=1) / v, axis=1)
    e_v = np.max(np.abs(E) / v, axis=1)
    env = bound.envelope(t - t[0])
    # A-posteriori: y' = -eps(t) y + w_v(t), y(0) = ||e(0)||_v, exact on each sample
    # interval for piecewise-constant data taken as the worse endpoint.
    post = np.empty(N)
    post[0] = e_v[0]
    dt = np.diff(t)
    r = np.minimum(rate_t[1:], rate_t[:-1])
    wv = np.maximum(w_v[1:], w_v[:-1])
    for k in range(N - 1):
        d = math.exp(-r[k] * dt[k])
        grow = dt[k] if r[k] == 0 else (1 - d) / r[k]
        post[k + 1] = d * post[k] + grow * wv[k]
    return TrajectoryBoundCheck(
        times=t,
        e_v=e_v,
        envelope=env,
        posterior=post,
        w_v=w_v,
        rate_t=rate_t,
        max_xtilde=float(np.max(np.abs(X))),
        delta=bound.delta,
        W=bound.W,
    )
