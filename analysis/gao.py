"""Gao, Liberzon, Liu and Basar's Theorem 2 (IEEE CDC 2015), as the paper applies it.

The paper's proof of Theorem 1 needs, for ``A(t) = -F(G(t))``:

i)   ``||F(t)||_2 <= L`` for all ``t``;
ii)  ``Re lambda(-F(t)) <= -sigma_s < 0`` for all ``t``; then there are ``m, lambda0`` with
     ``||exp(-F(t) s)||_2 <= m exp(-lambda0 s)`` for all ``s >= 0``;
iii) ``int_t^{t+T} ||F'(s)||_2 ds <= mu T + alpha`` for all ``t, T >= 0`` with some
     ``alpha > 0`` and ``0 < mu < mu* = beta1 / (2 beta2^3)``.

Two readings of ``beta1, beta2`` are computed:

* **Lyapunov** (what Gao's proof uses): ``P(t)`` solves ``-F^T P - P F = -I``
  (``scipy.linalg.solve_continuous_lyapunov``), ``beta1 = inf_t lambda_min(P(t))``,
  ``beta2 = sup_t lambda_max(P(t))``;
* **paper** (the text of the proof): ``beta1 = 1 / (2 L)``, ``beta2 = m^2 / (2 lambda0)``,
  which bound the Lyapunov ones (``lambda_min(P) >= 1/(2||F||)`` because
  ``||e^{-Fs} x|| >= e^{-||F|| s} ||x||``; ``lambda_max(P) <= int m^2 e^{-2 lambda0 s} ds``).
  ``m, lambda0`` are not unique: for ``lambda0 = theta sigma_s`` on a grid of ``theta``
  we measure ``m(lambda0) = sup_{t, s} ||exp(-F(t) s)|| exp(lambda0 s)`` and keep the
  pair that maximises ``mu*``.

Condition (iii) on a finite horizon ``[0, H]``: the smallest admissible ``alpha`` for
``mu = mu*`` is ``alpha_H = max_{t1 < t2} [V(t2) - V(t1) - mu* (t2 - t1)]`` with the
cumulative variation ``V(t) = int_0^t ||F'||`` (one pass with a running minimum of
``V - mu* t``). Some ``alpha_H`` always exists on a finite horizon, so that alone
proves nothing; what the theorem needs is an ``alpha`` uniform in ``H -> infinity``. The
verdict therefore compares the measured long-run average ``V(H) / H`` with ``mu*``:
if it is larger, ``alpha_H`` grows like ``(V(H)/H - mu*) H`` for a command that keeps
switching and condition (iii) fails. Condition (iii) is only sufficient: failing it
proves no instability (see :mod:`analysis.certificate` for a certificate that needs no
slow variation).

A-priori versions (:func:`gao_box`) replace the trajectory by the weight box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla

from analysis._results import ConditionCheck, Evidence, ResultMixin, format_rows
from analysis.box import box_points, box_vertices, check_box
from analysis.certificate import MaxNormCertificate, maxnorm_certificate
from analysis.matrices import check_weights, closed_loop_dense
from analysis.spectrum import SpectrumTrace
from hybrid_oc.errors import ConfigError
from hybrid_oc.network import Network

__all__ = [
    "ExponentialEnvelope",
    "GaoBox",
    "GaoReport",
    "exponential_envelope",
    "gao_box",
    "gao_conditions",
    "lyapunov_extremes",
    "mu_star",
    "smallest_alpha",
    "variation_integral",
    "window_maxima",
]

THETAS = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99)


def mu_star(beta1: float, beta2: float) -> float:
    """``beta1 / (2 beta2^3)``, the admissible average variation of condition (iii).

    Examples
    --------
    >>> mu_star(0.5, 1.0)
    0.25
    """
    if not (beta1 > 0 and beta2 > 0):
        return math.nan
    return float(beta1 / (2.0 * beta2**3))


# --------------------------------------------------------------------------- Lyapunov
def lyapunov_extremes(
    F: Any, *, method: str = "auto", chunk: int = 4096
) -> tuple[np.ndarray, np.ndarray, str]:
    """``lambda_min`` and ``lambda_max`` of ``P`` solving ``-F^T P - P F = -I``.

    Parameters
    ----------
    F : array_like, shape (n, n) or (N, n, n)
    method : {"auto", "scipy", "kron"}
        ``"scipy"``: :func:`scipy.linalg.solve_continuous_lyapunov` per matrix
        (Bartels-Stewart); ``"kron"``: the vectorised Kronecker system
        ``(I (x) F^T + F^T (x) I) vec P = vec I`` (batched LU, used for ``n <= 6``
        by ``"auto"``; the tests check it against scipy).

    Returns
    -------
    lam_min, lam_max : ndarray, shape (N,)
        ``nan`` where ``P`` is not positive definite (``F`` not Hurwitz-stable).
    method : str
        The method used.

    Examples
    --------
    >>> lo, hi, _ = lyapunov_extremes(np.diag([1.0, 4.0]))
    >>> float(lo[0]), float(hi[0])
    (0.125, 0.5)
    """
    A = np.asarray(F, dtype=float)
    if A.ndim == 2:
        A = A[None]
    if A.ndim != 3 or A.shape[1] != A.shape[2]:
        raise ConfigError(f"`F` must have shape (n, n) or (N, n, n) (got {np.shape(F)}).")
    if method not in ("auto", "scipy", "kron"):
        raise ConfigError(f"`method` must be 'auto', 'scipy' or 'kron' (got {method!r}).")
    N, n, _ = A.shape
    if method == "auto":
        method = "kron" if n <= 6 else "scipy"
    lmin = np.empty(N)
    lmax = np.empty(N)
    eye = np.eye(n)
    if method == "scipy":
        for k in range(N):
            P = sla.solve_continuous_lyapunov(A[k].T, eye)
            w = np.linalg.eigvalsh(0.5 * (P + P.T))
            lmin[k], lmax[k] = w[0], w[-1]
    else:
        rhs = eye.reshape(n * n)
        for s in range(0, N, chunk):
            Ft = np.transpose(A[s : s + chunk], (0, 2, 1))
            b = Ft.shape[0]
            K = np.zeros((b, n, n, n, n))
            for i in range(n):
                K[:, i, :, i, :] += Ft
                K[:, :, i, :, i] += Ft
            rhs_b = np.broadcast_to(rhs[:, None], (b, n * n, 1))
            P = np.linalg.solve(K.reshape(b, n * n, n * n), rhs_b).reshape(b, n, n)
            w = np.linalg.eigvalsh(0.5 * (P + np.transpose(P, (0, 2, 1))))
            lmin[s : s + b], lmax[s : s + b] = w[:, 0], w[:, -1]
    bad = ~(lmin > 0)
    lmin[bad] = np.nan
    lmax[bad] = np.nan
    return lmin, lmax, method


# --------------------------------------------------------------------------- envelope
@dataclass(frozen=True)
class ExponentialEnvelope(ResultMixin):
    """``||exp(-F s)||_2 <= m exp(-lambda0 s)`` measured over sampled ``F`` and ``s``.

    Attributes
    ----------
    m, lambda0 : float
        The pair maximising ``mu*`` with ``beta1 = 1/(2L)``, ``beta2 = m^2/(2 lambda0)``.
    thetas : ndarray, shape (K,)
        ``lambda0 / sigma_s`` tried.
    ms : ndarray, shape (K,)
        ``m(lambda0)`` for each.
    n_matrices, n_s : int
        Sampled matrices and ``s`` values (sup over samples: an estimate from below).
    """

    m: float
    lambda0: float
    thetas: np.ndarray
    ms: np.ndarray
    n_matrices: int
    n_s: int
    s_max: float


def _expm_small(M: np.ndarray, terms: int = 12) -> np.ndarray:
    """``exp(M)`` for a batch with ``||M|| <= 0.01`` by Horner's Taylor series (error below
    ``0.01^13 / 13!``); scipy's ``expm`` would do, this avoids its per-matrix overhead.
    Larger norms are scaled and squared."""
    nrm = float(np.max(np.abs(M).sum(axis=-1))) if M.size else 0.0
    sq = max(0, math.ceil(math.log2(nrm / 0.01))) if nrm > 0.01 else 0
    X = M / 2.0**sq
    eye = np.broadcast_to(np.eye(M.shape[-1]), M.shape)
    E = eye.copy()
    for k in range(terms, 0, -1):
        E = eye + (X @ E) / k
    for _ in range(sq):
        E = E @ E
    return E


def exponential_envelope(
    F: Any,
    sigma_s: float,
    L: float,
    *,
    thetas: Any = THETAS,
    per_octave: int = 8,
    s_max_factor: float = 60.0,
) -> ExponentialEnvelope:
    """Measure ``m(lambda0) = sup_{F, s} ||exp(-F s)||_2 exp(lambda0 s)``.

    Parameters
    ----------
    F : array_like, shape (N, n, n)
        Sampled closed-loop matrices.
    sigma_s, L : float
        ``inf min Re lambda`` and ``sup ||F||`` (set the ``s`` range).
    thetas : sequence of float in (0, 1)
        ``lambda0 = theta sigma_s``.
    per_octave : int
        ``s`` is sampled geometrically, ``per_octave`` points per doubling, from
        ``1e-3 / L`` to ``s_max_factor / sigma_s`` (plus ``s = 0``): ``expm`` at the
        first octave, then repeated squaring ``exp(-2 F s) = exp(-F s)^2``.
    """
    A = np.asarray(F, dtype=float)
    if A.ndim == 2:
        A = A[None]
    th = np.asarray(thetas, dtype=float)
    if not (sigma_s > 0 and L > 0):
        return ExponentialEnvelope(math.nan, math.nan, th, np.array([]), A.shape[0], 0, math.nan)
    if np.any((th <= 0) | (th >= 1)):
        raise ConfigError("`thetas` must lie in (0, 1).")
    s0 = 1e-3 / L
    s_max = s_max_factor / sigma_s
    octaves = max(1, math.ceil(math.log2(s_max / s0)))
    s_list = [0.0]
    sup_list = [1.0]
    for j in range(per_octave):
        sj = s0 * 2.0 ** (j / per_octave)
        E = _expm_small(-A * sj)
        for k in range(octaves + 1):
            s_list.append(sj * 2.0**k)
            sup_list.append(float(np.max(np.linalg.norm(E, 2, axis=(1, 2)))))
            E = E @ E
    s = np.asarray(s_list)
    sup_norm = np.asarray(sup_list)
    ms = np.array([float(np.max(sup_norm * np.exp(t * sigma_s * s))) for t in th])
    ms = np.maximum(ms, 1.0)
    beta2 = ms**2 / (2 * th * sigma_s)
    k = int(np.argmin(beta2))
    return ExponentialEnvelope(
        float(ms[k]), float(th[k] * sigma_s), th, ms, A.shape[0], s.size, float(s.max())
    )


# --------------------------------------------------------------------------- variation
def variation_integral(times: Any, rate_norm: Any) -> np.ndarray:
    """Cumulative ``V(t_k) = int_0^{t_k} ||F'(s)||_2 ds`` by the trapezoid rule, shape (N,)."""
    t = np.asarray(times, dtype=float)
    r = np.asarray(rate_norm, dtype=float)
    if t.shape != r.shape or t.ndim != 1:
        raise ConfigError(f"`times` and `rate_norm` must be 1-d of equal length (got {t.shape}, {r.shape}).")
    if t.size and np.any(np.diff(t) < 0):
        raise ConfigError("`times` must be sorted.")
    V = np.zeros(t.size)
    if t.size > 1:
        V[1:] = np.cumsum(0.5 * (r[1:] + r[:-1]) * np.diff(t))
    return V


def smallest_alpha(times: Any, V: Any, mu: float) -> tuple[float, float, float]:
    """Smallest ``alpha`` with ``V(t2) - V(t1) <= mu (t2 - t1) + alpha`` for all sampled
    ``t1 < t2``; one pass: ``g = V - mu t``, ``alpha = max_k (g_k - min_{l <= k} g_l)``.

    Returns
    -------
    alpha, t1, t2 : float
        The value and the window attaining it.

    Examples
    --------
    >>> smallest_alpha([0.0, 1.0, 2.0, 3.0], [0.0, 5.0, 5.0, 6.0], 1.0)
    (4.0, 0.0, 1.0)
    """
    t = np.asarray(times, dtype=float)
    g = np.asarray(V, dtype=float) - mu * t
    run_min = np.minimum.accumulate(g)
    arg_min = np.zeros(t.size, dtype=np.int64)
    cur = 0
    for k in range(t.size):  # argmin of the running minimum
        if g[k] < g[cur]:
            cur = k
        arg_min[k] = cur
    gap = g - run_min
    k2 = int(np.argmax(gap))
    return float(gap[k2]), float(t[arg_min[k2]]), float(t[k2])


def window_maxima(times: Any, V: Any, windows: Any) -> np.ndarray:
    """``max_t int_t^{t+T} ||F'||`` for each window length ``T`` (sliding over the grid,
    ``V`` interpolated linearly), shape (len(windows),)."""
    t = np.asarray(times, dtype=float)
    V = np.asarray(V, dtype=float)
    out = []
    for T in np.atleast_1d(windows):
        if T >= t[-1] - t[0]:
            out.append(float(V[-1] - V[0]))
            continue
        starts = t[t + T <= t[-1]]
        ends = np.interp(starts + T, t, V)
        v_starts = np.interp(starts, t, V)
        # Windows ending on grid points as well.
        e2 = t[t - T >= t[0]]
        v2 = V[t - T >= t[0]] - np.interp(e2 - T, t, V)
        out.append(float(max(np.max(ends - v_starts), np.max(v2) if v2.size else 0.0)))
    return np.asarray(out)


# --------------------------------------------------------------------------- report
@dataclass(frozen=True)
class GaoReport(ResultMixin):
    """Conditions i-iii of Gao's Theorem 2 along one arc, both readings.

    Attributes
    ----------
    L, sigma_s : float
        ``sup ||F||_2`` and ``inf min Re lambda`` over the samples.
    beta1_lyap, beta2_lyap, mu_lyap : float
        Lyapunov reading.
    m, lambda0 : float
        Measured exponential envelope (:class:`ExponentialEnvelope`).
    beta1_paper, beta2_paper, mu_paper : float
        Paper reading ``1/(2L)``, ``m^2/(2 lambda0)``.
    horizon : float
    total_variation : float
        ``int_0^H ||F'||``.
    mean_variation : float
        ``total_variation / H``.
    alpha_lyap, alpha_paper : float
        Smallest ``alpha`` for ``mu = mu*`` on the horizon (each reading).
    alpha_half : float
        Same on the first half of the horizon (Lyapunov reading): growth with ``H``.
    windows, window_max : ndarray, shape (K,)
        Sliding-window maxima of the variation integral.
    variation_rel_error : float
        Trapezoid estimate of the quadrature error of ``V(H)`` (full grid vs every other
        point, relative).
    times, V, rate_norm : ndarray, shape (N,)
        The cumulative variation and ``||F'(t)||_2``.
    """

    L: float
    sigma_s: float
    t_sigma_s: float
    beta1_lyap: float
    beta2_lyap: float
    mu_lyap: float
    t_beta1: float
    t_beta2: float
    lyap_method: str
    m: float
    lambda0: float
    beta1_paper: float
    beta2_paper: float
    mu_paper: float
    envelope: ExponentialEnvelope
    horizon: float
    total_variation: float
    mean_variation: float
    max_rate_norm: float
    alpha_lyap: float
    alpha_window: tuple[float, float]
    alpha_paper: float
    alpha_half: float
    windows: np.ndarray
    window_max: np.ndarray
    variation_rel_error: float
    times: np.ndarray
    V: np.ndarray
    rate_norm: np.ndarray

    def checks(self, *, L_bound: float | None = None) -> list[ConditionCheck]:
        """One verdict per condition (iii twice: Lyapunov and paper reading).

        ``L_bound`` (e.g. :attr:`GaoBox.L_cert`) makes (i) a comparison with a certified
        bound; without it (i) only records that the sampled sup is finite.
        """
        eq = "Theorem 1 proof, Gao Thm 2"
        if L_bound is None:
            c_i = ConditionCheck.le(
                "gao.i",
                self.L,
                math.inf if math.isfinite(self.L) else math.nan,
                evidence=Evidence.SAMPLED,
                equation=eq + " (i)",
                detail=f"L = sup_t ||F(t)||_2 = {self.L:.6g} is finite on the horizon",
            )
        else:
            c_i = ConditionCheck.le(
                "gao.i",
                self.L,
                L_bound,
                rtol=1e-9,
                evidence=Evidence.CERTIFIED,
                equation=eq + " (i)",
                detail="sampled sup_t ||F(t)||_2 within the box's certified bound on ||F||_2",
            )
        out = [
            c_i,
            ConditionCheck.ge(
                "gao.ii",
                self.sigma_s,
                0.0,
                evidence=Evidence.SAMPLED,
                equation=eq + " (ii)",
                detail=f"sigma_s = inf_t min Re lambda(F) at t = {self.t_sigma_s:.6g}; "
                f"m = {self.m:.4g}, lambda0 = {self.lambda0:.4g}",
            ),
        ]
        for label, mu, alpha in (
            ("lyap", self.mu_lyap, self.alpha_lyap),
            ("paper", self.mu_paper, self.alpha_paper),
        ):
            ratio = self.mean_variation / mu if mu > 0 else math.inf
            out.append(
                ConditionCheck.le(
                    f"gao.iii.{label}",
                    self.mean_variation,
                    mu,
                    evidence=Evidence.MEASURED,
                    equation=eq + " (iii)",
                    detail=(
                        f"mean ||F'|| = {self.mean_variation:.4g} vs mu* = {mu:.3g} "
                        f"(ratio {ratio:.3g}); alpha_H = {alpha:.4g} at mu*"
                        + (
                            f", alpha on H/2 = {self.alpha_half:.4g}: alpha grows with the "
                            "horizon, no uniform alpha"
                            if label == "lyap" and ratio > 1
                            else ""
                        )
                    ),
                )
            )
        return out

    def format_table(self) -> str:
        rows = [
            ["L = sup ||F||_2", self.L, "sampled on the arc"],
            ["sigma_s = inf min Re lambda", self.sigma_s, f"t = {self.t_sigma_s:.6g}"],
            ["beta1 (Lyapunov) = inf lambda_min(P)", self.beta1_lyap, f"t = {self.t_beta1:.6g}"],
            ["beta2 (Lyapunov) = sup lambda_max(P)", self.beta2_lyap, f"t = {self.t_beta2:.6g}"],
            ["mu* (Lyapunov)", self.mu_lyap, self.lyap_method],
            [
                "m, lambda0 (measured envelope)",
                f"{self.m:.5g}, {self.lambda0:.5g}",
                f"{self.envelope.n_matrices} matrices x {self.envelope.n_s} s",
            ],
            ["beta1 (paper) = 1/(2L)", self.beta1_paper, ""],
            ["beta2 (paper) = m^2/(2 lambda0)", self.beta2_paper, ""],
            ["mu* (paper)", self.mu_paper, ""],
            [
                "int_0^H ||F'||",
                self.total_variation,
                f"H = {self.horizon:g}, quadrature rel. err ~ {self.variation_rel_error:.1e}",
            ],
            ["mean variation V(H)/H", self.mean_variation, ""],
            [
                "alpha_H at mu* (Lyapunov)",
                self.alpha_lyap,
                f"window [{self.alpha_window[0]:.4g}, {self.alpha_window[1]:.4g}]",
            ],
            ["alpha_{H/2} at mu* (Lyapunov)", self.alpha_half, ""],
            ["alpha_H at mu* (paper)", self.alpha_paper, ""],
        ]
        for T, v in zip(self.windows, self.window_max, strict=True):
            rows.append([f"max_t int_t^(t+{T:g}) ||F'||", float(v), f"mu* T = {self.mu_lyap * T:.3g}"])
        return format_rows(["quantity", "value", "note"], rows, max_width=70)


def _norms2(network: Network, R: np.ndarray) -> np.ndarray:
    """``||F(r)||_2`` for each row of ``R`` (dense SVD for small ``n``, ``svds`` else)."""
    if network.n <= 200:
        return np.linalg.norm(closed_loop_dense(network, R), 2, axis=(1, 2))
    import scipy.sparse.linalg as spla

    from analysis.matrices import closed_loop_sparse

    out = np.empty(R.shape[0])
    for k in range(R.shape[0]):
        if not np.any(R[k]):
            out[k] = 0.0
            continue
        out[k] = spla.svds(
            closed_loop_sparse(network, R[k]),
            k=1,
            return_singular_vectors=False,
            random_state=np.random.default_rng(0),
        )[0]
    return out


def _pick_subset(n_total: int, k: int, *scores: np.ndarray) -> np.ndarray:
    """Indices: the ``k // 4`` most extreme by each score, plus evenly spaced ones."""
    if n_total <= k:
        return np.arange(n_total)
    chosen = set(np.linspace(0, n_total - 1, k // 2).astype(int).tolist())
    for sc in scores:
        sc = np.nan_to_num(sc, nan=-np.inf)
        chosen.update(np.argsort(sc)[-max(1, k // 4) :].tolist())
    return np.array(sorted(chosen))


def gao_conditions(
    network: Network,
    times: Any,
    weights: Any,
    rates: Any,
    *,
    spectrum: SpectrumTrace | None = None,
    windows: Any = (0.01, 0.1, 1.0, 10.0),
    envelope_samples: int = 120,
    lyap_method: str = "auto",
    lyap_max: int = 60,
) -> GaoReport:
    """Conditions i-iii along sampled times of one arc.

    Parameters
    ----------
    network : Network
    times : array_like, shape (N,)
        Sorted samples covering ``[0, H]`` (e.g. :func:`analysis.spectrum.sample_times`).
    weights, rates : array_like, shape (N, m)
        Effective weights and their closed-form rates at ``times``.
    spectrum : SpectrumTrace, optional
        Reuse ``min Re lambda`` and ``||F||`` already computed on the same samples.
    windows : sequence of float
        Window lengths ``T`` for the sliding maxima.
    envelope_samples : int
        How many of the ``N`` matrices enter the measured ``m(lambda0)`` (the extremes of
        ``lambda_max(P)``, of ``1 / min Re lambda`` and evenly spaced ones).
    lyap_method : {"auto", "scipy", "kron"}
        See :func:`lyapunov_extremes`.
    lyap_max : int
        Above this ``n`` the dense Lyapunov solves and the envelope are skipped (``nan``,
        said in ``lyap_method``); ``||F'||_2`` then comes from ``scipy.sparse.linalg.svds``.
    """
    t = np.asarray(times, dtype=float).ravel()
    W = check_weights(network, weights)
    R = check_weights(network, rates, name="rates")
    if W.shape != (t.size, network.m) or R.shape != W.shape:
        raise ConfigError(
            f"`weights` and `rates` must have shape ({t.size}, {network.m}) (got {W.shape}, {R.shape})."
        )
    if spectrum is None:
        from analysis.spectrum import spectrum_along

        spectrum = spectrum_along(network, t, W)
    L = spectrum.L
    sigma = spectrum.sigma_s
    n = network.n
    chunk = max(1, int(2e7 // (n * n)))  # bound the memory of the dense batches
    lmin = np.full(t.size, np.nan)
    lmax = np.full(t.size, np.nan)
    rn = np.empty(t.size)
    used = "skipped"
    for s0 in range(0, t.size, chunk):
        sl = slice(s0, s0 + chunk)
        if n <= lyap_max:
            lmin[sl], lmax[sl], used = lyapunov_extremes(
                closed_loop_dense(network, W[sl]), method=lyap_method
            )
        rn[sl] = _norms2(network, R[sl])
    if np.all(np.isfinite(lmin)):
        b1 = float(np.min(lmin))
        b2 = float(np.max(lmax))
        tb1 = float(t[int(np.argmin(lmin))])
        tb2 = float(t[int(np.argmax(lmax))])
    else:
        b1 = b2 = tb1 = tb2 = math.nan
    mu_l = mu_star(b1, b2)
    idx = _pick_subset(t.size, envelope_samples, lmax, -spectrum.min_re)
    if n <= lyap_max:
        env = exponential_envelope(closed_loop_dense(network, W[idx]), sigma, L)
    else:
        env = ExponentialEnvelope(math.nan, math.nan, np.asarray(THETAS), np.array([]), 0, 0, math.nan)
    b1p = 1.0 / (2.0 * L)
    b2p = env.m**2 / (2.0 * env.lambda0) if env.lambda0 > 0 else math.nan
    mu_p = mu_star(b1p, b2p)
    V = variation_integral(t, rn)
    H = float(t[-1] - t[0])
    total = float(V[-1])
    coarse = variation_integral(t[::2], rn[::2])[-1] if t.size > 4 else total
    if t.size > 4 and (t.size - 1) % 2:
        coarse += 0.5 * (rn[-1] + rn[-2]) * (t[-1] - t[-2])
    rel_err = abs(total - coarse) / 3.0 / total if total > 0 else 0.0
    alpha_l, a1, a2 = smallest_alpha(t, V, mu_l) if math.isfinite(mu_l) else (math.nan, 0, 0)
    alpha_p = smallest_alpha(t, V, mu_p)[0] if math.isfinite(mu_p) else math.nan
    half = t <= t[0] + H / 2
    alpha_h = smallest_alpha(t[half], V[half], mu_l)[0] if math.isfinite(mu_l) else math.nan
    win = np.asarray([w for w in np.atleast_1d(windows) if w < H] + [H], dtype=float)
    wmax = window_maxima(t, V, win)
    return GaoReport(
        L=L,
        sigma_s=sigma,
        t_sigma_s=spectrum.t_sigma_s,
        beta1_lyap=b1,
        beta2_lyap=b2,
        mu_lyap=mu_l,
        t_beta1=tb1,
        t_beta2=tb2,
        lyap_method={
            "scipy": "scipy.linalg.solve_continuous_lyapunov",
            "kron": "Kronecker system (batched LU), checked against scipy in the tests",
        }.get(used, f"skipped (n = {n} > lyap_max = {lyap_max})"),
        m=env.m,
        lambda0=env.lambda0,
        beta1_paper=b1p,
        beta2_paper=b2p,
        mu_paper=mu_p,
        envelope=env,
        horizon=H,
        total_variation=total,
        mean_variation=total / H if H > 0 else math.nan,
        max_rate_norm=float(np.max(rn)),
        alpha_lyap=alpha_l,
        alpha_window=(float(a1), float(a2)),
        alpha_paper=alpha_p,
        alpha_half=alpha_h,
        windows=win,
        window_max=wmax,
        variation_rel_error=float(rel_err),
        times=t,
        V=V,
        rate_norm=rn,
    )


# --------------------------------------------------------------------------- box
@dataclass(frozen=True)
class GaoBox(ResultMixin):
    """Trajectory-independent constants over the weight box ``[lo, hi]^m``.

    Certified (for every weight vector in the box, hence every trajectory whose weights
    stay in it): ``L_cert`` (exact vertex maximum of the convex ``||F(a)||_2`` when all
    vertices were enumerated, else ``sqrt(||F||_1 ||F||_inf)`` at ``a = hi``),
    ``sigma_cert`` (the max-norm certificate's rate, a lower bound on
    ``min Re lambda``), ``beta1_cert = 1/(2 L_cert)``,
    ``beta2_cert = n kappa(v)^2 / (2 eps)`` (from ``||e^{-Fs}||_2 <= sqrt(n) kappa(v)
    e^{-eps s}``) and ``mu_cert``.

    Sampled (vertices, random points and a local search; optimistic, not bounds):
    ``sigma_sampled`` (an upper estimate of the infimum), ``beta1_sampled``,
    ``beta2_sampled``, ``mu_sampled`` (Lyapunov reading), ``m_sampled``,
    ``lambda0_sampled`` and ``mu_paper_sampled``.
    """

    lo: float
    hi: float
    symmetric: bool
    n_points: int
    vertices_complete: bool
    L_cert: float
    L_cert_kind: str
    sigma_cert: float
    beta1_cert: float
    beta2_cert: float
    mu_cert: float
    L_sampled: float
    sigma_sampled: float
    beta1_sampled: float
    beta2_sampled: float
    mu_sampled: float
    m_sampled: float
    lambda0_sampled: float
    mu_paper_sampled: float
    worst_sigma_weights: np.ndarray
    worst_beta2_weights: np.ndarray
    certificate: MaxNormCertificate

    def checks(self) -> list[ConditionCheck]:
        reading = "symmetric" if self.symmetric else "directed"
        return [
            ConditionCheck.ge(
                f"box.{reading}.sigma_cert",
                self.sigma_cert,
                0.0,
                evidence=Evidence.CERTIFIED,
                equation="Theorem 1 (ii)",
                detail=f"min Re lambda(F(a)) >= {self.sigma_cert:.4g} for every a in "
                f"[{self.lo:g}, {self.hi:g}]^m (sampled inf {self.sigma_sampled:.4g})",
            ),
            ConditionCheck.le(
                f"box.{reading}.L_cert",
                self.L_sampled,
                self.L_cert,
                rtol=1e-9,
                evidence=Evidence.CERTIFIED,
                equation="Theorem 1 (i)",
                detail=f"sampled max ||F|| against the certified bound ({self.L_cert_kind})",
            ),
        ]

    def format_table(self) -> str:
        rows = [
            [
                "box",
                f"[{self.lo:g}, {self.hi:g}] {'symmetric' if self.symmetric else 'directed'}",
                f"{self.n_points} points, all vertices: {self.vertices_complete}",
            ],
            ["L", self.L_cert, f"certified ({self.L_cert_kind}); sampled {self.L_sampled:.5g}"],
            ["sigma_s", self.sigma_cert, f"certified (LP); sampled {self.sigma_sampled:.5g}"],
            ["beta1", self.beta1_cert, f"certified 1/(2L); sampled {self.beta1_sampled:.5g}"],
            ["beta2", self.beta2_cert, f"certified n kappa^2/(2 eps); sampled {self.beta2_sampled:.5g}"],
            ["mu* (Lyapunov)", self.mu_cert, f"certified; sampled {self.mu_sampled:.4g}"],
            ["m, lambda0 (sampled envelope)", f"{self.m_sampled:.4g}, {self.lambda0_sampled:.4g}", ""],
            ["mu* (paper reading, sampled)", self.mu_paper_sampled, ""],
        ]
        return format_rows(["quantity", "value", "note"], rows, max_width=80)


def _refine(fun, x0: np.ndarray, lo: float, hi: float, und: np.ndarray | None) -> np.ndarray:
    """Local minimisation of ``fun`` over the box from ``x0`` (L-BFGS-B)."""
    from scipy.optimize import minimize

    if und is not None:
        q = int(und.max()) + 1
        y0 = np.array([x0[np.flatnonzero(und == u)[0]] for u in range(q)])

        def f(y):
            return fun(y[und])

        res = minimize(f, y0, method="L-BFGS-B", bounds=[(lo, hi)] * q, options={"maxiter": 200})
        return np.clip(res.x, lo, hi)[und]
    res = minimize(fun, x0, method="L-BFGS-B", bounds=[(lo, hi)] * x0.size, options={"maxiter": 200})
    return np.clip(res.x, lo, hi)


def gao_box(
    network: Network,
    lo: float,
    hi: float,
    *,
    symmetric: bool = False,
    n_random: int = 2000,
    max_bits: int = 14,
    refine: bool = True,
    seed: int = 0,
    certificate: MaxNormCertificate | None = None,
    envelope_samples: int = 60,
    lyap_max: int = 60,
) -> GaoBox:
    """A-priori versions of conditions i-ii and of ``mu*`` over the weight box.

    Parameters
    ----------
    network : Network
    lo, hi : float
        The weight box (``law.weight_box()``).
    symmetric : bool
        Restrict to ``a_ij = a_ji`` (the certified quantities stay those of the directed
        box, which contains the symmetric one).
    n_random : int
        Random interior points on top of the vertices.
    max_bits : int
        Enumerate all vertices when there are at most ``2^max_bits``.
    refine : bool
        Polish the worst sampled ``min Re lambda``, ``lambda_min(P)`` and
        ``lambda_max(P)`` by L-BFGS-B inside the box (``m <= 64``).
    certificate : MaxNormCertificate, optional
        Reuse a certificate for this box.
    lyap_max : int
        Above this ``n`` the sampled Lyapunov constants are skipped (``nan``).
    """
    lo, hi = check_box(lo, hi)
    if lo == hi:  # a point: one vertex, nothing to sample or refine
        verts, complete = np.full((1, network.m), lo), True
        n_random, refine = 0, False
    else:
        # Bound the dense batch to ~2e7 entries (a few hundred points for n ~ 200).
        cap = max(16, int(4e6 // network.n**2))
        verts, complete = box_vertices(
            network, lo, hi, symmetric=symmetric, max_bits=max_bits, n_random=cap // 2, seed=seed
        )
        if verts.shape[0] > cap:
            verts, complete = box_vertices(
                network, lo, hi, symmetric=symmetric, max_bits=0, n_random=cap // 2, seed=seed
            )
        n_random = min(n_random, max(cap - verts.shape[0], 0))
    pts = np.vstack([verts, box_points(network, lo, hi, n_random, symmetric=symmetric, seed=seed + 1)])
    F = closed_loop_dense(network, pts)
    eig = np.linalg.eigvals(F).real.min(axis=1)
    nrm = np.linalg.norm(F, 2, axis=(1, 2))
    if network.n <= lyap_max:
        lmin, lmax, _ = lyapunov_extremes(F)
    else:
        lmin = lmax = np.full(pts.shape[0], np.nan)
        refine = False
    und = None
    if symmetric:
        from analysis.box import _undirected_index

        und = _undirected_index(network)
    worst_sig = pts[int(np.argmin(eig))]
    finite = bool(np.any(np.isfinite(lmax)))
    worst_b2 = pts[int(np.nanargmax(lmax))] if finite else worst_sig
    worst_b1 = pts[int(np.nanargmin(lmin))] if finite else worst_sig
    extra = []
    if refine and network.m <= 64:

        def f_sig(a):
            return float(np.linalg.eigvals(closed_loop_dense(network, a)).real.min())

        def f_lmax(a):
            r = lyapunov_extremes(closed_loop_dense(network, a), method="scipy")[1][0]
            return -float(r) if np.isfinite(r) else 0.0

        def f_lmin(a):
            r = lyapunov_extremes(closed_loop_dense(network, a), method="scipy")[0][0]
            return float(r) if np.isfinite(r) else 1e300

        extra = [
            _refine(f_sig, worst_sig, lo, hi, und),
            _refine(f_lmax, worst_b2, lo, hi, und),
            _refine(f_lmin, worst_b1, lo, hi, und),
        ]
    if extra:
        Fe = closed_loop_dense(network, np.vstack(extra))
        pts = np.vstack([pts, *extra])
        F = np.concatenate([F, Fe])
        eig = np.concatenate([eig, np.linalg.eigvals(Fe).real.min(axis=1)])
        nrm = np.concatenate([nrm, np.linalg.norm(Fe, 2, axis=(1, 2))])
        le, he, _ = lyapunov_extremes(Fe)
        lmin = np.concatenate([lmin, le])
        lmax = np.concatenate([lmax, he])
        worst_sig = pts[int(np.argmin(eig))]
        worst_b2 = pts[int(np.nanargmax(lmax))]
    sigma_s = float(np.min(eig))
    L_s = float(np.max(nrm))
    if finite:
        b1s, b2s = float(np.nanmin(lmin)), float(np.nanmax(lmax))
    else:
        b1s = b2s = math.nan
    if certificate is None:
        certificate = maxnorm_certificate(network, lo, hi)
    # Certified L: exact vertex maximum (convexity) or the 1/inf-norm bound at a = hi.
    if complete and not symmetric:
        L_cert = float(np.max(nrm[: verts.shape[0]]))
        L_kind = "max over all vertices (||F(a)|| is convex in a)"
    else:
        Fh = closed_loop_dense(network, np.full(network.m, hi))
        n1 = float(np.max(np.abs(Fh).sum(axis=0)))
        ninf = float(np.max(np.abs(Fh).sum(axis=1)))
        L_cert = math.sqrt(n1 * ninf)
        L_kind = "sqrt(||F||_1 ||F||_inf) at a = hi (entrywise monotone)"
        if complete:
            L_cert = min(L_cert, float(np.max(nrm[: verts.shape[0]])))
            L_kind = "max over all symmetric vertices"
    eps = certificate.rate
    b1c = 1.0 / (2.0 * L_cert)
    b2c = network.n * certificate.kappa**2 / (2.0 * eps) if eps > 0 else math.inf
    # Sampled envelope on the worst points.
    order = np.unique(
        np.concatenate(
            [
                np.argsort(np.nan_to_num(lmax, nan=-np.inf))[-envelope_samples // 2 :],
                np.argsort(eig)[: envelope_samples // 2],
            ]
        )
    )
    if network.n <= lyap_max:
        env = exponential_envelope(F[order], sigma_s, L_s)
    else:
        env = ExponentialEnvelope(math.nan, math.nan, np.asarray(THETAS), np.array([]), 0, 0, math.nan)
    b2p = env.m**2 / (2.0 * env.lambda0) if env.lambda0 > 0 else math.nan
    return GaoBox(
        lo=lo,
        hi=hi,
        symmetric=symmetric,
        n_points=int(pts.shape[0]),
        vertices_complete=complete,
        L_cert=L_cert,
        L_cert_kind=L_kind,
        sigma_cert=eps,
        beta1_cert=b1c,
        beta2_cert=b2c,
        mu_cert=mu_star(b1c, b2c),
        L_sampled=L_s,
        sigma_sampled=sigma_s,
        beta1_sampled=b1s,
        beta2_sampled=b2s,
        mu_sampled=mu_star(b1s, b2s),
        m_sampled=env.m,
        lambda0_sampled=env.lambda0,
        mu_paper_sampled=mu_star(1.0 / (2.0 * L_s), b2p),
        worst_sigma_weights=worst_sig,
        worst_beta2_weights=worst_b2,
        certificate=certificate,
    )
