"""The paper's algebra, symbolically (sympy): control_signal -> node_base_error_dynamics
-> error_dynamics, the form of F, and the Zeno bound derivation."""

from __future__ import annotations

import numpy as np
import sympy as sp
from hypothesis import given, settings

from analysis.matrices import closed_loop_dense
from analysis.spectrum import path_leader_end_eigenvalues
from analysis.symbolic import (
    check_error_dynamics,
    check_zeno_bound,
    symbolic_closed_loop,
    symbolic_weights,
)
from hybrid_oc.network import Network
from hybrid_oc.testing import networks


@given(networks(2, 5, max_leaders=3))
@settings(max_examples=12)
def test_error_dynamics_identity_random_graphs(net):
    """e' derived from the control law equals the node form and -F e + F x~ - 1 c'."""
    res = check_error_dynamics(net)
    assert res.holds, {k: v for k, v in res.residuals.items() if v != "0"}
    assert set(res.residuals.values()) == {"0"}


@given(networks(2, 6, max_leaders=2))
@settings(max_examples=12)
def test_symbolic_f_matches_numeric(net):
    a = symbolic_weights(net)
    F = symbolic_closed_loop(net, a)
    w = np.random.default_rng(net.m).uniform(0.1, 4.0, net.m)
    subs = {a[(int(i), int(j))]: float(x) for i, j, x in zip(net.src, net.dst, w, strict=True)}
    num = np.array(F.subs(subs).evalf(), dtype=float)
    assert np.allclose(num, closed_loop_dense(net, w), rtol=1e-14)
    # Leader rows: diagonal (1 + k_i) d_i = 2 d_i.
    for i in net.leaders:
        d = sum(a[(i, int(j))] for j in net.neighbours(i))
        assert sp.expand(F[i, i] - 2 * d) == 0


def test_zeno_bound_derivation():
    res = check_zeno_bound()
    assert res.holds, res.residuals
    assert res.expressions["tau_min"] == "[delta/xi]"


def test_path_characteristic_polynomial():
    """det(lambda I - F) for the 3-node path with unit weights, leader 0, has the roots
    2 - 2 cos((2k - 1) pi / 7)."""
    net = Network(3, [(0, 1), (1, 2)], leaders=[0])
    a = symbolic_weights(net)
    F = symbolic_closed_loop(net, a).subs(dict.fromkeys(a.values(), 1))
    lam = sp.Symbol("lam")
    poly = sp.Poly((lam * sp.eye(3) - F).det(), lam)
    assert poly.all_coeffs() == [1, -5, 6, -1]
    roots = np.sort(np.roots([float(c) for c in poly.all_coeffs()]).real)
    assert np.allclose(roots, path_leader_end_eigenvalues(3), atol=1e-12)
