"""What the metrics of an exact arc cost against its simulation (every Table 1-2 configuration).

For each configuration, in one process after a warm-up run (kernels loaded): the CPU time
of ``simulate(name, engine="exact")`` and of ``arc.metrics()`` (median of ``--reps``), and,
for comparison, the pass that every other arc takes (``metrics(closed_forms=False)``:
``control_signal`` of the weights evaluated at the metric times, in chunks), which exact
arcs took before their closed forms of ``u`` were reduced in compiled code. Also checks that both give the same
metrics (relative 1e-12), and times the continuous engine's simulation and metrics of the
same configurations in the same process (``--cont-reps``).

    python -m benchmarks.metrics_vs_simulation [--reps 5] [--cont-reps 1] [--out benchmarks/results_metrics.md]
"""

from __future__ import annotations

import argparse
import os
import time
from datetime import UTC, datetime
from pathlib import Path
from statistics import median

import numpy as np

HERE = Path(__file__).resolve().parent


def _cpu(fn, reps: int) -> tuple[float, object]:
    out, times = None, []
    for _ in range(reps):
        c0 = time.process_time()
        out = fn()
        times.append(time.process_time() - c0)
    return median(times), out


def measure(reps: int, cont_reps: int = 1, configs: list[str] | None = None) -> list[dict]:
    import hybrid_oc

    rows = []
    hybrid_oc.simulate("ex1-setc-a1", engine="exact").metrics()  # load the kernels
    for name in configs or [*hybrid_oc.TABLE1, *hybrid_oc.TABLE2]:
        sim, arc = _cpu(lambda name=name: hybrid_oc.simulate(name, engine="exact"), reps)
        met, m = _cpu(arc.metrics, reps)
        gen, g = _cpu(lambda arc=arc: arc.metrics(closed_forms=False), reps)
        same = all(np.isclose(getattr(m, k), getattr(g, k), rtol=1e-12, atol=0) for k in ("rmse", "effort", "peak_u", "peak_u_dense"))
        csim, carc = _cpu(lambda name=name: hybrid_oc.simulate(name, engine="continuous"), cont_reps)
        cmet, _ = _cpu(carc.metrics, cont_reps)
        rows.append({"name": name, "events": m.events, "simulate": sim, "metrics": met, "generic": gen, "same": bool(same),
                     "c_events": len(carc.events), "c_simulate": csim, "c_metrics": cmet})  # fmt: skip
        print(f"  {name}: simulate {sim:.4f} s, metrics {met:.4f} s ({met / sim:.2f}x), generic pass {gen:.4f} s; "
              f"continuous {csim:.3f} + {cmet:.3f} s", flush=True)  # fmt: skip
    return rows


def measure_ws(n: int, horizon: float) -> dict:
    """The exact engine on the Watts-Strogatz benchmark graph of ``benchmarks.run`` (k = 4,
    p = 0.1, seed 0, PETC [0.3, 18], delta 0.05): simulation and metrics, CPU seconds."""
    import networkx as nx

    from hybrid_oc.automaton import HybridAutomaton
    from hybrid_oc.command import FilteredSquareWave
    from hybrid_oc.coupling import OrchestratedCoupling
    from hybrid_oc.engines.exact import ExactOptions, simulate_exact
    from hybrid_oc.network import Network

    g = nx.connected_watts_strogatz_graph(n, 4, 0.1, seed=0)
    aut = HybridAutomaton(Network(n, list(g.edges()), leaders=(0,)), FilteredSquareWave(),
                          OrchestratedCoupling(a_min=0.3, a_max=18.0, eps=0.08), 0.05)  # fmt: skip
    x0 = np.random.default_rng(0).uniform(-1.0, 1.0, n)
    opts = ExactOptions(max_events=10**9)
    sim, arc = _cpu(lambda: simulate_exact(aut, x0, horizon, options=opts), 1)
    met, m = _cpu(arc.metrics, 1)
    from hybrid_oc.conditioning import assess

    cond, c = _cpu(lambda: assess(arc), 1)
    lean, _ = _cpu(lambda: assess(arc, near_misses=False), 1)
    print(f"  WS n={n} T={horizon}: {m.events} events, simulate {sim:.2f} s, metrics {met:.2f} s, "
          f"conditioning {cond:.2f} s ({lean:.2f} s without the state scans)", flush=True)  # fmt: skip
    return {"n": n, "horizon": horizon, "events": m.events, "simulate": sim, "metrics": met, "conditioning": cond,
            "conditioning_lean": lean, "verdict": c.verdict(), "notes": list(c.notes)}  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    from benchmarks.run import cpu_model

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--cont-reps", type=int, default=1, help="repetitions of the continuous engine's runs")
    ap.add_argument("--configs", default="", help="comma-separated configurations (default: Tables 1-2)")
    ap.add_argument("--ws-n", type=int, default=10000, help="a large network: Watts-Strogatz nodes (0: none)")
    ap.add_argument("--ws-T", type=float, default=2.0, help="its horizon (s)")
    ap.add_argument("--out", type=Path, default=HERE / "results_metrics.md")
    args = ap.parse_args(argv)
    started = datetime.now(UTC)
    load0 = os.getloadavg()[0]
    rows = measure(args.reps, args.cont_reps, [c for c in args.configs.split(",") if c] or None)
    ws = measure_ws(args.ws_n, args.ws_T) if args.ws_n > 0 else None
    lines = [
        "# hybrid-oc benchmarks: metrics of an exact arc vs its simulation",
        "",
        f"started {started:%Y-%m-%d %H:%M} UTC, load average {load0:.2f} at start / {os.getloadavg()[0]:.2f} at end; "
        f"{cpu_model()}; command `python -m benchmarks.metrics_vs_simulation --reps {args.reps} "
        f"--cont-reps {args.cont_reps} --ws-n {args.ws_n} --ws-T {args.ws_T:g}`",
        "",
        "CPU seconds in one process, median of the repetitions, kernels loaded. `metrics`: `arc.metrics()` "
        "(RMSE, E, peak |u| on the 1 ms grid, peak |u| on the 4x finer grid and at both sides of every jump), "
        "from the node records' closed forms of u reduced in compiled code; `generic`: the pass of every other "
        "arc (`metrics(closed_forms=False)`: control_signal of the weights evaluated at the same times), for "
        "comparison; `same`: both give RMSE, E and both peaks within 1e-12.",
        "",
        "| configuration | events | simulate | metrics | metrics / simulate | generic | generic / simulate | same |",
        "|---|---|---|---|---|---|---|---|",
        *[
            f"| {r['name']} | {r['events']} | {r['simulate']:.4f} | {r['metrics']:.4f} | {r['metrics'] / r['simulate']:.2f} "
            f"| {r['generic']:.4f} | {r['generic'] / r['simulate']:.2f} | {r['same']} |"
            for r in rows
        ],
        "",
        "The same configurations with the continuous engine in the same process (simulation and metrics, "
        f"median of {args.cont_reps}), against the exact engine's simulation + metrics:",
        "",
        "| configuration | continuous events | continuous simulate | continuous metrics | exact simulate + metrics "
        "| continuous / exact |",
        "|---|---|---|---|---|---|",
        *[
            f"| {r['name']} | {r['c_events']} | {r['c_simulate']:.3f} | {r['c_metrics']:.3f} "
            f"| {r['simulate'] + r['metrics']:.4f} | {(r['c_simulate'] + r['c_metrics']) / (r['simulate'] + r['metrics']):.1f} |"
            for r in rows
        ],
        "",
    ]
    if ws is not None:
        lines += [
            f"A large network, the exact engine on the Watts-Strogatz graph of `benchmarks.run` (n = {ws['n']}, "
            f"k = 4, p = 0.1, PETC [0.3, 18], T = {ws['horizon']:g} s, {ws['events']} events, one run): simulation "
            f"{ws['simulate']:.2f} s, metrics {ws['metrics']:.2f} s ({ws['metrics'] / ws['simulate']:.2f}x).",
            "",
            f"Its conditioning (`hybrid_oc.conditioning.assess`, as `hybrid-oc run` does): {ws['conditioning']:.2f} s "
            f"({ws['conditioning'] / ws['simulate']:.2f}x the simulation), of which {ws['conditioning'] - ws['conditioning_lean']:.2f} s "
            f"are the state scans (near misses at the broadcasters' neighbours, grazes without an event). "
            f"Verdict: {ws['verdict']}" + (f"; notes: {'; '.join(ws['notes'])}" if ws["notes"] else "") + ".",
            "",
        ]
    args.out.write_text("\n".join(lines))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
