"""Certified spectrum of ``F(G(t)) = L(t) + K D(t)`` (Theorem 1, condition ii).

For each sampled matrix this module reports

* ``min Re lambda(F)`` (the paper's ``sigma_s`` is its infimum over time) and
  ``||F||_2`` (the paper's ``L`` is its supremum);
* Gershgorin bounds on the real parts (rows and columns; for ``F`` the row bound is
  ``min_i k_i d_i = 0`` whenever there is a follower, so Gershgorin alone proves only
  ``Re lambda >= 0``);
* Collatz-Wielandt bounds ``min_i (F v)_i / v_i <= min Re lambda <= max_i (F v)_i / v_i``
  for the (numerically computed) positive Perron vector ``v``: valid for any Z-matrix
  and any ``v > 0``, so the lower bound is a certificate at that sample whatever the
  accuracy of ``v``;
* an M-matrix certificate: ``F`` is a Z-matrix (``F_ij <= 0`` off the diagonal),
  irreducible (strongly connected off-diagonal pattern), weakly diagonally dominant
  by rows with at least one strictly dominant row. Then ``F`` is a nonsingular
  M-matrix (Taussky), every Gershgorin disc lies in ``Re z >= 0`` touching the axis
  only at 0, and 0 is not an eigenvalue: ``Re lambda > 0``.

Dense LAPACK (``numpy.linalg.eig``, vectorised over time) is used up to
``dense_max`` nodes, ``scipy.sparse.linalg`` beyond (shift-invert ``eigs`` at
``sigma = 0``: the eigenvalue of least modulus, which for a nonsingular M-matrix is
the real eigenvalue ``tau(F) = min Re lambda``; ``svds`` for ``||F||_2``). The
result says which solver ran.

Sampled times: :func:`sample_times` builds a grid that includes every jump time, its
left limit, a fine uniform grid right after every jump (step ``tau / fine_per_tau``,
``tau = 1 / max(zeta1, zeta2, psi)`` = 2 ms for the paper's filters) and a geometric
then uniform grid up to the next jump. Between samples nothing is certified by this
module; the box certificate of :mod:`analysis.certificate` covers every time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import connected_components

from analysis._results import ConditionCheck, Evidence, ResultMixin, format_rows
from analysis.matrices import check_weights, closed_loop_dense, closed_loop_sparse
from hybrid_oc.errors import ConfigError
from hybrid_oc.network import Network

__all__ = [
    "MMatrixCertificate",
    "SpectrumTrace",
    "collatz_wielandt",
    "gershgorin_bounds",
    "mmatrix_certificate",
    "path_leader_end_eigenvalues",
    "sample_times",
    "spectrum_along",
]

DENSE_MAX = 200


# --------------------------------------------------------------------------- reference
def path_leader_end_eigenvalues(n: int, a: float = 1.0) -> np.ndarray:
    """Eigenvalues of ``F = L + K D`` for the path ``0-1-...-(n-1)``, uniform weight
    ``a``, leader node 0.

    ``F = a T`` with ``T`` tridiagonal (diagonal ``2, ..., 2, 1``, off-diagonals ``-1``):
    the leader's diagonal is ``(1 + k_0) d_0 = 2a`` because its degree is ``d_0 = a``.
    ``T`` is the Dirichlet-Neumann path matrix with eigenvalues
    ``2 - 2 cos((2k - 1) pi / (2n + 1))``, ``k = 1..n``, so the spectrum of ``F`` is
    ``a`` times these.

    The textbook formula is usually quoted for the *pinned* Laplacian ``L + K`` (pinning
    gain 1). For unit weights and a leader of degree 1, ``K D = K``, so both coincide;
    they differ as soon as ``a != 1`` (``L + K`` has leader diagonal ``a + 1``, not
    ``2a``) or the leader has degree > 1 (``F`` has ``2 d_0``).

    Examples
    --------
    >>> np.round(path_leader_end_eigenvalues(2), 6).tolist()
    [0.381966, 2.618034]
    """
    if n < 1:
        raise ConfigError(f"`n` must be >= 1 (got {n}).")
    k = np.arange(1, n + 1)
    return np.sort(a * (2.0 - 2.0 * np.cos((2 * k - 1) * np.pi / (2 * n + 1))))


# --------------------------------------------------------------------------- one matrix
def gershgorin_bounds(F: Any) -> tuple[float, float]:
    """Lower and upper bounds on ``Re lambda(F)`` from row and column Gershgorin discs.

    Returns ``(lo, hi)`` with ``lo = max(min_i (F_ii - R_i), min_j (F_jj - C_j))`` and
    ``hi = min(max_i (F_ii + R_i), max_j (F_jj + C_j))`` (``R``/``C`` the off-diagonal
    absolute row/column sums).
    """
    A = F.toarray() if sps.issparse(F) else np.asarray(F, dtype=float)
    d = np.diag(A)
    absA = np.abs(A)
    R = absA.sum(axis=1) - np.abs(d)
    C = absA.sum(axis=0) - np.abs(d)
    lo = max(float(np.min(d - R)), float(np.min(d - C)))
    hi = min(float(np.max(d + R)), float(np.max(d + C)))
    return lo, hi


def collatz_wielandt(F: Any, v: Any) -> tuple[float, float]:
    """``(min_i (F v)_i / v_i, max_i (F v)_i / v_i)`` for ``v > 0``.

    For a Z-matrix ``F`` these bracket ``tau(F) = min Re lambda(F)``; in particular a
    positive lower bound certifies that ``F`` is a nonsingular M-matrix.

    Raises
    ------
    ConfigError
        If ``v`` is not entrywise positive.
    """
    v = np.asarray(v, dtype=float)
    if v.ndim != 1 or not np.all(v > 0):
        raise ConfigError("`v` must be a 1-d vector with positive entries.")
    r = (F @ v) / v
    return float(np.min(r)), float(np.max(r))


@dataclass(frozen=True)
class MMatrixCertificate(ResultMixin):
    """Structural proof that ``Re lambda(F) > 0`` for one matrix.

    Attributes
    ----------
    holds : bool
        All of ``z_matrix``, ``irreducible``, ``dominant``, ``strict_rows > 0`` and a
        positive diagonal hold: ``F`` is a nonsingular M-matrix, ``Re lambda(F) > 0``.
    z_matrix : bool
        Off-diagonal entries ``<= 0``.
    irreducible : bool
        The off-diagonal pattern is strongly connected.
    dominant : bool
        ``F_ii >= sum_{j != i} |F_ij|`` for every row (to ``tol`` relative).
    strict_rows : int
        Number of strictly dominant rows (leaders with positive degree, for ``F``).
    cw_lower : float
        Collatz-Wielandt lower bound with the Perron vector (``nan`` if not computable).
    detail : str
        Why it fails, in words, when it does.
    """

    holds: bool
    z_matrix: bool
    irreducible: bool
    dominant: bool
    strict_rows: int
    positive_diagonal: bool
    cw_lower: float
    detail: str

    def check(self, name: str = "mmatrix") -> ConditionCheck:
        """As a :class:`ConditionCheck` (value = CW lower bound, bound = 0)."""
        return ConditionCheck(
            name,
            self.holds,
            self.cw_lower,
            0.0,
            self.cw_lower,
            ">=",
            Evidence.CERTIFIED,
            "Theorem 1 (ii)",
            self.detail,
        )


def mmatrix_certificate(F: Any, *, tol: float = 1e-12) -> MMatrixCertificate:
    """Check that ``F`` is an irreducibly diagonally dominant Z-matrix (Theorem 1 ii).

    Parameters
    ----------
    F : array_like or sparse matrix, shape (n, n)
        Any square matrix; need not come from a :class:`Network` (e.g. a graph with no
        leader, which ``Network`` refuses).
    tol : float
        Relative tolerance (times ``max |F_ii|``) for dominance and strictness.

    Examples
    --------
    >>> cert = mmatrix_certificate([[1.0, -1.0], [-1.0, 1.0]])  # Laplacian, no leader
    >>> cert.holds, cert.strict_rows, "singular" in cert.detail
    (False, 0, True)
    """
    A = F.toarray() if sps.issparse(F) else np.array(F, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ConfigError(f"`F` must be square (got shape {A.shape}).")
    n = A.shape[0]
    d = np.diag(A).copy()
    off = A - np.diag(d)
    scale = max(float(np.max(np.abs(d))), 1e-300)
    z_matrix = bool(np.all(off <= 0))
    pattern = sps.csr_matrix(off != 0)
    ncomp = connected_components(pattern, directed=True, connection="strong")[0] if n > 1 else 1
    irreducible = bool(ncomp == 1)
    slack = d - np.abs(off).sum(axis=1)
    dominant = bool(np.all(slack >= -tol * scale))
    strict = int(np.sum(slack > tol * scale))
    posdiag = bool(np.all(d > 0))
    reasons = []
    if not z_matrix:
        i, j = np.argwhere(off > 0)[0]
        reasons.append(f"not a Z-matrix: F[{i},{j}] = {A[i, j]:.3g} > 0")
    if not irreducible:
        reasons.append(f"reducible: off-diagonal pattern has {ncomp} strong components")
    if not dominant:
        i = int(np.argmin(slack))
        reasons.append(f"row {i} not diagonally dominant (slack {slack[i]:.3g})")
    if strict == 0:
        reasons.append(
            "no strictly diagonally dominant row (no leader with positive degree): "
            "F 1 = 0 has a zero row sum everywhere, F is singular"
            if np.allclose(A.sum(axis=1), 0, atol=tol * scale)
            else "no strictly diagonally dominant row"
        )
    if not posdiag:
        reasons.append("non-positive diagonal entry")
    holds = z_matrix and irreducible and dominant and strict > 0 and posdiag
    cw = math.nan
    if z_matrix:
        w, V = np.linalg.eig(A)
        k = int(np.argmin(w.real))
        v = np.real(V[:, k])
        v = v * np.sign(v[np.argmax(np.abs(v))])
        if np.all(v > 0):
            cw = collatz_wielandt(A, v)[0]
    detail = (
        f"nonsingular M-matrix: Z, irreducible, dominant, {strict} strict row(s)"
        if holds
        else "; ".join(reasons)
    )
    return MMatrixCertificate(holds, z_matrix, irreducible, dominant, strict, posdiag, cw, detail)


# --------------------------------------------------------------------------- time grid
def sample_times(
    t_final: float,
    jump_times: Any,
    *,
    tau: float = 2e-3,
    fine_per_tau: int = 4,
    fine_span: float = 10.0,
    growth: float = 1.5,
    dt_max: float = 0.02,
    left_eps: float = 1e-9,
    t_start: float = 0.0,
) -> np.ndarray:
    """Sorted sample times on ``[t_start, t_final]`` resolving the post-jump transients.

    Parameters
    ----------
    t_final : float
        End of the horizon (included).
    jump_times : array_like, shape (J,)
        Jump times (included, with their left limits ``t_j - left_eps``).
    tau : float
        Shortest time constant of the weight filters (``1 / max(zeta1, zeta2, psi)``).
    fine_per_tau, fine_span : int, float
        Uniform step ``tau / fine_per_tau`` on ``[t_j, t_j + fine_span tau]``.
    growth, dt_max : float
        Then steps grow geometrically by ``growth`` up to ``dt_max``, then stay uniform.

    Returns
    -------
    ndarray, shape (N,)

    Examples
    --------
    >>> t = sample_times(1.0, [0.5], tau=0.1, fine_per_tau=2, fine_span=1, dt_max=0.25)
    >>> bool(np.isin(0.5, t)), bool(np.all(np.diff(t) > 0)), float(t[-1])
    (True, True, 1.0)
    """
    t_final = float(t_final)
    if not (math.isfinite(t_final) and t_final > t_start):
        raise ConfigError(f"`t_final` must be finite and > {t_start} (got {t_final!r}).")
    for name, val in (("tau", tau), ("dt_max", dt_max), ("fine_span", fine_span)):
        if not (val > 0 and math.isfinite(val)):
            raise ConfigError(f"`{name}` must be > 0 and finite (got {val!r}).")
    if fine_per_tau < 1:
        raise ConfigError(f"`fine_per_tau` must be >= 1 (got {fine_per_tau!r}).")
    if not growth > 1:
        raise ConfigError(f"`growth` must be > 1 (got {growth!r}).")
    jumps = np.asarray(jump_times, dtype=float).ravel()
    jumps = np.unique(jumps[(jumps >= t_start) & (jumps <= t_final)])
    h = tau / fine_per_tau
    fine = np.arange(0.0, fine_span * tau + 0.5 * h, h)
    geo = [fine[-1]]
    step = h
    while step < dt_max and geo[-1] < t_final - t_start:
        step = min(step * growth, dt_max)
        geo.append(geo[-1] + step)
    offsets = np.concatenate([fine, np.asarray(geo[1:])])
    starts = np.concatenate([[t_start], jumps])
    ends = np.concatenate([jumps, [t_final]])
    pieces = [np.arange(t_start, t_final, dt_max), [t_final]]
    for a, b in zip(starts, ends, strict=True):
        seg = a + offsets
        pieces.append(seg[seg < b])
    if left_eps > 0 and jumps.size:
        prev = np.concatenate([[t_start], jumps[:-1]])
        left = jumps - left_eps
        pieces.append(left[left > prev])
    t = np.unique(np.concatenate(pieces))
    return t[(t >= t_start) & (t <= t_final)]


# --------------------------------------------------------------------------- along time
@dataclass(frozen=True)
class SpectrumTrace(ResultMixin):
    """Spectral data of ``F(G(t))`` at sampled times.

    Attributes
    ----------
    times : ndarray, shape (N,)
    min_re : ndarray, shape (N,)
        ``min Re lambda(F(t))``.
    min_re_imag : ndarray, shape (N,)
        Imaginary part of that eigenvalue (0 for an M-matrix).
    norm2 : ndarray, shape (N,)
        ``||F(t)||_2``.
    gersh_lo, gersh_hi : ndarray, shape (N,)
        Gershgorin bounds on the real parts.
    cw_lo, cw_hi : ndarray, shape (N,)
        Collatz-Wielandt bracket of ``min Re lambda`` (Perron vector).
    mmatrix : ndarray of bool, shape (N,)
        Structural M-matrix certificate at each sample.
    min_weight : ndarray, shape (N,)
        Smallest directed weight (irreducibility needs it ``> 0``).
    solver : str
        ``"dense"`` (LAPACK ``geev`` vectorised) or ``"sparse"`` (ARPACK).
    """

    times: np.ndarray
    min_re: np.ndarray
    min_re_imag: np.ndarray
    norm2: np.ndarray
    gersh_lo: np.ndarray
    gersh_hi: np.ndarray
    cw_lo: np.ndarray
    cw_hi: np.ndarray
    mmatrix: np.ndarray
    min_weight: np.ndarray
    solver: str
    solver_detail: str = ""
    mmatrix_detail: str = field(default="")

    @property
    def sigma_s(self) -> float:
        """``inf_t min Re lambda(F(t))`` over the samples."""
        return float(np.min(self.min_re))

    @property
    def t_sigma_s(self) -> float:
        return float(self.times[int(np.argmin(self.min_re))])

    @property
    def L(self) -> float:
        """``sup_t ||F(t)||_2`` over the samples."""
        return float(np.max(self.norm2))

    @property
    def t_L(self) -> float:
        return float(self.times[int(np.argmax(self.norm2))])

    @property
    def cw_sigma(self) -> float:
        """Smallest Collatz-Wielandt lower bound: certified at every sample."""
        return float(np.min(self.cw_lo))

    @property
    def all_mmatrix(self) -> bool:
        return bool(np.all(self.mmatrix))

    def checks(self) -> list[ConditionCheck]:
        """Verdicts: M-matrix at every sample; ``sigma_s > 0``; CW bound consistent."""
        nbad = int(np.sum(~self.mmatrix))
        out = [
            ConditionCheck(
                "spectrum.mmatrix",
                self.all_mmatrix,
                self.cw_sigma,
                0.0,
                self.cw_sigma,
                ">=",
                Evidence.CERTIFIED,
                "Theorem 1 (ii)",
                f"nonsingular M-matrix at all {self.times.size} samples"
                if nbad == 0
                else f"{nbad} samples fail: {self.mmatrix_detail}",
            ),
            ConditionCheck.ge(
                "spectrum.sigma_s",
                self.sigma_s,
                0.0,
                evidence=Evidence.SAMPLED,
                equation="Theorem 1 (ii)",
                detail=f"min over samples of min Re lambda(F(t)) at t = {self.t_sigma_s:.6g} ({self.solver})",
            ),
        ]
        gap = float(np.max(self.cw_lo - self.min_re))
        out.append(
            ConditionCheck.le(
                "spectrum.cw_consistent",
                gap,
                1e-9 * max(self.L, 1.0),
                evidence=Evidence.MEASURED,
                equation="Collatz-Wielandt",
                detail="max_t (CW lower bound - min Re lambda) must be <= 0 (rounding)",
            )
        )
        return out

    def format_table(self) -> str:
        rows = [
            ["samples", self.times.size, self.solver],
            ["sigma_s = min_t min Re lambda(F)", self.sigma_s, f"t = {self.t_sigma_s:.6g}"],
            ["certified CW lower bound (min over samples)", self.cw_sigma, "Perron vector"],
            ["L = max_t ||F||_2", self.L, f"t = {self.t_L:.6g}"],
            ["Gershgorin lower bound (min)", float(np.min(self.gersh_lo)), "rows/columns"],
            ["Gershgorin upper bound (max)", float(np.max(self.gersh_hi)), ""],
            ["max |Im| at min Re lambda", float(np.max(np.abs(self.min_re_imag))), ""],
            ["M-matrix at every sample", self.all_mmatrix, self.mmatrix_detail],
            ["min directed weight", float(np.min(self.min_weight)), ""],
        ]
        return format_rows(["quantity", "value", "note"], rows)


def _dense_batch(F: np.ndarray) -> dict[str, np.ndarray]:
    """Spectral quantities of a batch of dense matrices, shape (N, n, n)."""
    w, V = np.linalg.eig(F)
    k = np.argmin(w.real, axis=1)
    idx = np.arange(F.shape[0])
    lam = w[idx, k]
    v = np.real(V[idx, :, k])
    sgn = np.sign(v[idx, np.argmax(np.abs(v), axis=1)])
    v = v * sgn[:, None]
    Fv = np.einsum("nij,nj->ni", F, v)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = Fv / v
    pos = np.all(v > 0, axis=1)
    cw_lo = np.where(pos, ratio.min(axis=1), np.nan)
    cw_hi = np.where(pos, ratio.max(axis=1), np.nan)
    norm2 = np.linalg.norm(F, 2, axis=(1, 2))
    d = np.diagonal(F, axis1=1, axis2=2)
    absF = np.abs(F)
    R = absF.sum(axis=2) - np.abs(d)
    C = absF.sum(axis=1) - np.abs(d)
    glo = np.maximum((d - R).min(axis=1), (d - C).min(axis=1))
    ghi = np.minimum((d + R).max(axis=1), (d + C).max(axis=1))
    return {
        "min_re": lam.real,
        "min_re_imag": lam.imag,
        "norm2": norm2,
        "gersh_lo": glo,
        "gersh_hi": ghi,
        "cw_lo": cw_lo,
        "cw_hi": cw_hi,
        "row_slack": d - R,
    }


def _sparse_one(F: sps.csr_matrix) -> dict[str, float]:
    n = F.shape[0]
    lam, vec = spla.eigs(F.tocsc(), k=1, sigma=0.0, which="LM")
    v = np.real(vec[:, 0])
    v = v * np.sign(v[np.argmax(np.abs(v))])
    if np.all(v > 0):
        cw_lo, cw_hi = collatz_wielandt(F, v)
    else:
        cw_lo = cw_hi = math.nan
    s = spla.svds(F, k=1, return_singular_vectors=False, random_state=np.random.default_rng(0))
    d = F.diagonal()
    absF = abs(F)
    R = np.asarray(absF.sum(axis=1)).ravel() - np.abs(d)
    C = np.asarray(absF.sum(axis=0)).ravel() - np.abs(d)
    del n
    return {
        "min_re": float(lam[0].real),
        "min_re_imag": float(lam[0].imag),
        "norm2": float(s[0]),
        "gersh_lo": max(float(np.min(d - R)), float(np.min(d - C))),
        "gersh_hi": min(float(np.max(d + R)), float(np.max(d + C))),
        "cw_lo": cw_lo,
        "cw_hi": cw_hi,
        "row_slack_min": float(np.min(d - R)),
        "strict": int(np.sum(d - R > 1e-12 * np.max(np.abs(d)))),
    }


def spectrum_along(
    network: Network,
    times: Any,
    weights: Any,
    *,
    solver: str = "auto",
    dense_max: int = DENSE_MAX,
    chunk: int = 20000,
) -> SpectrumTrace:
    """Spectrum, norms and certificates of ``F(G(t))`` at the given samples.

    Parameters
    ----------
    network : Network
    times : array_like, shape (N,)
    weights : array_like, shape (N, m)
        Effective directed weights at ``times`` (``arc.weights(times)``).
    solver : {"auto", "dense", "sparse"}
        ``"auto"`` picks dense for ``n <= dense_max``.

    Returns
    -------
    SpectrumTrace
    """
    t = np.asarray(times, dtype=float).ravel()
    W = check_weights(network, weights)
    if W.ndim != 2 or W.shape[0] != t.size:
        raise ConfigError(
            f"`weights` must have shape ({t.size}, {network.m}) to match `times` (got {W.shape})."
        )
    if solver not in ("auto", "dense", "sparse"):
        raise ConfigError(f"`solver` must be 'auto', 'dense' or 'sparse' (got {solver!r}).")
    use_dense = solver == "dense" or (solver == "auto" and network.n <= dense_max)
    n_lead = int(network.is_leader.sum())
    keys = ["min_re", "min_re_imag", "norm2", "gersh_lo", "gersh_hi", "cw_lo", "cw_hi"]
    out: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    slack_min = []
    strict = []
    if use_dense:
        for s in range(0, t.size, chunk):
            F = closed_loop_dense(network, W[s : s + chunk])
            r = _dense_batch(F)
            for k in keys:
                out[k].append(r[k])
            scale = np.max(np.abs(np.diagonal(F, axis1=1, axis2=2)), axis=1)
            slack_min.append(r["row_slack"].min(axis=1) / scale)
            strict.append(np.sum(r["row_slack"] > 1e-12 * scale[:, None], axis=1))
        solver_name = "dense"
        solver_detail = "numpy.linalg.eig (LAPACK geev), numpy.linalg.norm(ord=2) (SVD)"
    else:
        for j in range(t.size):
            r = _sparse_one(closed_loop_sparse(network, W[j]))
            for k in keys:
                out[k].append(np.atleast_1d(r[k]))
            slack_min.append(np.atleast_1d(r["row_slack_min"]))
            strict.append(np.atleast_1d(r["strict"]))
        solver_name = "sparse"
        solver_detail = (
            "scipy.sparse.linalg.eigs(k=1, sigma=0) (least |lambda| = min Re lambda for an "
            "M-matrix), scipy.sparse.linalg.svds(k=1)"
        )
    arr = {k: np.concatenate(v) for k, v in out.items()}
    slack = np.concatenate(slack_min)
    nstrict = np.concatenate(strict)
    minw = W.min(axis=1)
    # Z-matrix iff every weight >= 0; irreducible iff every weight > 0 (the undirected
    # pattern is connected, each edge carries both directions); dominance: row sums
    # k_i d_i >= 0; strict rows: leaders with d_i > 0.
    mm = (minw > 0) & (slack >= -1e-12) & (nstrict > 0)
    if np.all(mm):
        detail = f"Z, irreducible (min weight > 0), dominant, >= 1 strict row ({n_lead} leaders)"
    else:
        j = int(np.argmin(mm))
        why = []
        if minw[j] <= 0:
            why.append(f"min weight {minw[j]:.3g} <= 0")
        if slack[j] < -1e-12:
            why.append("row not dominant")
        if nstrict[j] == 0:
            why.append("no strict row")
        detail = f"first failure at t = {t[j]:.6g}: " + ", ".join(why)
    return SpectrumTrace(
        times=t,
        mmatrix=mm,
        min_weight=minw,
        solver=solver_name,
        solver_detail=solver_detail,
        mmatrix_detail=detail,
        **arr,
    )
