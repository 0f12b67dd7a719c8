"""The compiled grid errors of the metrics (hybrid_oc/metrics_kernels.py) against ``arc.xs``."""

from __future__ import annotations

import numpy as np
import pytest

import hybrid_oc
from hybrid_oc.metrics import _grid_errors, grid


@pytest.mark.parametrize("engine", ["continuous", "sampled", "exact"])
@pytest.mark.parametrize("name", ["ex1-petc-0.3-18", "ex2-setc-a7"])
def test_grid_errors_equal_the_broadcasts_on_the_grid(name, engine):
    arc = hybrid_oc.simulate(name, engine=engine, horizon=6.0)
    tk = grid(float(arc.t_final), 1e-3)
    ref = np.sum((arc.xs(tk) - arc.c(tk)[:, None]) ** 2, axis=0)
    np.testing.assert_allclose(_grid_errors(arc, tk), ref, rtol=1e-12, atol=0)


def test_events_on_grid_points_count_from_their_instant():
    """xs is right-continuous: an event at t_k counts at t_k (the grid of Ts = 1 ms holds
    the sampled engine's event times)."""
    arc = hybrid_oc.simulate("ex1-petc-0.3-18", engine="sampled", horizon=3.0)
    tk = grid(float(arc.t_final), 1e-3)
    assert np.isin(arc.events.time, tk).mean() > 0.9
    ref = np.sum((arc.xs(tk) - arc.c(tk)[:, None]) ** 2, axis=0)
    np.testing.assert_allclose(_grid_errors(arc, tk), ref, rtol=1e-12, atol=0)
