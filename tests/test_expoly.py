"""Exponential-polynomial basis: integrals by recurrence against scipy's incomplete gamma."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybrid_oc.expoly import Basis


def test_integrals_match_gammainc_to_a_few_ulp_of_the_term_scale():
    keys = [(0.0, 0), (0.0, 1), (0.0, 2)] + [(lam, p) for lam in (4.0, 500.0, 504.0, 1000.0) for p in range(5)]
    b = Basis(keys)
    s = np.concatenate([[0.0], np.logspace(-14, 1.6, 5000), np.random.default_rng(0).uniform(0, 40, 5000)])
    fast, ref = b.integrals(s), b.integrals_reference(s)
    pos = b.pos
    # absolute error relative to each term's scale p!/lam^(p+1) (the value at s = inf)
    assert np.max(np.abs(fast - ref)[:, pos] / b.fact[pos]) < 4e-15
    assert np.allclose(fast[:, ~pos], ref[:, ~pos], rtol=1e-15, atol=0)
    assert np.all(fast[0] == 0.0)
    assert np.all(fast >= 0.0)


# --------------------------------------------------------------------------- close rates
def _lag_cascade_mp(rates, s_values, tol):
    """The weight ``a`` of the gamma -> theta -> a cascade (active mode) at 60 digits.

    ``tol = 0`` keeps the distinct-rate formula, which at 60 digits loses ~12 of them for
    the closest rates here: the truth.
    """
    import mpmath as mp

    from hybrid_oc.coupling import filter_closed_form_parts

    with mp.workdps(60):
        eye = np.empty((5, 5), dtype=object)
        for r in range(5):
            for c in range(5):
                eye[r, c] = mp.mpf(int(r == c))
        inp = [mp.mpf(v) for v in (0.8, 2.0, 5.0, 0.3, 0.3)]
        a = filter_closed_form_parts(rates, 18.0, eye, mp.mpf, tol)[1][2]
        return [
            float(
                sum(
                    sum(c[k] * inp[k] for k in range(5)) * mp.mpf(s) ** p * mp.e ** (-lam * mp.mpf(s))
                    for (lam, p), c in a.items()
                )
            )
            for s in s_values
        ]


@pytest.mark.parametrize("rates", [(500.0, 500.001, 499.999), (500.0, 501.0, 499.0), (500.0, 504.9, 495.1)])
def test_close_rates_share_one_basis_and_agree_with_the_distinct_formula(rates):
    from hybrid_oc.coupling import OrchestratedCoupling

    form = OrchestratedCoupling(a_min=0.3, a_max=18.0, zeta1=rates[0], zeta2=rates[1], psi=rates[2]).filter_closed_form()
    used = np.any(form.forms[1, 2] != 0.0, axis=0)  # columns of the weight a (active mode)
    rates_a = set(form.basis.lam[used].tolist())
    assert len(rates_a) == 2 and 0.0 in rates_a and rates_a <= {0.0, *rates}  # one cluster rate
    assert form.basis.pw[used].max() > 2  # the Taylor terms
    # no cancelling terms of size ~ 1 / gap^2: each term's coefficient times its sup over s
    b = form.basis
    peak = np.where(b.pos, np.divide(b.pw, b.lam * math.e, out=np.zeros(b.nb), where=b.pos) ** b.pw, 1.0)
    assert (np.abs(form.forms[1, 2]) * peak).max() < 1e3
    s = np.array([0.0, 1e-5, 1e-3, 2e-3, 5e-3, 1e-2, 3e-2, 0.1, 1.0])
    inp = np.array([0.8, 2.0, 5.0, 0.3, 0.3])
    got = form.basis.values(s) @ (inp @ form.forms[1, 2])
    ref = np.array(_lag_cascade_mp(rates, s, tol=0.0))
    np.testing.assert_allclose(got, ref, rtol=4e-15, atol=0)
    # the mp rewriting with a tolerance below its precision agrees with the exact formula
    np.testing.assert_allclose(_lag_cascade_mp(rates, s, tol=1e-65), ref, rtol=1e-15, atol=0)


def test_taylor_order_meets_its_bound():
    from hybrid_oc.expoly import _taylor_order

    rng = np.random.default_rng(3)
    s = np.concatenate([np.linspace(0, 0.2, 4001), np.linspace(0.2, 3.0, 500)])
    for _ in range(40):
        lam = float(rng.uniform(10.0, 1000.0))
        mu = lam * (1 + float(rng.uniform(-0.01, 0.01)))
        p = int(rng.integers(0, 12))
        K = _taylor_order(mu, lam, p, 1e-12)
        kap = mu - lam
        taylor = sum((-kap * s) ** k / math.factorial(k) for k in range(K + 1))
        err = np.abs(s**p * np.exp(-lam * s) * (np.exp(-kap * s) - taylor))
        scale = (p / (mu * math.e)) ** p if p else 1.0
        assert err.max() <= 1e-12 * scale * (1 + 1e-9)
        if K > 0:  # one order less would not do everywhere (the bound is not loose by orders)
            taylor1 = taylor - (-kap * s) ** K / math.factorial(K)
            err1 = np.abs(s**p * np.exp(-lam * s) * (np.exp(-kap * s) - taylor1))
            assert err1.max() > 1e-16 * scale


@settings(max_examples=40, deadline=None)
@given(
    base=st.floats(1.0, 2000.0),
    gaps=st.tuples(*[st.sampled_from([0.0, 1e-9, -3e-7, 1e-5, -2e-4, 3e-3, -0.0099, 0.0101, 0.05, -0.3])] * 2),
    which=st.permutations([0, 1, 2]),
)
def test_filter_closed_form_any_rates_against_60_digits(base, gaps, which):
    """Equal, close, borderline and distinct rates in any order: the float closed form
    of the weight within 1e-11 relative of the 60-digit distinct formula (a one-shot
    evaluation; close rates within 1e-14)."""
    from hybrid_oc.coupling import OrchestratedCoupling

    r = [base, base * (1 + gaps[0]), base * (1 + gaps[1])]
    rates = tuple(r[k] for k in which)
    form = OrchestratedCoupling(a_min=0.3, a_max=18.0, zeta1=rates[0], zeta2=rates[1], psi=rates[2]).filter_closed_form()
    s = np.array([0.0, 0.01, 0.3, 1.0, 2.0, 5.0, 12.0]) / base
    inp = np.array([0.8, 2.0, 5.0, 0.3, 0.3])
    got = form.basis.values(s) @ (inp @ form.forms[1, 2])
    ref = np.array(_lag_cascade_mp(rates, s, tol=0.0))
    close = all(abs(g) <= 0.01 for g in gaps)  # every pair within the merging gap
    np.testing.assert_allclose(got, ref, rtol=1e-14 if close else 1e-11, atol=0)


def _cascade_expm(rates, a_min, a_max, s, mode, dps):
    """``(gamma, theta, a)`` per unit input at ``s``: the cascade's matrix exponential at
    ``dps`` digits (an independent reference: no exponential polynomials)."""
    import mpmath as mp

    with mp.workdps(dps):
        z1, z2, psi = (mp.mpf(r) for r in rates)
        M = mp.zeros(5, 5)  # state (gamma, theta, a, gamma_target, a_min)
        M[0, 0], M[0, 3] = -psi, psi
        M[1, 1] = -z2
        if mode:
            M[1, 0] = z2 * mp.mpf(a_max)
        else:
            M[1, 4] = z2
        M[2, 2], M[2, 1] = -z1, z1
        E = mp.expm(M * mp.mpf(s))
        return [[E[v, j] for j in range(5)] for v in range(3)]


@pytest.mark.parametrize("base", [1e-3, 1e6])
def test_cluster_series_meets_the_precise_engines_tolerance(base):
    """The mpmath closed form with the precise engine's tol = 10^-(digits + 5) at 100
    digits, far from rate 1: the stopping rule works in logarithms (in floats it stopped
    at 1e-81 for rates near 1e-3)."""
    import mpmath as mp

    from hybrid_oc.coupling import OrchestratedCoupling

    rates = (base * 1.0396, base * 1.0198, base)  # a chain of close rates, zeta1..psi
    law = OrchestratedCoupling(a_min=0.3, a_max=18.0, zeta1=rates[0], zeta2=rates[1], psi=rates[2])
    with mp.workdps(110):
        eye = np.empty((5, 5), dtype=object)
        for r in range(5):
            for c in range(5):
                eye[r, c] = mp.mpf(int(r == c))
        parts = law.filter_closed_form_parts(eye=eye, num=mp.mpf, tol=mp.mpf(10) ** -105)
        for s in (mp.mpf(1) / base, mp.mpf(20) / base):
            ref = _cascade_expm(rates, 0.3, 18.0, s, 1, 240)
            for v in range(3):
                got = [mp.mpf(0)] * 5
                for (lam, p), vec in parts[1][v].items():
                    f = s**p * mp.exp(-lam * s)
                    got = [g + f * c for g, c in zip(got, vec, strict=True)]
                for j in range(5):
                    assert abs(got[j] - ref[v][j]) <= mp.mpf(10) ** -100 * max(1, abs(ref[v][j]))


def test_cluster_series_holds_each_input_to_its_own_scale():
    """With a tiny a_max the gamma0 column of the weight is 1e-6 of the others: the
    series is cut per component (taking the largest component stopped at 3e-12)."""
    from hybrid_oc.coupling import OrchestratedCoupling

    rates = (500.001, 499.999, 500.0)
    form = OrchestratedCoupling(a_min=1e-7, a_max=1e-6, zeta1=rates[0], zeta2=rates[1], psi=rates[2]).filter_closed_form()
    s = np.array([1e-4, 2e-3, 1e-2, 5e-2])
    V = form.basis.values(s)
    ref = np.array([[[float(x) for x in row] for row in _cascade_expm(rates, 1e-7, 1e-6, t, 1, 60)] for t in s])
    for v in range(3):
        for j in range(5):
            r = ref[:, v, j]
            if np.any(r):
                got = V @ form.forms[1, v, j]
                assert np.max(np.abs(got - r)) <= 2e-15 * np.max(np.abs(r)), (v, j)
