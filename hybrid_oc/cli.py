"""Command line: ``hybrid-oc run | verify | sweep | list`` (also ``python -m hybrid_oc``).

``hybrid-oc run NAME_OR_FILE [options] --out DIR`` simulates a scenario and writes
``DIR/result.json`` (schema in README.md), ``DIR/arc.npz``, ``DIR/figure.png`` and
``DIR/progress.log``. Every option is listed with its default by ``hybrid-oc run --help``.

Exit codes (the same for every subcommand; :data:`EXIT_CODES`):

=====  =====================================================================================
code   meaning
=====  =====================================================================================
0      success: the run reached the horizon / every verify hypothesis holds / every sweep row ok
1      internal error (a bug: the message says what failed; ``HYBRID_OC_DEBUG=1`` shows the traceback)
2      bad input: a usage error, an invalid option, scenario or spec field, an unreadable
       file, an ``--out`` that cannot be written; the message names the field and the value
3      incomplete: the run stopped before the horizon (``result.json`` says why: event
       budget, Zeno test, wall-time limit, non-finite state, solver failure); ``verify``:
       a hypothesis of Theorem 1 or 2 fails; ``sweep``: some rows failed or stopped early
4      the run reached the horizon but its metrics, arc file or figure could not be
       produced (``result.json`` is written and its ``notes`` say what is missing)
5      another sweep holds the lock on the same output CSV
130    interrupted by Ctrl-C (SIGINT); 143: by SIGTERM. ``run`` and ``verify`` stop the
       simulation at its next event and keep the arc so far (``result.json``, ``arc.npz``,
       termination ``interrupted``); a second signal aborts at once (``result.json`` then
       says so, without an arc)
=====  =====================================================================================

Node numbering: figures and printed tables label nodes ``N1..Nn`` (1-based, as in the
paper); arrays, ``result.json``, ``arc.npz`` and CSV files use 0-based indices
(``node`` 0 is ``N1``). Termination causes are spelled as
:class:`~hybrid_oc.result.TerminationCause` values (``t_reached_end``, ...) everywhere.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import os
import platform
import signal
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from hybrid_oc.errors import ConfigError, HybridOCError, OutputBusyError

__all__ = ["EXIT_CODES", "main", "result_document"]

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_BAD_INPUT = 2
EXIT_INCOMPLETE = 3
EXIT_POSTPROCESS = 4
EXIT_BUSY = 5
EXIT_INTERRUPTED = 130

#: Exit code -> meaning (module docstring).
EXIT_CODES = {
    EXIT_OK: "success",
    EXIT_INTERNAL: "internal error (a bug; HYBRID_OC_DEBUG=1 shows the traceback)",
    EXIT_BAD_INPUT: "bad input (the message names the field and the value)",
    EXIT_INCOMPLETE: "incomplete: run stopped before the horizon / a verify hypothesis fails / "
    "sweep rows failed or stopped early",
    EXIT_POSTPROCESS: "run complete but metrics, conditioning, arc file or figure missing (see notes in result.json)",
    EXIT_BUSY: "another sweep holds the lock on the output",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C; 143 for SIGTERM)",
}

_EPILOG = """\
exit codes:
  0    success (run reached the horizon; verify: every hypothesis holds; sweep: every row ok)
  1    internal error (a bug; set HYBRID_OC_DEBUG=1 for the traceback)
  2    bad input: usage, option, scenario/spec field, unreadable file, unwritable --out
  3    incomplete: run stopped before the horizon (result.json says why); verify: a
       hypothesis fails; sweep: rows failed or stopped early
  4    run complete but metrics, arc file or figure missing (notes in result.json)
  5    another sweep holds the lock on the output CSV
  130  interrupted (Ctrl-C; 143: SIGTERM): the run stops at its next event and keeps
       the arc so far; a second signal aborts at once

node numbering: figures and printed tables label nodes N1..Nn (1-based, as in the
paper); arrays, result.json, arc.npz and CSV files use 0-based indices (node 0 is N1).
termination causes are spelled in lower case everywhere (t_reached_end, event_budget_exhausted,
zeno_suspected, state_not_finite, solver_failed, wall_time_exceeded, interrupted; and in
result.json without an arc: bad_input, error).
"""

_FROM_SCENARIO = "(default: the scenario's)"


def _help(text: str, kw: dict[str, Any]) -> str:
    """``text`` plus ``(default: ...)`` unless it already states its default."""
    if "default" in text:
        return text
    if kw.get("action") in ("store_true", "store_const"):
        return f"{text} (default: off)"
    if kw.get("default") is not None:
        return f"{text} (default: %(default)s)"
    return text


def _opt(group: Any, *flags: str, help: str, **kw: Any) -> None:
    group.add_argument(*flags, help=_help(help, kw), **kw)


# --------------------------------------------------------------------------- argument types
def _number(spec: str) -> float:
    try:
        v = float(spec)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number (got {spec!r})") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite (got {spec!r})")
    return v


def _positive(spec: str) -> float:
    v = _number(spec)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0 (got {spec!r})")
    return v


def _nonneg(spec: str) -> float:
    v = _number(spec)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0 (got {spec!r})")
    return v


def _count(minimum: int):
    def parse(spec: str) -> int:
        try:
            v = float(spec) if any(c in spec for c in ".eE") else int(spec)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer (got {spec!r})") from None
        if isinstance(v, float) and not (math.isfinite(v) and v.is_integer()):
            raise argparse.ArgumentTypeError(f"must be an integer (got {spec!r})")
        v = int(v)
        if v < minimum:
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum} (got {spec!r})")
        return v

    parse.__name__ = "integer"
    return parse


def _text(spec: str) -> str:
    if not spec.strip():
        raise argparse.ArgumentTypeError("must not be empty")
    return spec


def _path(spec: str) -> Path:
    return Path(_text(spec))


# --------------------------------------------------------------------------- parser
def _add_scenario_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario",
        type=_text,
        help="scenario name (see `hybrid-oc list`) or TOML scenario file",
    )
    g = p.add_argument_group("scenario overrides (each replaces the scenario's value)")
    _opt(g, "--coupling", choices=["setc", "petc"], help=f"coupling law {_FROM_SCENARIO}")
    _opt(g, "--engine", choices=["continuous", "sampled", "exact"], help=f"engine {_FROM_SCENARIO}")
    _opt(g,
        "--precision", type=_count(25),
        help="with --engine exact: certify the event order by evaluating the closed forms with "
        "this many decimal digits (mpmath; small networks; default: double precision)",
    )  # fmt: skip
    _opt(
        g, "--a", type=_positive, help=f"SETC constant weight a > 0 {_FROM_SCENARIO}; 1 after --coupling setc"
    )
    _opt(g, "--a-min", dest="a_min", type=_positive, help=f"PETC a_min > 0 {_FROM_SCENARIO}")
    _opt(g, "--a-max", dest="a_max", type=_positive, help=f"PETC a_max >= a_min {_FROM_SCENARIO}")
    _opt(g, "--eps", type=_positive, help=f"PETC inner threshold eps > 0 {_FROM_SCENARIO}")
    _opt(g, "--gamma-low", dest="gamma_low", type=_positive, help=f"PETC gamma_low > 0 {_FROM_SCENARIO}")
    _opt(g, "--remark4", choices=["max", "mirror"], help=f"Remark 4 reading {_FROM_SCENARIO}")
    _opt(g,
        "--no-exclusion", dest="exclusion", action="store_const", const=False,
        help="turn Remark 2's exclusion off (default: the scenario's, on for the paper's)",
    )  # fmt: skip
    _opt(g, "--delta", type=_positive, help=f"broadcast threshold delta > 0 {_FROM_SCENARIO}")
    _opt(g, "--horizon", type=_positive, help=f"end time T [s] {_FROM_SCENARIO}")
    t = p.add_argument_group(
        "broadcast rule (hybrid_oc.trigger; each engine says which rules it runs, others are refused)"
    )
    _opt(t,
        "--trigger", choices=["constant", "exponential", "relative", "dynamic"],
        help="broadcast rule: constant |e| >= delta, exponential |e| >= c0 + c1 exp(-alpha t), "
        "relative |e| >= sigma |z| + floor, dynamic (internal variable) "
        "(default: the scenario's, constant for the paper's)",
    )  # fmt: skip
    _opt(t, "--c0", type=_nonneg, help="exponential rule: c0 >= 0 (default: 0.01)")
    _opt(t, "--c1", type=_nonneg, help="exponential rule: c1 >= 0 (default: 0.1)")
    _opt(t, "--alpha", type=_positive, help="exponential rule: decay rate alpha > 0 (default: 0.5)")
    _opt(t, "--sigma", type=_positive, help="relative rule (and dynamic base): 0 < sigma < 1 (default: 0.25)")
    _opt(t, "--floor", type=_nonneg, help="relative rule: additive floor >= 0 (default: 0)")
    _opt(t, "--theta", type=_positive, help="dynamic rule: theta > 0 (default: 1)")
    _opt(t, "--beta", type=_positive, help="dynamic rule: beta > 0 (default: 1)")
    _opt(t, "--delta-eta", dest="delta_eta", type=_nonneg, help="dynamic rule: delta_eta in [0, 1] (default: 1)")
    _opt(t, "--eta0", type=_nonneg, help="dynamic rule: eta(0) >= 0 (default: 0.001)")
    from hybrid_oc.engines.continuous import ContinuousOptions

    co = ContinuousOptions()  # the defaults in force (a scenario file may set its own)
    e = p.add_argument_group("engine options")
    _opt(e, "--rtol", type=_positive, help=f"continuous engine rtol, >= 2.2e-14 (default: {co.rtol:g})")
    _opt(e, "--atol", type=_positive, help=f"continuous engine atol (default: {co.atol:g})")
    _opt(
        e, "--method", choices=["DOP853", "RK45", "RK23"], help=f"continuous engine stepper (default: {co.method})"
    )
    _opt(e,
        "--max-step", dest="max_step", type=_positive,
        help="continuous engine max step [s] (default: none; the weights are in closed form, "
        "so the stepper's own error control sets the step)",
    )  # fmt: skip
    _opt(e,
        "--Ts", type=_positive,
        help="sampled engine sample time and the metrics grid t_k = k Ts [s] (default: 0.001)",
    )  # fmt: skip
    _opt(
        e,
        "--max-events",
        dest="max_events",
        type=_count(1),
        help="event budget: stop with event_budget_exhausted after this many events "
        "(default: the engine's, 1e6 continuous/sampled, 1e7 exact)",
    )
    _opt(
        e,
        "--max-wall",
        dest="max_wall",
        type=_positive,
        help="wall-time limit [s]: stop with wall_time_exceeded after this long; the arc so far "
        "is kept and written (default: no limit)",
    )
    o = p.add_argument_group("output")
    _opt(o,
        "--out", required=True, type=_path,
        help="output directory (created; must be writable; default: none, required)",
    )  # fmt: skip
    _opt(
        o, "--quiet", action="store_true", help="no progress lines on stderr (progress.log is still written)"
    )
    _opt(o, "--no-plot", dest="no_plot", action="store_true", help="do not draw figures")


def _build_parser() -> argparse.ArgumentParser:
    from hybrid_oc import __version__

    parser = argparse.ArgumentParser(
        prog="hybrid-oc",
        description="Event-triggered multiagent networks with orchestrated couplings (hybrid automaton).",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--version", action="version",
        version=f"hybrid-oc {__version__} (Python {platform.python_version()}, numpy {np.__version__})",
        help="print the version and exit",
    )  # fmt: skip
    sub = parser.add_subparsers(dest="command", required=True, metavar="{run,verify,sweep,sensitivity,list}")
    kw = {"formatter_class": argparse.RawDescriptionHelpFormatter, "epilog": _EPILOG}
    run = sub.add_parser(
        "run", help="simulate a scenario; write result.json, arc.npz, figure.png, progress.log",
        description="Simulate a scenario and write DIR/result.json, DIR/arc.npz, DIR/figure.png "
        "and DIR/progress.log.", **kw,
    )  # fmt: skip
    _add_scenario_options(run)
    ver = sub.add_parser(
        "verify", help="simulate (or load an arc.npz) and check the hypotheses of Theorems 1 and 2",
        description="Check the hypotheses of Theorems 1 and 2 along an arc; writes DIR/verify.json "
        "and figures. The first argument may also be an arc file written by `run` (ARC.npz); "
        "scenario options do not apply to it. Exit code 3 when a hypothesis fails.", **kw,
    )  # fmt: skip
    _add_scenario_options(ver)
    sw = sub.add_parser(
        "sweep", help="run a sweep spec (TOML) into a tidy, resumable CSV",
        description="Run every run of a sweep spec into DIR/<name>.csv. Each finished row is "
        "flushed and fsynced before the next one is written; a re-run resumes, re-running rows "
        "that are missing or damaged. A lock file DIR/<name>.csv.lock keeps a second sweep out.",
        **kw,
    )  # fmt: skip
    _opt(sw, "spec", type=_path, help="sweep spec (TOML; format in hybrid_oc/sweep.py)")
    _opt(
        sw, "--out", required=True, type=_path, help="output directory or .csv file (default: none, required)"
    )
    _opt(
        sw,
        "--scheduler",
        type=_text,
        help="Dask scheduler address, e.g. tcp://host:8786 (needs hybrid-oc[dask]; default: local processes)",
    )
    _opt(sw,
        "--scheduler-timeout", dest="scheduler_timeout", type=_positive,
        help="seconds to wait for the Dask scheduler, with --scheduler only (default: 10)",
    )  # fmt: skip
    _opt(sw, "--workers", type=_count(1), help="local process-pool size, >= 1 (default: all cores)")
    _opt(sw, "--save-arcs", dest="save_arcs", action="store_true", help="also write each run's arc.npz (into <csv stem>_arcs/; rows done before without their "
         "arc file are run again)")
    _opt(sw,
        "--trust-extras", dest="trust_extras", action="store_true",
        help="allow the spec's `extras` (\"module:function\" hooks): they import and run that "
        "code, so pass this only for specs you trust",
    )  # fmt: skip
    _opt(sw, "--quiet", action="store_true", help="no progress lines")
    from hybrid_oc.sensitivity import add_parser as add_sensitivity_parser

    add_sensitivity_parser(sub)
    sub.add_parser("list", help="list the named scenarios", description="List the named scenarios.", **kw)
    return parser


# --------------------------------------------------------------------------- signals
class _Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM that aborts at once (exit code 128 + signal number)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _exit_code_of(exc: BaseException | int | None) -> int:
    signum = exc.signum if isinstance(exc, _Interrupted) else exc
    return 128 + signum if isinstance(signum, int) else EXIT_INTERRUPTED


def _raise_if_interrupt(exc: BaseException) -> None:
    from hybrid_oc.pools import interrupt_in

    intr = interrupt_in(exc)
    if intr is not None:
        raise intr from None


class _SignalStop:
    """SIGINT/SIGTERM for ``run`` and ``verify``: during a simulation the first one asks
    the engine to stop at its next progress report, keeping the arc so far (the progress
    callback raises :class:`~hybrid_oc.engines._budget.StopRun`). A second one, or one
    while the outputs are written, aborts at once: the phase's ``abort`` writes what it
    can (a result.json that says so) and the process exits with 128 + the signal number
    (``os._exit``: an exception raised from the handler could land inside compiled numba
    code, which cannot unwind it). Outside these phases the signal raises
    :class:`_Interrupted` as usual."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.deferring = False
        self.abort: Any = None  # callable(signum): the current phase's last words
        self.aborting = False
        self.saved: dict[int, Any] = {}

    def __enter__(self) -> _SignalStop:
        try:
            for sig in (signal.SIGINT, signal.SIGTERM):
                self.saved[sig] = signal.signal(sig, self._handle)
        except ValueError:  # not the main thread (an embedding application): leave them alone
            self.saved.clear()
        return self

    def __exit__(self, *exc: Any) -> None:
        for sig, old in self.saved.items():
            signal.signal(sig, old)
        self.saved.clear()
        self.deferring, self.abort = False, None

    def _handle(self, signum: int, frame: Any) -> None:
        if self.deferring and self.signum is None:
            self.signum = signum
            sys.stderr.write(
                f"\nhybrid-oc: {signal.Signals(signum).name}: stopping at the next event, the arc so far "
                "is kept (send it again to abort at once)\n"
            )
            sys.stderr.flush()
            return
        if self.aborting:  # the last words are being written: let them finish
            return
        if self.abort is not None:
            abort, self.abort, self.aborting = self.abort, None, True
            try:
                abort(signum)
            finally:
                for stream in (sys.stdout, sys.stderr):
                    try:
                        stream.flush()
                    except (OSError, ValueError):  # pragma: no cover - closed stream
                        pass
                os._exit(128 + signum)
        raise _Interrupted(signum)


_SIGNALS = _SignalStop()


# --------------------------------------------------------------------------- progress


class _Progress:
    """Progress lines: ``\\r``-updated on a terminal, plain lines every 10 s otherwise, and
    always to ``DIR/progress.log`` (one line every 2 s); optional wall-time watchdog."""

    def __init__(
        self, horizon: float, *, stderr: bool, log: Path | None, max_wall: float | None = None
    ) -> None:
        self.horizon = horizon
        self.stderr = stderr
        self.tty = stderr and sys.stderr.isatty()
        self.max_wall = max_wall
        self.t0 = time.perf_counter()
        self.last_log = self.t0
        # the first stderr line after about 1 s, then every 0.2 s (terminal) or 10 s (log, pipe)
        self.last_err = self.t0 - (0.0 if self.tty else 9.0)
        self.t = 0.0
        self.events = 0
        self.log = None
        self.log_path = log  # opened at the first report: a run refused at set-up writes nothing

    def _open_log(self) -> None:
        path, self.log_path = self.log_path, None
        if path is not None:
            try:
                self.log = path.open("w", buffering=1)
                self.log.write(f"# {time.strftime('%Y-%m-%dT%H:%M:%S')} start, horizon {self.horizon:g} s\n")
            except OSError:
                self.log = None

    def line(self) -> str:
        el = time.perf_counter() - self.t0
        rate = self.t / el if el > 0 else 0.0
        eta = (self.horizon - self.t) / rate if rate > 0 else math.inf
        if not math.isfinite(eta):
            eta_s = "unknown"
        elif eta > 86400:
            eta_s = f"{eta / 86400:.3g} days (a runaway? --max-events/--max-wall stop it)"
        else:
            eta_s = f"{eta:.0f} s"
        return f"t = {self.t:.6g} / {self.horizon:g} s  events {self.events}  wall {el:.1f} s  eta {eta_s}"

    @property
    def started(self) -> bool:
        """Whether the engine has reported progress (it is past its set-up)."""
        return self.log_path is None

    def __call__(self, t: float, events: int) -> None:
        from hybrid_oc.engines._budget import StopRun
        from hybrid_oc.result import TerminationCause

        self.t, self.events = float(t), int(events)
        if self.log_path is not None:
            self._open_log()
        now = time.perf_counter()
        if _SIGNALS.signum is not None:
            name = signal.Signals(_SIGNALS.signum).name
            raise StopRun(
                TerminationCause.INTERRUPTED,
                f"Interrupted by {name} at t = {self.t!r} ({self.events} events); the arc up to t is kept.",
            )
        if self.max_wall is not None and now - self.t0 > self.max_wall:
            raise StopRun(
                TerminationCause.WALL_TIME_EXCEEDED,
                f"The wall-time limit max_wall={self.max_wall:g} s was reached at t = {self.t!r} "
                f"({self.events} events). Increase `--max-wall`, or shorten the horizon.",
            )
        if self.log is not None and now - self.last_log >= 2.0:
            self.last_log = now
            self.log.write(self.line() + "\n")
        if self.stderr and now - self.last_err >= (0.2 if self.tty else 10.0):
            self.last_err = now
            if self.tty:
                sys.stderr.write("\r  " + self.line().ljust(78))
            else:
                sys.stderr.write("  " + self.line() + "\n")
            sys.stderr.flush()

    def close(self, final: str = "") -> None:
        if self.log_path is not None and final and not final.startswith("bad_input"):
            self._open_log()  # a run that failed before its first report still logs its end
        if self.tty:
            sys.stderr.write("\r" + " " * 80 + "\r")
            sys.stderr.flush()
        if self.log is not None:
            self.log.write(self.line() + "\n")
            if final:
                self.log.write(f"# end: {final}\n")
            self.log.close()
            self.log = None


# --------------------------------------------------------------------------- helpers
_OVERRIDE_KEYS = (
    "coupling", "engine", "a", "a_min", "a_max", "eps", "gamma_low", "remark4", "exclusion",
    "delta", "horizon", "rtol", "atol", "method", "max_step",
    "trigger", "c0", "c1", "alpha", "sigma", "floor", "theta", "beta", "delta_eta", "eta0",
)  # fmt: skip


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    out = {k: getattr(args, k) for k in _OVERRIDE_KEYS if getattr(args, k, None) is not None}
    digits = getattr(args, "precision", None)
    if digits is not None:
        if out.get("engine", "exact") != "exact":
            raise ConfigError(f"`--precision` applies to --engine exact only (got --engine {out['engine']}).")
        out["engine"] = "precise"
        out["digits"] = digits
    return out


def _versions() -> dict[str, str]:
    import scipy

    import hybrid_oc

    return {
        "hybrid_oc": hybrid_oc.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "python": platform.python_version(),
    }


def _engine_fields(engine: str) -> set[str]:
    from hybrid_oc.engines import get_engine

    return {f.name for f in dataclasses.fields(get_engine(engine)[1])}


def _scenario(args: argparse.Namespace) -> tuple[Any, float | None]:
    """The scenario with every option applied, and the wall limit the CLI must watch itself."""
    from hybrid_oc.scenarios import check_grid, resolve

    sc = resolve(args.scenario)
    ov = _overrides(args)
    engine = ov.get("engine", sc.engine)
    fields = _engine_fields(engine)
    inapplicable = [
        f"--{k.replace('_', '-')}"
        for k in ("rtol", "atol", "method", "max_step")
        if k in ov and k not in fields
    ]
    if inapplicable:
        raise ConfigError(f"option(s) {', '.join(inapplicable)} do not apply to the {engine!r} engine.")
    # every option in one step: a horizon is checked against the Ts it runs with
    if args.Ts is not None and engine == "sampled":  # the engine may come from the file
        ov["Ts"] = args.Ts
    if args.max_events is not None:
        ov["max_events"] = args.max_events
    watch = None
    if args.max_wall is not None:
        if "max_wall" in fields:
            ov["max_wall"] = args.max_wall
        else:  # engine without the option yet: the progress callback stops the run
            watch = args.max_wall
    if ov:
        sc = sc.with_overrides(**ov)
    check_grid(sc.horizon, _metrics_Ts(args, sc), name="--Ts")
    return sc, watch


def _metrics_Ts(args: argparse.Namespace, sc: Any) -> float:
    if args.Ts is not None:
        return args.Ts
    if sc.engine == "sampled":
        return float(sc.engine_options.get("Ts", 1e-3))
    return 1e-3


def _simulate(sc: Any, args: argparse.Namespace, out: Path, watch: float | None, *, write_failure: bool = True):
    """``(arc or None, wall, failure)``; ``failure = (cause, message, exit code)`` when no arc.

    A first SIGINT/SIGTERM ends the run at its next event with the arc so far
    (:class:`_SignalStop`); bad input found while the engine sets up (before its first
    progress report) is raised: nothing is written.
    """
    from hybrid_oc.simulate import simulate

    prog = _Progress(sc.horizon, stderr=not args.quiet, log=out / "progress.log", max_wall=watch)
    t0 = time.perf_counter()
    final = ""

    def abort(signum: int) -> None:  # a second signal: the last words, then os._exit
        msg = f"Interrupted at t = {prog.t!r} ({prog.events} events), aborted at once: no arc."
        prog.close(f"interrupted: {msg}")
        if write_failure:
            _clear_outputs(out, ("arc.npz", "figure.png"))
            doc = _failure_document(sc, "interrupted", msg, time.perf_counter() - t0)
            doc["notes"] = ["no arc: aborted by a second signal (see termination)"]
            doc["exit_code"] = 128 + signum
            _write_json(out / "result.json", doc)
        print(f"hybrid-oc: {signal.Signals(signum).name}: {msg}", file=sys.stderr)

    _SIGNALS.signum = None
    _SIGNALS.deferring = True
    _SIGNALS.abort = abort
    try:
        arc = simulate(sc, progress=prog)
        final = f"{arc.termination.value}: {arc.message}"
        return arc, time.perf_counter() - t0, None
    except KeyboardInterrupt as exc:
        final = "interrupted"
        msg = f"Interrupted at t = {prog.t!r} ({prog.events} events), aborted at once: no arc."
        return None, time.perf_counter() - t0, ("interrupted", msg, _exit_code_of(exc))
    except ConfigError as exc:
        final = f"bad_input: {exc}"
        if not prog.started:
            raise
        return None, time.perf_counter() - t0, ("bad_input", str(exc), EXIT_BAD_INPUT)
    except Exception as exc:  # an engine bug: still a result.json that says so
        from hybrid_oc.pools import interrupt_in

        intr = interrupt_in(exc)
        if intr is not None:  # a second signal while compiled code ran
            final = "interrupted"
            msg = f"Interrupted at t = {prog.t!r} ({prog.events} events), aborted at once: no arc."
            return None, time.perf_counter() - t0, ("interrupted", msg, _exit_code_of(intr))
        final = f"error: {exc}"
        _debug_traceback()
        msg = f"{type(exc).__name__}: {exc}"
        return None, time.perf_counter() - t0, ("error", msg, EXIT_INTERNAL)
    finally:
        _SIGNALS.deferring = False
        _SIGNALS.abort = None
        prog.close(final)


def _run_exit_code(arc: Any) -> int:
    """``run``'s exit code for an arc: 0 at the horizon, 128 + signal if interrupted, else 3."""
    from hybrid_oc.result import TerminationCause

    if arc.success:
        return EXIT_OK
    if arc.termination is TerminationCause.INTERRUPTED:
        return _exit_code_of(_SIGNALS.signum)
    return EXIT_INCOMPLETE


def _clear_outputs(out: Path, names: tuple[str, ...]) -> None:
    """Remove the previous run's output files (a new result.json must not sit beside them)."""
    for name in names:
        try:
            (out / name).unlink()
        except FileNotFoundError:
            pass
        except OSError as exc:
            raise ConfigError(f"`--out`: cannot replace {str(out / name)!r} ({exc}).") from None


def result_document(sc: Any, arc: Any, metrics: Any, wall: float) -> dict[str, Any]:
    """The ``result.json`` document (schema in README.md).

    ``metrics`` may be ``None`` (not computed: ``notes`` say why).
    """
    ev = arc.events
    return {
        "schema": "hybrid-oc-result/1",
        "scenario": sc.to_dict(),
        "engine": arc.engine,
        "options": arc.options,
        "metrics": None if metrics is None else metrics.to_dict(),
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


def _failure_document(sc: Any, cause: str, message: str, wall: float) -> dict[str, Any]:
    return {
        "schema": "hybrid-oc-result/1",
        "scenario": sc.to_dict(),
        "engine": sc.engine,
        "options": dict(sc.engine_options),
        "metrics": None,
        "events": [],
        "termination": {"cause": cause, "message": message},
        "t_final": None,
        "stats": {},
        "wall_time": wall,
        "versions": _versions(),
    }


def _finite_json(obj: Any) -> Any:
    """``obj`` with non-finite floats as ``None`` (strict JSON has no NaN/Infinity)."""
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _finite_json(obj.tolist())
    return obj




def _write_json(path: Path, doc: dict[str, Any], events_text: str | None = None) -> str | None:
    """Strict JSON (non-finite numbers as null), written atomically; returns the encoded
    event list, which a rewrite of the same document may pass back as ``events_text``.

    The event list is encoded by json's C encoder, one event per line (its indenting
    encoder is pure Python: minutes for 10^6 events).
    """
    body = dict(doc)
    events = body.get("events")
    slot = f"\x00events {os.urandom(8).hex()}\x00"  # no user text can equal it
    if events:
        body["events"] = slot
    text = json.dumps(_finite_json(body), indent=1, default=_json_default, allow_nan=False)
    if events:
        if events_text is None:
            rows = json.dumps(events, allow_nan=True)  # plain dicts of numbers (result_document)
            for token in ("-Infinity", "Infinity", "NaN"):  # only numbers can hold them here
                rows = rows.replace(token, "null")
            events_text = "[\n  " + rows[1:-1].replace("}, {", "},\n  {") + "\n ]"
        text = text.replace(json.dumps(slot), events_text, 1)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return events_text


def writable_dir(path: Path, *, name: str = "--out", files: tuple[str, ...] = ()) -> Path:
    """Create ``path`` if needed and check that it is a writable directory.

    ``files`` are names that will be written into it: none may be a directory.
    Raises :class:`ConfigError` naming ``name`` otherwise.
    """
    from hybrid_oc.sweep import writable_dir as _wd

    return _wd(path, name=name, files=files)


@contextlib.contextmanager
def _new_dir_removed_on_refusal(path: Any) -> Iterator[None]:
    """Bad input found once ``--out`` exists (what only the engine can tell) leaves no
    empty directory behind that the command created."""
    p = Path(path)
    existed = p.exists()
    try:
        yield
    except ConfigError:
        if not existed:
            with contextlib.suppress(OSError):
                p.rmdir()  # only if still empty
        raise


def _cmd_run(args: argparse.Namespace) -> int:
    sc, watch = _scenario(args)
    with _new_dir_removed_on_refusal(args.out):
        return _run_into(sc, watch, args)


def _run_into(sc: Any, watch: float | None, args: argparse.Namespace) -> int:
    from hybrid_oc.result import TerminationCause

    Ts = _metrics_Ts(args, sc)
    out = writable_dir(args.out, files=("result.json", "arc.npz", "figure.png", "progress.log"))
    with _SIGNALS:
        arc, wall, failure = _simulate(sc, args, out, watch)
        _clear_outputs(out, ("arc.npz", "figure.png"))
        if failure is not None:
            cause, message, code = failure
            doc = _failure_document(sc, cause, message, wall)
            doc["notes"] = ["no arc: the simulation did not return (see termination)"]
            doc["exit_code"] = code
            _write_json(out / "result.json", doc)
            print(f"termination: {cause} - {message}", file=sys.stderr)
            print(f"wrote {out / 'result.json'}", file=sys.stderr)
            return code
        state: dict[str, Any] = {"doc": None, "code": _run_exit_code(arc), "notes": []}
        if _SIGNALS.signum is not None and arc.termination is not TerminationCause.INTERRUPTED:
            state["notes"].append(
                f"{signal.Signals(_SIGNALS.signum).name} arrived as the run ended: its arc is complete"
            )

        def interrupted(code: int, why: str) -> int:
            doc = state["doc"] or result_document(sc, arc, None, wall)
            doc.setdefault("notes", []).append(
                f"interrupted ({why}) while the outputs were written: some may be missing"
            )
            doc["exit_code"] = code
            _write_json(out / "result.json", doc)
            # an arc file cut short by the abort (os._exit skips the writer's own clean-up)
            _clear_outputs(out, ("arc.npz.tmp", "figure.png.tmp"))
            print(f"hybrid-oc run: interrupted; wrote {out / 'result.json'}", file=sys.stderr)
            return code

        _SIGNALS.abort = lambda signum: interrupted(128 + signum, signal.Signals(signum).name)
        try:
            return _write_run(sc, args, out, arc, wall, Ts, state)
        except KeyboardInterrupt as exc:  # raised by code, not by our handler
            return interrupted(_exit_code_of(exc), str(exc) or "KeyboardInterrupt")
        finally:
            _SIGNALS.abort = None


#: Notes that inform without anything missing (exit code 4 is for missing outputs).
_INFORMATIVE_NOTES = ("figure not drawn", "figure: ")


def _missing(notes: list[str]) -> list[str]:
    """The notes that say an output is missing or incomplete."""
    return [n for n in notes if not n.startswith(_INFORMATIVE_NOTES) and "arrived as the run ended" not in n]


def _write_run(sc: Any, args: argparse.Namespace, out: Path, arc: Any, wall: float, Ts: float,
               state: dict[str, Any]) -> int:  # fmt: skip
    """Metrics, conditioning, result.json, arc.npz and the figure of a returned arc."""
    notes: list[str] = list(state["notes"])
    metrics = None
    try:
        with np.errstate(all="ignore"):  # a blown-up arc: the notes say what is missing
            metrics = arc.metrics(Ts)
        reason = getattr(metrics, "note", None) or getattr(metrics, "reason", None)
        if reason:
            notes.append(f"metrics: {reason}")
        by_design = () if arc.integrals else ("rmse_exact", "effort_exact")  # no integrals: NaN
        bad = [
            k
            for k, v in metrics.to_dict().items()
            if isinstance(v, float) and not math.isfinite(v) and k not in by_design
        ]
        if bad and not reason:
            notes.append(f"metrics not finite: {', '.join(bad)}")
    except Exception as exc:
        _raise_if_interrupt(exc)
        notes.append(f"metrics not computed: {type(exc).__name__}: {exc}")
    code = state["code"]
    doc = result_document(sc, arc, metrics, wall)
    state["doc"] = doc
    doc["notes"] = notes
    doc["exit_code"] = code if not _missing(notes) else (code or EXIT_POSTPROCESS)
    events_text = _write_json(out / "result.json", doc)  # written first: whatever happens next, it exists
    wrote = [out / "result.json"]
    try:  # then the arc, before the analyses that may take long on a large one
        arc.save(out / "arc.npz")
        wrote.append(out / "arc.npz")
    except Exception as exc:
        _raise_if_interrupt(exc)
        notes.append(f"arc.npz not written: {type(exc).__name__}: {exc}")
    cond = None
    try:
        from hybrid_oc.conditioning import assess

        cond = assess(arc)
        doc["conditioning"] = cond.to_dict()
    except Exception as exc:
        _raise_if_interrupt(exc)
        notes.append(f"conditioning not assessed: {type(exc).__name__}: {exc}")
    doc["exit_code"] = code if not _missing(notes) else (code or EXIT_POSTPROCESS)
    _write_json(out / "result.json", doc, events_text)
    if args.no_plot:
        notes.append("figure not drawn (--no-plot)")
    else:
        from hybrid_oc.plotting import plot_arc

        fig_notes: list[str] = []
        try:
            plot_arc(arc, out / "figure.png", notes=fig_notes)
            wrote.append(out / "figure.png")
            notes.extend(f"figure: {n}" for n in fig_notes)
        except Exception as exc:
            _raise_if_interrupt(exc)
            notes.append(f"figure skipped: {exc}")
    missing = _missing(notes)
    if code == EXIT_OK and missing:
        code = EXIT_POSTPROCESS
    doc["exit_code"] = code
    _write_json(out / "result.json", doc, events_text)
    print(_metrics_table(sc, arc, metrics, wall))
    if cond is not None:
        print(f"conditioning: {cond.verdict()}")
    for n in notes:
        print(f"note: {n}")
    print(f"wrote {', '.join(str(p) for p in wrote)}")
    return code


def _node_counts(counts: Any, limit: int = 8) -> str:
    counts = [int(c) for c in counts]
    parts = [f"N{i + 1}: {c}" for i, c in enumerate(counts[:limit])]
    if len(counts) > limit:
        parts.append(f"... ({len(counts)} nodes; all in result.json)")
    return "  ".join(parts)


def _metrics_table(sc: Any, arc: Any, m: Any, wall: float) -> str:
    head = (
        f"scenario   {sc.name}   ({arc.law.label()}, delta = {sc.delta:g}, T = {sc.horizon:g} s, "
        f"engine = {arc.engine})"
    )
    tail = f"termination: {arc.termination.value} - {arc.message}  (wall time {wall:.2f} s)"
    if m is None:
        return "\n".join([head, "metrics: not available (see the notes)", tail])
    lines = [
        head,
        f"{'metric':<22}{'grid (Ts=' + format(m.Ts, 'g') + ')':>18}{'exact':>14}",
        f"{'RMSE':<22}{m.rmse:>18.4f}{m.rmse_exact:>14.4f}",
        f"{'E (control effort)':<22}{m.effort:>18.4f}{m.effort_exact:>14.4f}",
        f"{'peak |u|':<22}{m.peak_u:>18.4f}{m.peak_u_dense:>14.4f}  (dense)",
        f"{'total events':<22}{m.events:>18d}",
        f"{'events per node':<22}  {_node_counts(m.events_per_node)}",
        tail,
    ]
    return "\n".join(lines)


def _is_arc_file(path: Path) -> bool:
    if path.suffix == ".npz":
        return True
    try:
        with path.open("rb") as f:
            return f.read(4) == b"PK\x03\x04"
    except OSError:
        return False


def _load_arc(path: Path) -> Any:
    """:meth:`HybridArc.load` with every failure turned into a :class:`ConfigError` naming the file."""
    import zipfile

    from hybrid_oc.result import HybridArc

    if not path.exists():
        raise ConfigError(f"arc file {str(path)!r} does not exist.")
    if path.is_dir():
        raise ConfigError(f"arc file {str(path)!r} is a directory.")
    try:
        return HybridArc.load(path)
    except HybridOCError as exc:
        raise ConfigError(f"arc file {str(path)!r}: {exc}") from None
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise ConfigError(f"arc file {str(path)!r} is not a readable .npz archive ({exc}).") from None
    except KeyError as exc:
        raise ConfigError(
            f"arc file {str(path)!r} lacks the entry {exc} (not a hybrid-oc arc file)."
        ) from None
    except (ValueError, TypeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"arc file {str(path)!r} is damaged or not a hybrid-oc arc file ({exc}).") from None


def _cmd_sensitivity(args: argparse.Namespace) -> int:
    from hybrid_oc.sensitivity import main_sensitivity

    return main_sensitivity(args)


#: What ``verify`` writes into ``--out`` (checked before anything runs).
_VERIFY_FILES = (
    "verify.json", "spectrum.png", "variation.png", "inter_event.png", "error_bound.png", "event_rate.png",
)  # fmt: skip


def _verify_stub(out: Path, cause: str, message: str, code: int, notes: list[str], arc: Any = None) -> None:
    """``verify.json`` of a verification that did not run to its end: why, and what is there."""
    doc: dict[str, Any] = {
        "type": "VerifyReport",
        "verified": False,
        "termination": {"cause": cause, "message": message},
        "notes": notes,
        "exit_code": code,
    }
    if arc is not None:
        doc["arc"] = {"engine": arc.engine, "t_final": float(arc.t_final), "events": len(arc.events),
                      "termination": arc.termination.value}  # fmt: skip
    _write_json(out / "verify.json", doc)


def _verify_interrupted(out: Path, exc: BaseException, arc: Any = None) -> int:
    """verify.json after a signal during the verification: the note says what is missing."""
    code = _exit_code_of(exc)
    written = [n for n in _VERIFY_FILES if (out / n).exists()]
    name = signal.Signals(code - 128).name if code > 128 else "an interrupt"
    doc = None
    if "verify.json" in written:  # the checks are complete (written atomically); some figures are missing
        try:
            doc = json.loads((out / "verify.json").read_text())
        except (OSError, ValueError):
            doc = None
    if doc is not None:
        missing = [n for n in _VERIFY_FILES if n not in written]
        doc.setdefault("notes", []).append(
            f"interrupted by {name} while the figures were drawn: {', '.join(missing)} not written"
        )
        doc["exit_code"] = code
        _write_json(out / "verify.json", doc)
    else:
        _verify_stub(out, "interrupted", f"Interrupted by {name} during the checks.", code,
                     ["interrupted during the checks: nothing was verified"], arc)  # fmt: skip
    print(f"hybrid-oc verify: interrupted by {name}; verify.json says what was written", file=sys.stderr)
    return code


def _cmd_verify(args: argparse.Namespace) -> int:
    src = Path(args.scenario)
    if (src.exists() and _is_arc_file(src)) or src.suffix == ".npz":
        given = [f"--{k.replace('_', '-')}" for k in (*_OVERRIDE_KEYS, "Ts", "max_events", "max_wall")
                 if getattr(args, k, None) is not None]  # fmt: skip
        if given:
            raise ConfigError(
                f"option(s) {', '.join(given)} do not apply to an arc file ({src}): the arc is verified as saved."
            )
        arc = _load_arc(src)
        out = writable_dir(args.out, files=_VERIFY_FILES)
    else:
        sc, watch = _scenario(args)
        with _new_dir_removed_on_refusal(args.out):
            out = writable_dir(args.out, files=(*_VERIFY_FILES, "arc.npz", "progress.log"))
            with _SIGNALS:
                arc, _, failure = _simulate(sc, args, out, watch, write_failure=False)
        if failure is not None:
            cause, message, code = failure
            _clear_outputs(out, (*_VERIFY_FILES, "arc.npz"))
            _verify_stub(out, cause, message, code, ["the simulation stopped: nothing was verified"])
            print(f"hybrid-oc verify: the simulation stopped: {cause} - {message}", file=sys.stderr)
            return code
        from hybrid_oc.result import TerminationCause

        if arc.termination is TerminationCause.INTERRUPTED:  # asked to stop: no verification
            code = _exit_code_of(_SIGNALS.signum)
            _clear_outputs(out, (*_VERIFY_FILES, "arc.npz"))
            notes = ["interrupted during the simulation: nothing was verified"]
            try:
                arc.save(out / "arc.npz")
                notes.append("the arc up to the interruption is in arc.npz")
            except Exception as exc:
                _raise_if_interrupt(exc)
                notes.append(f"arc.npz not written: {type(exc).__name__}: {exc}")
            _verify_stub(out, "interrupted", arc.message, code, notes, arc)
            print(f"hybrid-oc verify: {arc.message} Not verified ({notes[-1]}).", file=sys.stderr)
            return code
        _clear_outputs(out, ("arc.npz",))
    _clear_outputs(out, _VERIFY_FILES)
    from analysis.verify import main_verify

    try:
        with _SIGNALS:  # SIGINT / SIGTERM raise here: the note below says what was written
            report = main_verify(arc, out)
    except ConfigError:
        raise
    except KeyboardInterrupt as exc:
        return _verify_interrupted(out, exc, arc)
    except Exception as exc:
        from hybrid_oc.pools import interrupt_in

        intr = interrupt_in(exc)  # a signal handled while compiled code ran
        if intr is not None:
            return _verify_interrupted(out, intr, arc)
        _debug_traceback()
        message = f"the verification failed: {type(exc).__name__}: {exc}"
        _verify_stub(out, "error", message, EXIT_INTERNAL, ["nothing was verified"], arc)
        print(f"hybrid-oc verify: error: {message}", file=sys.stderr)
        return EXIT_INTERNAL
    failed = [c.name for c in report.failed]
    if failed:
        print(
            f"hybrid-oc verify: {len(failed)} of {len(report.checks)} checks fail: {', '.join(failed)} "
            f"(exit code {EXIT_INCOMPLETE})",
            file=sys.stderr,
        )
        return EXIT_INCOMPLETE
    return EXIT_OK


def _cmd_sweep(args: argparse.Namespace) -> int:
    from hybrid_oc.sweep import main_sweep

    if args.scheduler is None and args.scheduler_timeout is not None:
        raise ConfigError("--scheduler-timeout applies only with --scheduler (a Dask cluster).")
    if args.scheduler is not None and args.workers is not None:
        raise ConfigError("--workers sizes the local process pool: with --scheduler the cluster has its own workers.")
    return main_sweep(
        args.spec,
        args.out,
        scheduler=args.scheduler,
        scheduler_timeout=10.0 if args.scheduler_timeout is None else args.scheduler_timeout,
        workers=args.workers,
        save_arcs=args.save_arcs,
        quiet=args.quiet,
        trust_extras=args.trust_extras,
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


def _debug_traceback() -> None:
    if os.environ.get("HYBRID_OC_DEBUG"):
        import traceback

        traceback.print_exc()


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``hybrid-oc`` command; returns the exit code (module docstring)."""
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version (0) and usage errors (2)
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_BAD_INPUT
    handlers = {
        "run": _cmd_run,
        "verify": _cmd_verify,
        "sweep": _cmd_sweep,
        "sensitivity": _cmd_sensitivity,
        "list": _cmd_list,
    }
    try:
        return handlers[args.command](args)
    except OutputBusyError as exc:
        print(f"hybrid-oc {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BUSY
    except ConfigError as exc:
        print(f"hybrid-oc {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # output piped into `head` and closed: not an error of ours
        try:  # point stdout at /dev/null so that the interpreter's final flush stays quiet
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError, AttributeError):  # pragma: no cover - not a real file
            pass
        return EXIT_OK
    except KeyboardInterrupt as exc:
        print(f"hybrid-oc {args.command}: interrupted", file=sys.stderr)
        return _exit_code_of(exc)
    except HybridOCError as exc:
        print(f"hybrid-oc {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INTERNAL
    except MemoryError:
        print(f"hybrid-oc {args.command}: error: out of memory", file=sys.stderr)
        return EXIT_INTERNAL
    except Exception as exc:
        _debug_traceback()
        print(
            f"hybrid-oc {args.command}: internal error: {type(exc).__name__}: {exc} "
            "(please report it; set HYBRID_OC_DEBUG=1 for the traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
