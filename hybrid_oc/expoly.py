"""Exponential polynomials: the algebra of every closed form between two broadcasts.

An *exponential polynomial* (EP) is a finite sum ``sum_q c_q s^{p_q} e^{-lambda_q s}``.
Between two broadcasts every target of the flow is constant, so the edge-weight filters
(a cascade of first-order lags), the canonical command on a half period and therefore
the control signal and the node states are EPs of the time ``s`` since an anchor. This
module holds the algebra only (no model): building the solution of a lag driven by an
EP (:func:`ep_lag`, including the confluent case of equal rates and one basis for a
cluster of close rates, :func:`cluster_centres`), a vectorised term
basis with values, integrals and per-term bounds (:class:`Basis`), products of bases
(:func:`product_keys`), the regularised incomplete gamma function used to integrate a
term without cancellation (:func:`reg_gamma`), and exact root isolation of an EP by
Rolle's theorem (:func:`ep_roots`). docs/numerics.md, "Exact solution between
broadcasts", explains the choices.

During set-up an EP is a dict ``{(lam, p): coef}``; the coefficients may be vectors
(linear in the inputs of a filter), which is how a law states its filter's closed form
once for all edges.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

__all__ = [
    "NEAR_RATE_GAP",
    "TAYLOR_TOL",
    "Basis",
    "cluster_centres",
    "ep_add",
    "ep_eval_groups",
    "ep_lag",
    "ep_roots",
    "ep_scale",
    "int_power",
    "product_keys",
    "reg_gamma",
]

# during set-up the coefficients are vectors (linear in the inputs of the edge filter).


def ep_add(out: dict, key: tuple[float, int], c: Any) -> None:
    out[key] = out[key] + c if key in out else c


#: Relative gap between two neighbouring rates (relative to the larger one) up to which
#: distinct rates count as close: a cluster of close rates shares one basis
#: (:func:`cluster_centres`, :func:`ep_lag`).
NEAR_RATE_GAP = 0.02

#: Bound on the truncation error of the cluster's series (:func:`ep_lag`), relative to its
#: largest term (the float default; an exact number type passes one below its precision).
TAYLOR_TOL = 1e-17


def _taylor_order(mu: float, lam: float, p: int, tol: float) -> int | None:
    """Smallest ``K`` with ``sup_s |c s^p e^{-lam s} (e^{-kap s} - T_K(kap s))|`` below the tolerance.

    ``kap = mu - lam`` and ``T_K`` is the Taylor polynomial of ``e^{-kap s}`` of degree ``K``.
    Lagrange's remainder bounds the difference by ``|kap s|^(K+1) / (K+1)! max(1, e^{-kap s})``,
    so the error is at most ``|c| |kap|^(K+1) / (K+1)! sup_s s^n e^{-m s}`` with
    ``n = p + K + 1``, ``m = min(mu, lam)`` and ``sup_s s^n e^{-m s} = (n / (m e))^n``; it is
    compared with ``sup_s |c s^p e^{-mu s}| = |c| (p / (mu e))^p``. ``None`` when no order
    up to 120 suffices.
    """
    kap = abs(mu - lam)
    m = min(mu, lam)
    scale = p * (math.log(p) - _log(mu) - 1.0) if p else 0.0
    log_kap, log_m, log_tol = _log(kap), _log(m), _log(tol)
    for K in range(121):
        n = p + K + 1
        bound = (K + 1) * log_kap - math.lgamma(K + 2) + n * (math.log(n) - log_m - 1.0)
        if bound - scale <= log_tol:
            return K
    return None


def _log(x: Any) -> float:
    """Natural logarithm of a number ``>= 0`` of any type, as a float (``-inf`` for 0):
    ``math.log`` in the float range, the number type's own (mpmath's) beyond it."""
    v = float(x)
    if 1e-300 < v < 1e300:
        return math.log(v)
    if x == 0:
        return -math.inf
    import mpmath  # only numbers outside the float range (the precise engine) get here

    return float(mpmath.log(x))


def _log_abs(v: Any) -> np.ndarray:
    """``log |c|`` of each component of a coefficient (a number or a vector of numbers)."""
    comps = np.ravel(np.asarray(v, dtype=object)) if np.ndim(v) else [v]
    return np.array([_log(abs(c)) for c in comps])


def cluster_centres(rates: Any, near: float | None = None) -> dict:
    """``{rate: centre}`` for rates that are distinct but close: single-linkage clusters of
    the positive ``rates`` (neighbours within ``near`` relative), each with two or more
    distinct rates, centred on the cluster's first rate in the order given. Rates
    outside such a cluster are not keys. ``near`` defaults to :data:`NEAR_RATE_GAP`."""
    near = NEAR_RATE_GAP if near is None else near
    distinct = sorted({r for r in rates if r > 0})
    groups: list[list] = []
    for r in distinct:
        if groups and r - groups[-1][-1] <= near * r:
            groups[-1].append(r)
        else:
            groups.append([r])
    out: dict = {}
    for grp in groups:
        if len(grp) > 1:
            centre = next(r for r in rates if r in grp)
            out.update(dict.fromkeys(grp, centre))
    return out


def ep_lag(lam: float, y0: Any, f: dict, *, centre: Any = None, tol: float = TAYLOR_TOL) -> dict:
    """Solution of ``y' = -lam y + f(s)``, ``y(0) = y0`` (``f`` an EP).

    A term ``c s^p e^{-mu s}`` of ``f`` with ``mu == lam`` gives the confluent term
    ``c s^(p+1) e^{-lam s} / (p + 1)``; one with ``mu != lam`` gives terms of both rates
    with coefficients ``c p! / (mu - lam)^(k+1)``.

    When rates are distinct but close those coefficients are large and cancel: every
    evaluation, and every re-anchoring of a state from them, would lose about
    ``log10(lam / |mu - lam|)`` digits per lag. For a ``lam`` in such a cluster of rates
    (:func:`cluster_centres`) pass the cluster's ``centre`` ``r != lam``: the solution
    is then written in the basis of ``r``, ``y = e^{-r s} sum_k a_k s^k``, with
    ``a_0 = y(0)``, ``a_(k+1) = ((r - lam) a_k + g_k) / (k + 1)`` (``g_k`` the input's
    coefficients on that basis), which is the equation term by term. The series is that
    of ``e^{(r - lam) s}`` times a polynomial; it is cut where a bound on its tail falls
    below ``tol`` times its largest term, for each component of the coefficients (in
    logarithms, so that any number type and rate is fine). Input terms at
    rates far from the cluster keep the distinct formula (their ``e^{-lam s}`` part
    joins ``a_0``); close ones at a rate other than the centre are first rewritten in
    its basis by a Taylor polynomial (:func:`_taylor_order`). With the float default
    ``tol`` the result is exact to rounding; an exact number type (``mpmath``) passes a
    ``tol`` below its own precision.
    """
    out: dict = {}
    if centre is None or centre == lam:
        ep_add(out, (lam, 0), y0)
        for (mu, p), c in f.items():
            if mu == lam:  # confluent term
                ep_add(out, (lam, p + 1), c / (p + 1))
                continue
            kap = mu - lam
            fact = math.factorial(p)
            ep_add(out, (lam, 0), c * fact / kap ** (p + 1))
            for k in range(p + 1):
                ep_add(out, (mu, k), -c * fact / (kap ** (p + 1 - k) * math.factorial(k)))
        return out
    r0 = centre
    width = 2.0 * abs(r0 - lam)  # input rates this close to the centre join its basis
    g: dict[int, Any] = {}  # the input's coefficients on s^k e^{-r0 s}
    a0 = y0
    for (mu, p), c in f.items():
        kap = mu - r0
        if mu == r0:
            ep_add(g, p, c)
            continue
        K = _taylor_order(mu, r0, p, tol) if mu > 0 and abs(kap) <= width else None
        if K is not None:  # close to the centre: Taylor in the small difference
            for k in range(K + 1):
                ep_add(g, p + k, c * ((-kap) ** k / math.factorial(k)))
            continue
        # far from the cluster: the distinct formula, whose e^{-lam s} part joins the
        # homogeneous solution (expanded in the basis of r0 by the recursion)
        kl = mu - lam
        fact = math.factorial(p)
        a0 = a0 + c * fact / kl ** (p + 1)
        for k in range(p + 1):
            ep_add(out, (mu, k), -c * fact / (kl ** (p + 1 - k) * math.factorial(k)))
    delta = r0 - lam
    if not abs(delta) < r0:
        raise ValueError(f"ep_lag: the centre {r0!r} must lie within its own size of lam = {lam!r}")
    top = max(g) if g else -1
    coefs = [a0]
    # the stopping rule in logarithms, per component of the coefficient vectors: each
    # component's tail below tol times that component's largest term (a component may
    # be orders of magnitude below another one, e.g. one scaled by a tiny a_max)
    log_tol = _log(tol)
    log_d = _log(abs(delta))
    log_gap = _log(r0 - abs(delta))
    log_r = _log(r0)
    log_scale = _log_abs(a0)
    k = 0
    while True:
        nxt = (delta * coefs[k] + g[k]) / (k + 1) if k in g else delta * coefs[k] / (k + 1)
        coefs.append(nxt)
        k += 1
        log_mag = _log_abs(nxt)
        log_scale = np.maximum(log_scale, log_mag + k * (math.log(k) - log_r - 1.0))
        if k > top:
            # past the input's degree a_(j+1) = delta a_j / (j + 1); with n! m! <= (n + m)!
            # the tail beyond a_k is at most |a_k| s^k (e^{d s} - 1) <= |a_k| d s^(k+1) e^{d s}
            # (d = |delta| < r), whose sup against e^{-r s} is |a_k| d ((k+1)/((r-d) e))^(k+1)
            log_tail = log_mag + log_d + (k + 1) * (math.log(k + 1) - log_gap - 1.0)
            live = log_scale > -math.inf
            if np.all(log_tail[live] <= log_tol + log_scale[live]):
                break
        if k > top + 400:
            raise ArithmeticError(f"ep_lag: the series at rate {r0!r} did not converge (lam = {lam!r})")
    for q, c in enumerate(coefs):
        ep_add(out, (r0, q), c)
    return out


def ep_scale(f: dict, c: Any) -> dict:
    return {k: v * c for k, v in f.items()}


class Basis:
    """A list of terms ``s^p e^{-lam s}`` with vectorised evaluation, integral and bounds."""

    def __init__(self, keys: list[tuple[float, int]]) -> None:
        self.keys = sorted(set(keys))
        self.index = {k: q for q, k in enumerate(self.keys)}
        self.lam = np.array([k[0] for k in self.keys], dtype=float)
        self.pw = np.array([k[1] for k in self.keys], dtype=float)
        self.nb = len(self.keys)
        pos = self.lam > 0
        self.pos = pos
        self.zero = (~pos).astype(float)
        self.p1 = self.pw + 1.0
        with np.errstate(divide="ignore"):
            self.fact = np.where(
                pos,
                np.array([math.gamma(p + 1) for p in self.pw]) / np.where(pos, self.lam, 1.0) ** self.p1,
                0.0,
            )
        # d/ds s^p e^{-lam s} = p s^{p-1} e^{-lam s} - lam s^p e^{-lam s}
        D = np.zeros((self.nb, self.nb))
        for q, (lam, p) in enumerate(self.keys):
            D[q, q] -= lam
            if p > 0:
                D[self.index[(lam, p - 1)], q] += p
        self.D = D
        self.peak = np.where(pos, self.pw / np.where(pos, self.lam, 1.0), 0.0)
        # terms grouped by rate, for integrals that share one exponential per rate
        self._groups = [
            (float(lam), np.flatnonzero(pos & (self.lam == lam)), self.pw[pos & (self.lam == lam)].astype(int))
            for lam in np.unique(self.lam[pos])
        ]
        self._zero_cols = np.flatnonzero(~pos)

    def values(self, s: Any) -> np.ndarray:
        s = np.asarray(s, dtype=float)[..., None]
        return s**self.pw * np.exp(-self.lam * s)

    def integrals(self, s: Any) -> np.ndarray:
        """``int_0^s r^p e^{-lam r} dr`` for every term (shape (..., nb)).

        ``p! / lam^(p+1) P(p + 1, lam s)`` with the regularised incomplete gamma function
        by the recurrence ``P(p + 1, x) = P(p, x) - x^p e^{-x} / p!`` from
        ``P(1, x) = -expm1(-x)``: one exponential per distinct rate. Its absolute error is a
        few ulp of ``P(1, x)`` (for small ``x`` the relative error of the higher terms
        grows, their absolute error does not), which is what evaluating ``x_i`` needs.
        :func:`scipy.special.gammainc` agrees to about 1e-15 absolute.
        """
        s = np.asarray(s, dtype=float)
        out = np.empty((*s.shape, self.nb))
        for q in self._zero_cols:
            p1 = self.p1[q]
            out[..., q] = s**p1 / p1
        for lam, cols, ps in self._groups:
            x = lam * s
            ex = np.exp(-x)
            P = -np.expm1(-x)
            term = ex  # x^p e^{-x} / p! for p = 0
            pmax = int(ps.max())
            by_p = {0: P}
            for p in range(1, pmax + 1):
                term = term * x / p
                P = P - term
                by_p[p] = P
            for q, p in zip(cols, ps, strict=True):
                out[..., q] = self.fact[q] * np.maximum(by_p[int(p)], 0.0)
        return out

    def integrals_reference(self, s: Any) -> np.ndarray:
        """The same integrals through :func:`scipy.special.gammainc` (a check of :meth:`integrals`)."""
        s = np.asarray(s, dtype=float)[..., None]
        from scipy.special import gammainc  # imported here: scipy.special is slow to import

        return self.fact * gammainc(self.p1, self.lam * s) + self.zero * s**self.p1 / self.p1

    def max_abs(self, s1: float, s2: float) -> np.ndarray:
        """``max_{s in [s1, s2]} s^p e^{-lam s}`` per term (each term is unimodal)."""
        sp = np.where(self.pos, np.clip(self.peak, s1, s2), s2)
        return sp**self.pw * np.exp(-self.lam * sp)


def int_power(s: float, p: float) -> float:
    """``s ** p`` for an integral ``p >= 0`` in the scalar closed forms (node evaluation, the
    crossing search's bounds): ``1``, ``s`` and the correctly rounded ``s * s`` for
    ``p = 0, 1, 2``, the C library's ``pow`` above.

    ``pow(s, 2.0)`` is not always ``s * s``: glibc's ``pow`` is accurate to about half an
    ulp, not correctly rounded, and about 1 argument in 1,200 gets the other neighbour.
    The compiled kernels must multiply (their compiler rewrites ``pow(s, 2.0)`` into
    ``s * s``), so the Python loop multiplies too and both take the same steps.
    """
    if p == 0:
        return 1.0
    if p == 1:
        return s
    if p == 2:
        return s * s
    return s**p


def reg_gamma(p: int, x: float, ex: float) -> float:
    """Regularised lower incomplete gamma ``P(p + 1, x)`` for integer ``p >= 0`` (``ex = e^{-x}``).

    ``P(1, x) = -expm1(-x)``; for ``x > 1`` the finite sum ``1 - e^{-x} sum_{k<=p} x^k/k!``
    (absolute error a few ulp); for ``x <= 1`` the power series (no cancellation).
    """
    if p == 0:
        return -math.expm1(-x)
    if x > 1.0:
        t = 1.0
        acc = 1.0
        for k in range(1, p + 1):
            t *= x / k
            acc += t
        return 1.0 - ex * acc
    a = p + 1
    term = 1.0
    acc = 1.0
    k = 1
    while term > 1e-17 * acc:
        term *= x / (a + k)
        acc += term
        k += 1
    return x**a * ex / math.factorial(a) * acc


def ep_eval_groups(groups: list[tuple[float, np.ndarray]], s: float) -> float:
    return float(sum(np.polynomial.polynomial.polyval(s, p) * math.exp(-k * s) for k, p in groups))


def _trim(p: np.ndarray) -> np.ndarray:
    """``p`` without its trailing zero coefficients (``np.trim_zeros(p, "b")``, faster)."""
    p = np.asarray(p, dtype=float)
    nz = np.flatnonzero(p)
    return p[: nz[-1] + 1] if nz.size else p[:0]


def ep_roots(groups: list[tuple[float, np.ndarray]], lo: float, hi: float) -> list[float]:
    """All sign changes (and exact zeros) of ``sum_k P_k(s) e^{-kappa_k s}`` on ``[lo, hi]``.

    Root isolation by Rolle's theorem: with ``kappa_0`` the smallest rate and ``d`` the
    degree of ``P_0``, ``g = e^{kappa_0 s} f`` and ``g^{(d+1)}`` has one group less; the
    roots of ``g^{(q+1)}`` split ``[lo, hi]`` into intervals where ``g^{(q)}`` is
    monotone (at most one root each, found by ``brentq``).
    """
    from scipy.optimize import brentq  # imported here: scipy.optimize is slow to import

    groups = [(k, _trim(p)) for k, p in sorted(groups, key=lambda g: g[0])]
    groups = [(k, p) for k, p in groups if p.size]
    if not groups:
        return []
    if len(groups) == 1:
        p = groups[0][1]
        if p.size == 1:
            return []
        r = np.polynomial.polynomial.polyroots(p)
        r = r.real[np.abs(r.imag) <= 1e-12 * (1 + np.abs(r.real))]
        return sorted(float(v) for v in r if lo <= v <= hi)
    k0 = groups[0][0]
    levels = [[(k - k0, p) for k, p in groups]]
    d = groups[0][1].size - 1
    P = np.polynomial.polynomial
    for _ in range(d + 1):
        nxt = []
        for k, p in levels[-1]:
            dp = P.polyder(p) if p.size > 1 else np.zeros(1)
            if k != 0:
                dp = P.polysub(dp, k * p)
            nxt.append((k, _trim(dp)))
        levels.append([(k, p) for k, p in nxt if p.size])
    roots = ep_roots([(k, p) for k, p in levels[-1]], lo, hi)
    for q in range(d, -1, -1):
        lv = levels[q]
        pts = [lo, *[r for r in roots if lo < r < hi], hi]
        new: list[float] = []
        for a, b in itertools.pairwise(pts):
            fa, fb = ep_eval_groups(lv, a), ep_eval_groups(lv, b)
            if fa == 0.0:
                new.append(a)
            elif fa * fb < 0:
                new.append(brentq(lambda s, lv=lv: ep_eval_groups(lv, s), a, b, xtol=1e-15, rtol=1e-15))
        if ep_eval_groups(lv, hi) == 0.0:
            new.append(hi)
        roots = sorted(set(new))
    return roots



def product_keys(ka: list, kc: list) -> tuple[list, np.ndarray]:
    """Keys of the products and the 0/1 map ``(len(ka)*len(kc), n_products)``."""
    prods = sorted({(la + lc, pa + pc) for la, pa in ka for lc, pc in kc})
    idx = {k: q for q, k in enumerate(prods)}
    M = np.zeros((len(ka) * len(kc), len(prods)))
    for qa, (la, pa) in enumerate(ka):
        for qc, (lc, pc) in enumerate(kc):
            M[qa * len(kc) + qc, idx[(la + lc, pa + pc)]] = 1.0
    return prods, M


