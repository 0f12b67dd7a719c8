"""Command line: ``hybrid-oc run | verify | sweep | list``.

``hybrid-oc run NAME_OR_FILE [options] --out DIR`` simulates a scenario and writes
``DIR/result.json`` (schema in README.md), ``DIR/arc.npz`` and ``DIR/figure.png``.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from hybrid_oc.errors import HybridOCError

__all__ = ["main"]


def _add_scenario_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario name (see `hybrid-oc list`) or TOML file")
    p.add_argument("--coupling", choices=["setc", "petc"], help="coupling law")
    p.add_argument("--engine", choices=["continuous", "sampled", "exact"], help="engine")
    p.add_argument("--a", type=float, help="SETC constant weight")
    p.add_argument("--a-min", dest="a_min", type=float, help="PETC a_min")
    p.add_argument("--a-max", dest="a_max", type=float, help="PETC a_max")
    p.add_argument("--eps", type=float, help="PETC inner threshold eps")
    p.add_argument("--gamma-low", dest="gamma_low", type=float, help="PETC gamma_low")
    p.add_argument("--remark4", choices=["max", "mirror"], help="Remark 4 reading")
    p.add_argument("--no-exclusion", dest="exclusion", action="store_const", const=False, help="Remark 2 off")
    p.add_argument("--delta", type=float, help="broadcast threshold delta")
    p.add_argument("--horizon", type=float, help="end time T [s]")
    p.add_argument("--rtol", type=float, help="continuous engine rtol")
    p.add_argument("--atol", type=float, help="continuous engine atol")
    p.add_argument("--method", choices=["DOP853", "RK45", "RK23"], help="continuous engine stepper")
    p.add_argument("--max-step", dest="max_step", type=float, help="continuous engine max step")
    p.add_argument("--Ts", type=float, help="sampled engine sample time (also the metrics grid)")
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress line")


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hybrid-oc", description="Event-triggered networks with orchestrated couplings."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="simulate a scenario; write result.json, arc.npz, figure.png")
    _add_scenario_options(run)
    ver = sub.add_parser("verify", help="simulate (or load arc.npz) and check Theorems 1 and 2")
    _add_scenario_options(ver)
    sw = sub.add_parser("sweep", help="run a sweep spec (TOML) into a tidy CSV")
    sw.add_argument("spec", type=Path)
    sw.add_argument("--out", required=True, type=Path)
    sw.add_argument("--scheduler", help="Dask scheduler address (needs hybrid-oc[dask])")
    sw.add_argument("--workers", type=int, help="local process-pool size (default: all cores)")
    sw.add_argument("--save-arcs", action="store_true")
    sw.add_argument("--quiet", action="store_true")
    sub.add_parser("list", help="list the named scenarios")
    return parser


class _Progress:
    """One-line progress on stderr: simulated time reached and events so far."""

    def __init__(self, horizon: float, enabled: bool) -> None:
        self.horizon = horizon
        self.enabled = enabled
        self.last = 0.0

    def __call__(self, t: float, events: int) -> None:
        now = time.perf_counter()
        if not self.enabled or now - self.last < 0.2:
            return
        self.last = now
        sys.stderr.write(f"\r  t = {t:9.4f} / {self.horizon:g} s   events: {events:8d}")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\r" + " " * 60 + "\r")
            sys.stderr.flush()


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    keys = [
        "coupling", "engine", "a", "a_min", "a_max", "eps", "gamma_low", "remark4", "exclusion",
        "delta", "horizon", "rtol", "atol", "method", "max_step",
    ]  # fmt: skip
    return {k: getattr(args, k) for k in keys if getattr(args, k, None) is not None}


def _versions() -> dict[str, str]:
    import scipy

    import hybrid_oc

    return {
        "hybrid_oc": hybrid_oc.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "python": platform.python_version(),
    }


def _simulate(args: argparse.Namespace):
    from hybrid_oc.scenarios import resolve
    from hybrid_oc.simulate import simulate

    sc = resolve(args.scenario)
    ov = _overrides(args)
    if ov:
        sc = sc.with_overrides(**ov)
    if args.Ts is not None and sc.engine == "sampled":  # the engine may come from the file
        sc = sc.with_overrides(Ts=args.Ts)
    prog = _Progress(sc.horizon, enabled=not args.quiet and sys.stderr.isatty())
    t0 = time.perf_counter()
    try:
        arc = simulate(sc, progress=prog)
    finally:
        prog.close()
    return sc, arc, time.perf_counter() - t0


def result_document(sc: Any, arc: Any, metrics: Any, wall: float) -> dict[str, Any]:
    """The ``result.json`` document (schema in README.md)."""
    ev = arc.events
    return {
        "schema": "hybrid-oc-result/1",
        "scenario": sc.to_dict(),
        "engine": arc.engine,
        "options": arc.options,
        "metrics": metrics.to_dict(),
        "events": [
            {"time": float(t), "node": int(i), "jump": int(j), "slope": float(s)}
            for t, i, j, s in zip(ev.time, ev.node, ev.jump, ev.slope, strict=True)
            if t < sc.horizon
        ],
        "termination": {"cause": arc.termination.value, "message": arc.message},
        "t_final": arc.t_final,
        "stats": arc.stats,
        "wall_time": wall,
        "versions": _versions(),
    }


def _cmd_run(args: argparse.Namespace) -> int:
    sc, arc, wall = _simulate(args)
    Ts = args.Ts if args.Ts is not None else 1e-3
    metrics = arc.metrics(Ts)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    doc = result_document(sc, arc, metrics, wall)
    (out / "result.json").write_text(json.dumps(doc, indent=1, default=_json_default))
    arc.save(out / "arc.npz")
    arc.plot(out / "figure.png")
    print(_metrics_table(sc, arc, metrics, wall))
    print(f"wrote {out / 'result.json'}, {out / 'arc.npz'}, {out / 'figure.png'}")
    return 0 if arc.success else 3


def _metrics_table(sc: Any, arc: Any, m: Any, wall: float) -> str:
    lines = [
        f"scenario   {sc.name}   ({arc.law.label()}, delta = {sc.delta:g}, T = {sc.horizon:g} s, "
        f"engine = {arc.engine})",
        f"{'metric':<22}{'grid (Ts=' + format(m.Ts, 'g') + ')':>18}{'exact':>14}",
        f"{'RMSE':<22}{m.rmse:>18.4f}{m.rmse_exact:>14.4f}",
        f"{'E (control effort)':<22}{m.effort:>18.4f}{m.effort_exact:>14.4f}",
        f"{'peak |u|':<22}{m.peak_u:>18.4f}{m.peak_u_dense:>14.4f}  (dense)",
        f"{'total events':<22}{m.events:>18d}",
        f"{'events per node':<22}{'  ' + str(list(m.events_per_node)):>18}",
        f"termination: {arc.termination.name} - {arc.message}  (wall time {wall:.2f} s)",
    ]
    return "\n".join(lines)


def _cmd_verify(args: argparse.Namespace) -> int:
    from analysis.verify import main_verify
    from hybrid_oc.result import HybridArc

    src = Path(args.scenario)
    if src.suffix == ".npz" and src.exists():
        arc = HybridArc.load(src)
    else:
        _, arc, _ = _simulate(args)
    args.out.mkdir(parents=True, exist_ok=True)
    report = main_verify(arc, args.out)
    return 0 if report is not None else 1


def _cmd_sweep(args: argparse.Namespace) -> int:
    from hybrid_oc.sweep import main_sweep

    return main_sweep(
        args.spec,
        args.out,
        scheduler=args.scheduler,
        workers=args.workers,
        save_arcs=args.save_arcs,
        quiet=args.quiet,
    )


def _cmd_list(args: argparse.Namespace) -> int:
    from hybrid_oc.scenarios import SCENARIOS, get_scenario

    for name in SCENARIOS:
        sc = get_scenario(name)
        print(f"{name:<18} n={sc.network.n}  {sc.coupling.label():<18} delta={sc.delta:g}  T={sc.horizon:g}")
    return 0


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, float | int | str | bool) or obj is None:
        return obj
    return str(obj)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``hybrid-oc`` command."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    handlers = {"run": _cmd_run, "verify": _cmd_verify, "sweep": _cmd_sweep, "list": _cmd_list}
    try:
        return handlers[args.command](args)
    except HybridOCError as exc:
        print(f"hybrid-oc: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and closed: not an error of ours
        sys.stderr.close()
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
