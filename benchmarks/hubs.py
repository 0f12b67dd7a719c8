"""Benchmark: the exact engine on networks with hubs (Remark 4 ``max`` leaves).

A leaf's weight is the largest weight of its neighbour's row (Remark 4), so every event
at a hub decides the row's maximiser and searches when another weight overtakes it
(:func:`hybrid_oc.closedform.edges.first_overtake`, exact root isolation). Scale-free
trees (``networkx.barabasi_albert_graph(n, 1, seed=0)``) and a star are the hard case.
PETC ``[0.3, 6]``, ``eps = 0.08``, ``delta = 0.05``, leader 0 (the star: leader 1),
square-wave command of period 4 s, ``x0 ~ U[-1, 1]`` (``default_rng(11)``).

    python -m benchmarks.hubs            # writes benchmarks/results_hubs.md
    python -m benchmarks.hubs --quick    # n <= 2000

CPU seconds of the timed run (after a 1 ms run that loads the compiled kernels), in one
process; the machine is shared, so its load is reported with every row.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from datetime import UTC, datetime
from pathlib import Path

import networkx as nx
import numpy as np

from hybrid_oc.automaton import HybridAutomaton
from hybrid_oc.command import FilteredSquareWave
from hybrid_oc.coupling import OrchestratedCoupling
from hybrid_oc.engines.exact import simulate_exact
from hybrid_oc.network import Network

HERE = Path(__file__).resolve().parent


def _case(kind: str, n: int) -> tuple[HybridAutomaton, np.ndarray, int]:
    if kind == "star":
        net = Network(n, [(0, j) for j in range(1, n)], leaders=(1,))
        degree = n - 1
    else:
        g = nx.barabasi_albert_graph(n, 1, seed=0)
        net = Network(n, list(g.edges()), leaders=(0,))
        degree = max(d for _, d in g.degree())
    law = OrchestratedCoupling(a_min=0.3, a_max=6.0, eps=0.08)
    aut = HybridAutomaton(net, FilteredSquareWave(period=4.0), law, 0.05)
    return aut, np.random.default_rng(11).uniform(-1.0, 1.0, n), degree


def run(quick: bool) -> list[dict]:
    cases = [("star", 401, 1.5), ("ba-tree", 2000, 5.0), ("ba-tree", 20000, 2.0), ("ba-tree", 100000, 0.5)]
    if quick:
        cases = cases[:2]
    rows = []
    for kind, n, horizon in cases:
        aut, x0, degree = _case(kind, n)
        simulate_exact(aut, x0, 1e-3)
        c0 = time.process_time()
        arc = simulate_exact(aut, x0, horizon)
        cpu = time.process_time() - c0
        ev = len(arc.events)
        row = {
            "network": kind,
            "n": n,
            "max_degree": degree,
            "horizon": horizon,
            "events": ev,
            "cpu_s": round(cpu, 3),
            "us_per_event": round(1e6 * cpu / max(ev, 1), 1),
            "kink_searches": arc.stats["kink_searches"],
            "termination": arc.termination.name,
            "load": round(os.getloadavg()[0], 2),
        }
        print(row, flush=True)
        rows.append(row)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the two small cases only")
    args = ap.parse_args()
    start = datetime.now(UTC)
    rows = run(args.quick)
    head = list(rows[0])
    lines = [
        "# hybrid-oc benchmarks: exact engine on networks with hubs",
        "",
        f"started {start:%Y-%m-%d %H:%M} UTC, finished {datetime.now(UTC):%H:%M} UTC; {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores (shared); python {platform.python_version()}; command `python -m benchmarks.hubs"
        + (" --quick" if args.quick else "")
        + "`",
        "",
        (__doc__ or "").split("\n\n")[1].replace("\n", " ").replace("``", "`").replace(":func:", ""),
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
        *("| " + " | ".join(str(r[k]) for k in head) + " |" for r in rows),
        "",
    ]
    (HERE / "results_hubs.md").write_text("\n".join(lines))


if __name__ == "__main__":
    main()
