"""Symbolic checks of the paper's algebra with sympy.

* :func:`symbolic_closed_loop` builds ``F(G) = L + K D`` with one positive symbol per
  directed weight ``a_i_j`` (eq. ``error_dynamics``).
* :func:`check_error_dynamics` starts from the control law (eq. ``control_signal``) and
  ``x_i' = u_i`` (eq. ``node_dynamics``), forms ``e_i' = u_i - c'`` with ``e = x - c 1``
  (eq. ``error_definition``), and proves (by ``sympy.expand`` to zero) that it equals
  the node form (eq. ``node_base_error_dynamics``), the rewritten state equation (eq.
  ``state_dynamics_with_control_signal``) and the compact form
  ``e' = -F e + F x~ - 1 c'`` (eq. ``error_dynamics``), with ``x~ = x - x_s``.
* :func:`check_zeno_bound` derives ``tau >= delta / xi`` (eqs. ``zeno_first_bound`` to
  ``upper_bound_three``) and the a-priori bound on ``|u_i|`` used by
  :func:`analysis.zeno.apriori_xi`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from analysis._results import ResultMixin
from hybrid_oc.network import Network

__all__ = [
    "SymbolicCheck",
    "check_error_dynamics",
    "check_zeno_bound",
    "symbolic_closed_loop",
    "symbolic_weights",
]


@dataclass(frozen=True)
class SymbolicCheck(ResultMixin):
    """Outcome of a symbolic identity check.

    Attributes
    ----------
    name : str
    holds : bool
        Every residual expanded to zero.
    residuals : dict of str to str
        ``sympy`` residual per identity (``"0"`` when it holds).
    expressions : dict of str to str
        The derived expressions (for the report).
    """

    name: str
    holds: bool
    residuals: dict = field(default_factory=dict)
    expressions: dict = field(default_factory=dict)


def symbolic_weights(network: Network) -> dict[tuple[int, int], sp.Symbol]:
    """One positive symbol ``a_i_j`` per directed edge ``i -> j``."""
    return {
        (int(i), int(j)): sp.Symbol(f"a_{i}_{j}", positive=True)
        for i, j in zip(network.src, network.dst, strict=True)
    }


def symbolic_closed_loop(network: Network, weights: dict | None = None) -> sp.Matrix:
    """``F = L + K D`` with symbolic weights, shape (n, n).

    Examples
    --------
    >>> from hybrid_oc.network import Network
    >>> symbolic_closed_loop(Network(2, [(0, 1)], leaders=[0]))
    Matrix([
    [2*a_0_1, -a_0_1],
    [ -a_1_0,  a_1_0]])
    """
    a = symbolic_weights(network) if weights is None else weights
    n = network.n
    A = sp.zeros(n, n)
    for (i, j), s in a.items():
        A[i, j] = s
    D = sp.diag(*[sum(A.row(i)) for i in range(n)])
    K = sp.diag(*[int(k) for k in network.k])
    return (D - A) + K * D


def check_error_dynamics(network: Network) -> SymbolicCheck:
    """Derive the error dynamics from the control law and compare with the paper."""
    n = network.n
    a = symbolic_weights(network)
    x = sp.symbols(f"x0:{n}")
    xs = sp.symbols(f"xs0:{n}")
    c, cdot = sp.symbols("c cdot")
    k = [int(v) for v in network.k]
    nbrs = [network.neighbours(i).tolist() for i in range(n)]
    # control_signal
    u = [-sum(a[(i, j)] * ((xs[i] - xs[j]) + k[i] * (xs[i] - c)) for j in nbrs[i]) for i in range(n)]
    e = [x[i] - c for i in range(n)]
    xt = [x[i] - xs[i] for i in range(n)]
    # error_definition + node_dynamics: e_i' = x_i' - c' = u_i - c'
    edot = [u[i] - cdot for i in range(n)]
    # node_base_error_dynamics
    node_base = [
        -sum(a[(i, j)] * (e[i] - e[j] + k[i] * e[i]) for j in nbrs[i])
        + sum(a[(i, j)] * (xt[i] - xt[j] + k[i] * xt[i]) for j in nbrs[i])
        - cdot
        for i in range(n)
    ]
    # state_dynamics_with_control_signal (right-hand side is x_i' = u_i)
    state_rw = [
        -sum(a[(i, j)] * ((x[i] - x[j]) + k[i] * (x[i] - c)) for j in nbrs[i])
        - sum(a[(i, j)] * ((xs[i] - x[i]) - (xs[j] - x[j])) for j in nbrs[i])
        - k[i] * sum(a[(i, j)] * (xs[i] - x[i]) for j in nbrs[i])
        for i in range(n)
    ]
    F = symbolic_closed_loop(network, a)
    ev = sp.Matrix(e)
    xtv = sp.Matrix(xt)
    compact = -F * ev + F * xtv - sp.ones(n, 1) * cdot
    residuals = {}
    for i in range(n):
        residuals[f"node_base[{i}]"] = sp.expand(edot[i] - node_base[i])
        residuals[f"state_dynamics[{i}]"] = sp.expand(u[i] - state_rw[i])
        residuals[f"error_dynamics[{i}]"] = sp.expand(edot[i] - compact[i])
    # F 1 = K D 1 (L 1 = 0): only leader rows have a nonzero row sum.
    row_sums = F * sp.ones(n, 1)
    for i in range(n):
        expected = k[i] * sum(a[(i, j)] for j in nbrs[i])
        residuals[f"row_sum[{i}]"] = sp.expand(row_sums[i] - expected)
    holds = all(r == 0 for r in residuals.values())
    return SymbolicCheck(
        "error_dynamics",
        holds,
        {key: str(val) for key, val in residuals.items()},
        {
            "F": str(F),
            **{f"e{i}'": str(sp.expand(edot[i])) for i in range(min(n, 3))},
        },
    )


def check_zeno_bound() -> SymbolicCheck:
    """Theorem 2's bound ``t_(d+1) - t_d >= delta / xi`` and the a-priori ``|u_i|`` form.

    1. ``|x - x_s|(t) <= int_{t_d}^t xi ds = xi (t - t_d)`` (``zeno_first_bound``,
       ``limit_zero``, ``upper_bound_two``);
    2. at the next event ``delta = lim |x - x_s| <= xi tau`` (``limit_nonzero``,
       ``upper_bound_three``), so ``tau >= delta / xi``: the smallest admissible ``tau``
       solves ``xi tau = delta``;
    3. for one node with neighbours ``j``: ``u_i = -sum_j a_ij ((1 + k_i) e^_i - e^_j)``
       with ``e^ = x_s - c``, the form :func:`analysis.zeno.apriori_xi` bounds.
    """
    t, td, tau, xi, delta = sp.symbols("t t_d tau xi delta", positive=True)
    s = sp.Symbol("s", real=True)
    grow = sp.integrate(xi, (s, td, t))
    res1 = sp.simplify(grow - xi * (t - td))
    tau_min = sp.solve(sp.Eq(xi * tau, delta), tau)
    res2 = sp.simplify(tau_min[0] - delta / xi) if len(tau_min) == 1 else sp.Symbol("fail")
    # Step 3 on a node with two neighbours, leader or follower.
    a1, a2, xs_i, xs1, xs2, c, k = sp.symbols("a1 a2 xs_i xs1 xs2 c k")
    u = -(a1 * ((xs_i - xs1) + k * (xs_i - c)) + a2 * ((xs_i - xs2) + k * (xs_i - c)))
    eh_i, eh1, eh2 = xs_i - c, xs1 - c, xs2 - c
    form = -(a1 * ((1 + k) * eh_i - eh1) + a2 * ((1 + k) * eh_i - eh2))
    res3 = sp.expand(u - form)
    holds = res1 == 0 and res2 == 0 and res3 == 0
    return SymbolicCheck(
        "zeno_bound",
        bool(holds),
        {"upper_bound_two": str(res1), "tau_min": str(res2), "u_form": str(res3)},
        {"integral": str(grow), "tau_min": str(tau_min), "u_i": str(sp.expand(u))},
    )
