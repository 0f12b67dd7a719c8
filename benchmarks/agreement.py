"""Exact vs continuous engine (``rtol = 1e-12, atol = 1e-14``): event agreement per configuration.

    python -m benchmarks.agreement [--horizon 12]

For every named scenario: per-node event counts equal?, max over nodes and k of
``|t_k^exact - t_k^cont|`` (events with ``|slope| > 1e-3``), smallest ``|slope|``; from the
paper's ``x0`` and, for PETC, from ``x0`` moved off the ``delta``-lattice (``+off``).
"""

from __future__ import annotations

import argparse

import numpy as np

import hybrid_oc
from hybrid_oc.scenarios import SCENARIOS, get_scenario

OFFSETS = np.array([0.0123, -0.0271, 0.0317, -0.0059, 0.0213, -0.0143])


def compare(name: str, horizon: float, shifted: bool) -> dict:
    sc = get_scenario(name)
    x0 = sc.x0 + OFFSETS[: sc.x0.size] if shifted else sc.x0
    ex = hybrid_oc.simulate(name, engine="exact", horizon=horizon, x0=x0)
    co = hybrid_oc.simulate(name, engine="continuous", horizon=horizon, x0=x0, rtol=1e-12, atol=1e-14)
    ce, cc = ex.counts(), co.counts()
    worst = 0.0
    for i in range(sc.network.n):
        a, b = ex.events.for_node(i), co.events.for_node(i)
        k = min(a.size, b.size)
        ok = np.abs(ex.events.slope[ex.events.node == i][:k]) > 1e-3
        if k:
            worst = max(worst, float(np.abs(a[:k] - b[:k])[ok].max(initial=0.0)))
    return {
        "config": name + ("+off" if shifted else ""),
        "events": int(ce.sum()),
        "counts_equal": bool(np.array_equal(ce, cc)),
        "max_dt": worst,
        "min_slope": float(np.abs(ex.events.slope).min()),
        "sq_err_rel": float(abs(ex.integrals["sq_err"].sum() / co.integrals["sq_err"].sum() - 1)),
        "effort_rel": float(abs(ex.integrals["effort"] / co.integrals["effort"] - 1)),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--horizon", type=float, default=12.0)
    args = ap.parse_args()
    print(f"horizon {args.horizon} s\n")
    print(
        "| config | events | counts equal | max abs dt (s) | min abs slope | int (xs-c)^2 rel. diff | int u^2 rel. diff |"
    )
    print("|---|---|---|---|---|---|---|")
    for name in SCENARIOS:
        for shifted in (False, True) if "setc" not in name else (False,):
            r = compare(name, args.horizon, shifted)
            print(
                f"| {r['config']} | {r['events']} | {r['counts_equal']} | {r['max_dt']:.2e} | "
                f"{r['min_slope']:.2e} | {r['sq_err_rel']:.1e} | {r['effort_rel']:.1e} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
