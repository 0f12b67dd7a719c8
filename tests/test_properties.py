"""Properties over random connected graphs, leaders, x0 and parameters (hypothesis)."""

import numpy as np
import pytest
from hypothesis import given, settings

import hybrid_oc as hoc
from hybrid_oc.closed_loop import closed_loop_dense
from hybrid_oc.testing import check_invariants, couplings, petc_laws, scenarios


@settings(max_examples=15)
@given(scenarios(2, 6, horizon=1.5, laws=couplings()))
def test_invariants_continuous(sc):
    arc = hoc.simulate(sc)
    assert arc.success, arc.message
    check_invariants(arc, n_points=3000, tol=1e-8)
    assert np.all(np.isfinite(arc.x(np.linspace(0, sc.horizon, 50))))
    assert arc.counts().sum() == len(arc.events) < 10**5  # finite event counts


@settings(max_examples=8)
@given(scenarios(2, 5, horizon=1.0, laws=petc_laws(), engine="sampled"))
def test_invariants_sampled(sc):
    arc = hoc.simulate(sc)
    assert arc.success, arc.message
    check_invariants(arc, n_points=2000)


@settings(max_examples=10)
@given(scenarios(3, 7, horizon=0.5, laws=petc_laws()))
def test_closed_loop_matrix_is_a_nonsingular_m_matrix(sc):
    """``F(t)`` is a Z-matrix (off-diagonal <= 0) with Re lambda > 0 on connected
    graphs with a leader, i.e. a nonsingular M-matrix (docs/numerics.md)."""
    arc = hoc.simulate(sc)
    for t in np.linspace(0, sc.horizon, 7):
        F = closed_loop_dense(arc.network, arc.weights(t))
        off = F - np.diag(np.diag(F))
        assert np.all(off <= 0) and np.any(off < 0)
        assert np.all(np.diag(F) > 0)
        assert np.min(np.linalg.eigvals(F).real) > 0


@pytest.mark.parametrize("name", ["ex1-setc-a1", "ex1-petc-0.2-3"])
def test_sampled_engine_converges_to_continuous(name):
    """Event times of the 1 kHz-style engine converge at first order in Ts.

    Measured: max |dt| over the first 20 events is about 7 Ts for Ts from 1e-3 down to
    6.25e-5 on both configurations (and the event sequences coincide).
    """
    cont = hoc.simulate(name, horizon=1.0)
    errs = []
    for Ts in (5e-4, 2.5e-4, 1.25e-4):
        s = hoc.simulate(name, horizon=1.0, engine="sampled", Ts=Ts)
        assert np.array_equal(s.events.node[:20], cont.events.node[:20])
        err = float(np.max(np.abs(s.events.time[:20] - cont.events.time[:20])))
        assert err <= 10 * Ts
        errs.append(err)
    assert errs[2] < errs[0] / 2.5


def test_sampled_metrics_converge_on_setc():
    cont = hoc.simulate("ex1-setc-a1", horizon=12.0).metrics(1e-4)
    errs = []
    for Ts in (2e-3, 2.5e-4):
        m = hoc.simulate("ex1-setc-a1", horizon=12.0, engine="sampled", Ts=Ts).metrics(Ts)
        assert m.events == cont.events
        errs.append(abs(m.rmse_exact - cont.rmse_exact))
    assert errs[1] < errs[0] / 2.5 and errs[1] < 5e-4


def test_sampled_engine_reports_euler_instability():
    arc = hoc.simulate("ex1-petc-0.2-3", horizon=2.0, engine="sampled", Ts=5e-3)
    assert arc.termination is hoc.TerminationCause.STATE_NOT_FINITE
    assert "Ts" in arc.message
