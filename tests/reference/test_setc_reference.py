"""Self-tests of the independent SETC oracle in ``setc_closed_form`` (no ``hybrid_oc`` use)."""

from __future__ import annotations

import math
from fractions import Fraction
from itertools import pairwise

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from tests.reference.setc_closed_form import (
    filtered_square_wave,
    filtered_square_wave_integral,
    first_ill_conditioned_event,
    setc_events,
    setc_simulate,
    setc_state,
)

EX1_EDGES = [(0, 1), (1, 2), (2, 3)]
EX1_X0 = [0.5, -0.3, 0.8, -0.9]
EX1 = dict(n=4, edges=EX1_EDGES, leaders=[0], x0=EX1_X0, delta=0.05, horizon=40.0)


@pytest.fixture(scope="module")
def ex1_a1():
    return setc_simulate(a=1.0, **EX1)


# ---------------------------------------------------------------------------
# command
# ---------------------------------------------------------------------------
def _square(t, period):
    return 1.0 if (t % period) < period / 2 else -1.0


@pytest.mark.parametrize(
    "t0,t1",
    [
        (0.0, 5.0),
        (3.0, 12.0),
        (9.9, 10.1),
        (10.0, 10.5),
        (9.0, 31.0),
        (0.0, 40.0),
        (19.7, 20.2),
        (10.3, 10.300001),
        (29.5, 30.75),
        (12.0, 3.0),
    ],
)
def test_integral_matches_quad(t0, t1):
    P = 20.0
    lo, hi = min(t0, t1), max(t0, t1)
    pts = [p for p in np.arange(0.0, 60.0, P / 2) if lo < p < hi]
    pts += [p + dd for p in pts for dd in (0.25, 0.5, 1.0, 2.0) if lo < p + dd < hi]
    # integrate piece by piece between the breakpoints (switching times and a few after);
    # quad integrates c - s (small, smooth on each piece), the square wave s exactly
    knots = [lo, *sorted(pts), hi]
    ref = 0.0
    errsum = 0.0
    for ka, kb in pairwise(knots):
        lev = _square(0.5 * (ka + kb), P)
        val, err = quad(
            lambda s, lev=lev: float(filtered_square_wave(s)[0]) - lev,
            ka,
            kb,
            epsabs=1e-15,
            epsrel=1e-13,
            limit=500,
        )
        errsum += err
        ref += val + lev * (kb - ka)
    assert errsum < 1e-13
    if t1 < t0:
        ref = -ref
    assert abs(filtered_square_wave_integral(t0, t1) - ref) <= 1e-12


def test_integral_other_parameters():
    knots = [0.2, 1.5, 3.0, 4.5, 6.0, 7.5, 7.9]
    ref = 0.0
    for ka, kb in pairwise(knots):
        lev = _square(0.5 * (ka + kb), 3.0)
        val, err = quad(
            lambda s, lev=lev: float(filtered_square_wave(s, period=3.0, tau=0.4)[0]) - lev,
            ka,
            kb,
            epsabs=1e-15,
            epsrel=1e-13,
            limit=500,
        )
        assert err < 1e-13
        ref += val + lev * (kb - ka)
    assert abs(filtered_square_wave_integral(0.2, 7.9, period=3.0, tau=0.4) - ref) <= 1e-12


@pytest.mark.parametrize("period,tau", [(20.0, 0.25), (3.0, 0.4)])
def test_command_matches_filter_ode(period, tau):
    h = period / 2

    def rhs(t, y):
        s = 1.0 if math.floor(t / h + 1e-12) % 2 == 0 else -1.0
        return [(s - y[0]) / tau, (y[0] - y[1]) / tau, (y[1] - y[2]) / tau]

    times = np.array(
        [0.1, 0.5 * h, h + 0.01, h + 0.3, h + 1.0, 2 * h - 0.01, 2 * h + 0.2, 3 * h + 0.7, 4 * h - 0.5]
    )
    y = np.array([1.0, 1.0, 1.0])
    t = 0.0
    got = {}
    bounds = sorted(set(list(np.arange(h, times.max() + h, h)) + list(times)))
    for tb in bounds:
        if tb <= t:
            continue
        sol = solve_ivp(rhs, (t, tb), y, method="DOP853", rtol=1e-12, atol=1e-14)
        y = sol.y[:, -1]
        t = tb
        got[tb] = (y[2], (y[1] - y[2]) / tau)
    c, cd = filtered_square_wave(times, period=period, tau=tau)
    for i, ti in enumerate(times):
        assert abs(c[i] - got[ti][0]) <= 1e-9
        assert abs(cd[i] - got[ti][1]) <= 1e-9
    # sanity: the command really switches and stays within [-1, 1]
    cc, _ = filtered_square_wave(np.linspace(0, 2 * period, 2001), period=period, tau=tau)
    assert cc.max() <= 1.0 + 1e-15 and cc.min() >= -1.0 - 1e-15
    assert cc.min() < (-0.99 if period == 20.0 else -0.5)


def test_command_c_dot_is_derivative():
    t = np.array([0.3, 10.01, 10.2, 10.9, 20.05, 33.3])
    hstep = 1e-6
    cp, _ = filtered_square_wave(t + hstep)
    cm, _ = filtered_square_wave(t - hstep)
    _, cd = filtered_square_wave(t)
    assert np.allclose((cp - cm) / (2 * hstep), cd, atol=1e-7)


# ---------------------------------------------------------------------------
# constant command: hand formulas and an exact rational simulation
# ---------------------------------------------------------------------------
def test_two_nodes_constant_command_hand_formula():
    # leader 0 (degree 1), follower 1, c0 = 0, x(0) = (0, 1), a = 1.
    # b0 = -(xs0-xs1) - xs0, b1 = -(xs1-xs0).  Start: b = (1, -1): both reach delta at t = d.
    # Then xs = (d, 1-d): b0 = 1-3d, b1 = -(1-2d); node 1 first, after d/(1-2d).
    # Then xs1 = 1-2d: b0 = 1-4d; node 0 needs (d - e0)/(1-4d) = d^2/((1-2d)(1-4d)),
    # node 1 needs d/(1-3d) (larger for d = 0.05).
    d = 0.05
    ev = setc_events(2, [(0, 1)], [0], [0.0, 1.0], 1.0, d, 1.0, command="constant", c0=0.0)
    t1 = d
    t2 = t1 + d / (1 - 2 * d)
    t3 = t2 + d * d / ((1 - 2 * d) * (1 - 4 * d))
    assert [e[1] for e in ev[:4]] == [0, 1, 1, 0]
    assert ev[0][0] == ev[1][0]
    assert abs(ev[0][0] - t1) < 1e-15
    assert abs(ev[2][0] - t2) < 1e-14
    assert abs(ev[3][0] - t3) < 1e-14


def _exact_constant_events(n, edges, leaders, x0, a, delta, c0, horizon):
    """Exact rational SETC under a constant command (all nodes affine): independent check."""
    nb = [[] for _ in range(n)]
    for i, j in edges:
        nb[i].append(j)
        nb[j].append(i)
    k = [1 if i in leaders else 0 for i in range(n)]
    x = [Fraction(v) for v in x0]
    xs = list(x)
    a, delta, c0, horizon = Fraction(a), Fraction(delta), Fraction(c0), Fraction(horizon)
    t = Fraction(0)
    out = []
    while True:
        u = [-a * sum(xs[i] - xs[j] for j in nb[i]) - k[i] * a * len(nb[i]) * (xs[i] - c0) for i in range(n)]
        T = []
        for i in range(n):
            e = x[i] - xs[i]
            if u[i] > 0:
                T.append(t + (delta - e) / u[i])
            elif u[i] < 0:
                T.append(t + (delta + e) / (-u[i]))
            else:
                T.append(None)
        cand = [v for v in T if v is not None]
        if not cand or min(cand) >= horizon:
            return out
        tm = min(cand)
        x = [x[i] + u[i] * (tm - t) for i in range(n)]
        for i in range(n):
            if T[i] == tm:
                out.append((tm, i))
                xs[i] = x[i]
        t = tm


def test_constant_command_against_exact_rationals():
    n, edges, leaders = 3, [(0, 1), (1, 2), (0, 2)], [1]
    x0, a, delta, c0 = [0.123, -0.41, 0.77], 1.3, 0.05, 0.3
    exact = _exact_constant_events(n, edges, leaders, x0, a, delta, c0, 10.0)
    got = setc_events(n, edges, leaders, x0, a, delta, 10.0, command="constant", c0=c0)
    assert len(exact) > 40
    assert [e[1] for e in got] == [e[1] for e in exact]
    assert max(abs(g[0] - float(e[0])) for g, e in zip(got, exact, strict=True)) < 1e-13


# ---------------------------------------------------------------------------
# Example 1
# ---------------------------------------------------------------------------
def test_example1_guard_never_exceeded(ex1_a1):
    res = ex1_a1
    d = EX1["delta"]
    # dense grid replay of the piecewise closed form
    grid = np.linspace(0.0, 40.0, 40001)[:-1]
    worst = 0.0
    for t in grid:
        x, xs = setc_state(res, t)
        worst = max(worst, float(np.max(np.abs(x - xs))))
    assert worst <= d + 1e-12
    # just before every event instant (segment ends), every node is within the band
    for kseg in range(1, len(res.seg_t)):
        t0, t1 = res.seg_t[kseg - 1], res.seg_t[kseg]
        x = (
            res.seg_x[kseg - 1]
            + (t1 - t0) * np.array(res.seg_b[kseg - 1])
            + np.array(res.g) * res.integral(t0, t1)
        )
        assert np.all(np.abs(x - np.array(res.seg_xs[kseg - 1])) <= d + 1e-12)
    # each event resets its node's guard to zero and the broadcaster was at the band edge
    for t, i in res.events:
        x, xs = setc_state(res, t)
        assert x[i] == xs[i]


def test_example1_event_structure(ex1_a1):
    ev = ex1_a1.events
    times = [t for t, _ in ev]
    assert all(t1 >= t0 for t0, t1 in pairwise(times))
    assert all(0.0 < t < 40.0 for t in times)
    for i in range(4):
        ti = [t for t, j in ev if j == i]
        assert len(ti) > 10
        assert all(t1 > t0 for t0, t1 in pairwise(ti))
    # ties listed in ascending node order
    for (t0, i0), (t1, i1) in pairwise(ev):
        if t0 == t1:
            assert i1 > i0
    assert ex1_a1.grazing == []
    assert first_ill_conditioned_event(ex1_a1) == len(ev)
    print(
        f"\nExample 1 (a=1): {len(ev)} events; first 10: " + ", ".join(f"({t:.15g}, {i})" for t, i in ev[:10])
    )
    assert len(ev) == 373


def test_example1_float64_matches_multiprecision():
    """float64 oracle vs the same algorithm at 30 digits (a = 1: well conditioned)."""
    r64 = setc_simulate(a=1.0, **EX1)
    rmp = setc_simulate(a=1.0, dps=30, **EX1)
    assert [e[1] for e in r64.events] == [e[1] for e in rmp.events]
    assert len(r64.events) == 373
    dt = max(abs(p[0] - float(q[0])) for p, q in zip(r64.events, rmp.events_exact, strict=True))
    assert dt < 1e-12


def test_example1_a5_float64_matches_multiprecision_early():
    """a = 5 is ill conditioned later on; before t = 10 s both arithmetics agree."""
    kw = dict(EX1, horizon=10.0)
    r64 = setc_simulate(a=5.0, **kw)
    rmp = setc_simulate(a=5.0, dps=30, **kw)
    assert [e[1] for e in r64.events] == [e[1] for e in rmp.events]
    assert len(r64.events) > 100
    dt = max(abs(p[0] - float(q[0])) for p, q in zip(r64.events, rmp.events_exact, strict=True))
    assert dt < 1e-12


@pytest.mark.parametrize("excess", [1e-10, 1e-13, -1e-10])
def test_leader_search_does_not_skip_a_brief_excursion(excess):
    """Leader guard e(t) = e0 + g int_{9.5}^t c (b = 0): it rises until c changes sign
    after the switch at t = 10 and falls afterwards.  With max e = delta + excess the band is
    left for only ~sqrt(excess) seconds; the search must return the first crossing (or none)."""
    from scipy.optimize import brentq

    from tests.reference.setc_closed_form import _leader_crossing, _table

    tab = _table(20.0, 0.25)
    t0, delta = 9.5, 0.05
    tz = brentq(lambda t: float(filtered_square_wave(t)[0]), 10.0, 11.5, xtol=1e-15)
    g = 0.08 / filtered_square_wave_integral(t0, tz)  # total rise 0.08 < 2 delta
    e0 = delta - 0.08 + excess
    root, _ = _leader_crossing(tab, t0, e0, 0.0, g, delta, 14.0)
    e = lambda t: e0 + g * filtered_square_wave_integral(t0, t)  # noqa: E731
    if excess < 0:
        # no touch of +delta; the first crossing is the later one of -delta (e' -> -g)
        assert root > tz + 1.0
        assert abs(e(root) + delta) < 1e-15
        assert _leader_crossing(tab, t0, e0, 0.0, g, delta, tz + 1.0)[0] == math.inf
        return
    assert t0 < root <= tz
    assert abs(e(root) - delta) < 1e-15
    grid = np.linspace(t0, root, 4001)[:-1]
    assert max(e(t) for t in grid) < delta
    # local quadratic: tz - root ~ sqrt(2 excess / (g |c'(tz)|))
    w = math.sqrt(2 * excess / (g * abs(float(filtered_square_wave(tz)[1]))))
    assert abs((tz - root) - w) < 0.05 * w


def _brute_force(
    n,
    edges,
    leaders,
    a,
    delta,
    t_start,
    x,
    xs,
    n_events,
    period=20.0,
    tau=0.25,
    y=(1.0, 1.0, 1.0),
    max_step=0.01,
    jump_tol=1e-11,
):
    """solve_ivp on (x, filter states), one terminal guard per node, restart at each event."""
    nb = [[] for _ in range(n)]
    for i, j in edges:
        nb[i].append(j)
        nb[j].append(i)
    k = np.array([1.0 if i in leaders else 0.0 for i in range(n)])
    deg = np.array([len(v) for v in nb], dtype=float)
    xs = np.array(xs, dtype=float)
    z = np.concatenate([np.array(x, dtype=float), np.array(y, dtype=float)])
    h = period / 2
    t = float(t_start)
    events = []
    while len(events) < n_events:
        m = math.floor(t / h + 1e-13)
        seg_end = (m + 1) * h
        S = 1.0 if m % 2 == 0 else -1.0
        lap = np.array([sum(xs[i] - xs[j] for j in nb[i]) for i in range(n)])

        def rhs(_t, zz, S=S, lap=lap):
            y1, y2, y3 = zz[n:]
            u = -a * lap - k * a * deg * (xs - y3)
            return np.concatenate([u, [(S - y1) / tau, (y1 - y2) / tau, (y2 - y3) / tau]])

        guards = []
        for i in range(n):

            def gi(_t, zz, i=i):
                return (zz[i] - xs[i]) ** 2 - delta**2

            gi.terminal = True
            gi.direction = 1
            guards.append(gi)
        sol = solve_ivp(
            rhs, (t, seg_end), z, method="DOP853", rtol=1e-12, atol=1e-14, max_step=max_step, events=guards
        )
        if sol.status == 1:
            te = min(float(v[0]) for v in sol.t_events if len(v))
            jdx = next(i for i in range(n) if len(sol.t_events[i]) and sol.t_events[i][0] == te)
            z = sol.y_events[jdx][0].copy()
            for i in range(n):
                if abs(z[i] - xs[i]) >= delta - jump_tol:
                    events.append((te, i))
                    xs[i] = z[i]
            t = te
        else:
            z = sol.y[:, -1].copy()
            t = seg_end
    return events[:n_events]


def test_example1_first_events_against_brute_force(ex1_a1):
    bf = _brute_force(4, EX1_EDGES, [0], 1.0, 0.05, 0.0, EX1_X0, EX1_X0, 30)
    ref = ex1_a1.events[:30]
    assert [e[1] for e in bf] == [e[1] for e in ref]
    assert max(abs(p[0] - q[0]) for p, q in zip(bf, ref, strict=True)) < 1e-8


def test_example1_events_across_switch_against_brute_force(ex1_a1):
    """Restart the brute force from the oracle state just before t = 10 (c == 1 exactly up
    to there, so the filter is at rest) and follow the curved leader across the switch."""
    res = ex1_a1
    kseg = max(k for k, t in enumerate(res.seg_t) if t < 10.0)
    t0 = res.seg_t[kseg]
    n_after = 25
    bf = _brute_force(4, EX1_EDGES, [0], 1.0, 0.05, t0, res.seg_x[kseg], res.seg_xs[kseg], n_after)
    first = [t for t, _ in res.events].index(next(t for t, _ in res.events if t > t0))
    ref = res.events[first : first + n_after]
    assert ref[-1][0] > 10.5
    assert [e[1] for e in bf] == [e[1] for e in ref]
    assert max(abs(p[0] - q[0]) for p, q in zip(bf, ref, strict=True)) < 1e-8


def test_example1_a5_counts_and_conditioning():
    res = setc_simulate(a=5.0, **EX1)
    ev = res.events
    print(
        f"\nExample 1 (a=5): {len(ev)} events (float64, tie_tol 1e-12); first 10: "
        + ", ".join(f"({t:.15g}, {i})" for t, i in ev[:10])
    )
    # the float64 run meets a split structural tie (or near-zero slope) around t ~ 17.6 s
    k = first_ill_conditioned_event(res)
    assert 200 < k < len(ev)
    assert sum(1 for p, q in pairwise(ev) if p[0] == q[0]) > 10


def test_validation_errors():
    with pytest.raises(ValueError, match="connected"):
        setc_events(3, [(0, 1)], [0], [0, 0, 0], 1.0, 0.1, 1.0)
    with pytest.raises(ValueError, match="leader"):
        setc_events(2, [(0, 1)], [], [0, 0], 1.0, 0.1, 1.0)
    with pytest.raises(ValueError, match="self-loop"):
        setc_events(2, [(0, 1), (1, 1)], [0], [0, 0], 1.0, 0.1, 1.0)
    with pytest.raises(ValueError, match="x0"):
        setc_events(2, [(0, 1)], [0], [0, float("nan")], 1.0, 0.1, 1.0)
