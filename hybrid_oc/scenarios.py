"""Scenarios: the paper's examples by name, and a TOML scenario file format.

Named scenarios (docs/model.md, "Paper parameters"; graphs, ``x0``, horizon and command filter
are this project's reconstruction, the paper's figures being absent):

=================  ===========================  =====================================
name               coupling                     notes
=================  ===========================  =====================================
``example1``       PETC [0.2, 3], eps 0.08      4-node path, leader N1, delta 0.05
``ex1-setc-a1``    SETC a = 1                   Table 1, column 1
``ex1-petc-0.2-3`` PETC [0.2, 3], eps 0.08      Table 1, column 2
``ex1-setc-a5``    SETC a = 5                   Table 1, column 3
``ex1-petc-0.3-18`` PETC [0.3, 18], eps 0.08    Table 1, column 4
``example2``       PETC [0.3, 18], eps 0.02     6 nodes, leader N1, delta 0.01
``ex2-setc-a1``    SETC a = 1                   Table 2, column 1
``ex2-setc-a7``    SETC a = 7                   Table 2, column 2
``ex2-petc-0.3-18`` PETC [0.3, 18], eps 0.02    Table 2, column 3
=================  ===========================  =====================================

Scenario file (TOML), every table optional except ``network`` and ``x0``::

    name = "my-study"
    delta = 0.05
    horizon = 40.0
    x0 = [0.5, -0.3, 0.8, -0.9]

    [network]
    edges = [[1, 2], [2, 3], [3, 4]]
    leaders = [1]
    one_based = true            # node labels as in the paper (default false)

    [command]
    kind = "filtered_square_wave"   # or constant, sinusoid, smooth_step
    period = 20.0
    tau = 0.25

    [coupling]
    kind = "petc"                   # or "setc" with `a`
    a_min = 0.2
    a_max = 3.0
    eps = 0.08
    remark4 = "max"                 # or "mirror"
    exclusion = true

    [engine]
    kind = "continuous"             # or "sampled", "exact"
    rtol = 1e-10                    # any option of that engine

``engine = "exact"`` (a string instead of a table) is short for ``[engine] kind = "exact"``.
``network.n`` is optional (default: the largest node label in ``edges`` plus one); when
given it must be an integer and ``x0`` must have exactly ``n`` entries. Files must be
UTF-8 TOML.

Limits checked where input enters (:class:`Scenario`), each error naming the field:
``|x0_i| <= MAX_STATE`` (``1e9``); ``delta`` at least ``1e-12 max(1, |x0|, |c|)`` (a
smaller threshold is below the state's floating-point resolution); every engine
tolerance finite and ``> 0`` (``rtol >= 100 eps``); integer options integral; the
sampled engine's grid ``horizon / Ts <= MAX_SAMPLES`` (``10^8``) and its stored samples
within the machine's memory; the network within :data:`hybrid_oc.network.MAX_NODES` and
:data:`~hybrid_oc.network.MAX_EDGES`.
"""

from __future__ import annotations

import math
import numbers
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from hybrid_oc.automaton import HybridAutomaton
from hybrid_oc.command import Command, FilteredSquareWave, command_from_dict
from hybrid_oc.coupling import (
    CouplingLaw,
    OrchestratedCoupling,
    StaticCoupling,
    coupling_from_dict,
)
from hybrid_oc.errors import ConfigError, ScenarioError, integer, real_number
from hybrid_oc.limits import (
    MAX_SAMPLES,
    MAX_STATE,
    MAX_STEPS,
    check_grid,
    check_horizon,
    check_sample_memory,
    check_state,
)
from hybrid_oc.network import MAX_EDGES, MAX_NODES, Network
from hybrid_oc.trigger import TRIGGER_KINDS, TriggerRule, trigger_from_dict

__all__ = [
    "ENGINES",
    "MAX_SAMPLES",
    "MAX_STATE",
    "SCENARIOS",
    "TABLE1",
    "TABLE2",
    "Scenario",
    "get_scenario",
    "load_scenario",
    "resolve",
    "scenario_from_dict",
]

ENGINES = ("continuous", "sampled", "exact", "precise")

# Engine options checked at the boundary (the engines check them again).
_POSITIVE_OPTIONS = {"rtol", "atol", "max_step", "Ts", "tie_tol", "root_xtol", "zeno_window",
                     "kink_window", "max_wall", "near_time", "near_threshold"}  # fmt: skip
_NONNEGATIVE_OPTIONS = {"guard_tol"}
_INT_OPTIONS = {"max_events": 1, "n_sub": 0, "zeno_jumps": 1, "budget": 1, "max_iterations": 1,
                "digits": 25, "max_steps": 1}  # fmt: skip
_BOOL_OPTIONS = {"exact_guard", "store", "integrals", "history"}
_STR_OPTIONS = {"method"}
_RTOL_MIN = 100 * np.finfo(float).eps


def _check_engine_options(engine: str, options: Any, horizon: float, net: Network) -> dict:
    if not isinstance(options, dict):
        raise ConfigError(f"`engine_options` must be a dict (got {options!r}).")
    out = {}
    for key, v in options.items():
        if not isinstance(key, str):
            raise ConfigError(f"engine option names must be strings (got {key!r}).")
        where = f"engine.{key}"
        if key in _POSITIVE_OPTIONS:
            if key in ("max_step", "max_wall") and v is None:
                out[key] = v
                continue
            v = real_number(where, v, positive=True)
            if key == "rtol" and v < _RTOL_MIN:
                raise ConfigError(f"`{where}` must be >= {_RTOL_MIN:.3g} (100 eps) (got {v!r}).")
            if key == "max_step" and horizon / v > MAX_STEPS:
                raise ConfigError(
                    f"`{where}` ({v!r}) forces more than {MAX_STEPS:.0e} steps over the horizon {horizon!r}."
                )
        elif key in _NONNEGATIVE_OPTIONS:
            v = real_number(where, v, minimum=0.0)
        elif key in _INT_OPTIONS:
            v = integer(where, v, minimum=_INT_OPTIONS[key])
        elif key in _BOOL_OPTIONS:
            if not isinstance(v, bool | np.bool_):
                raise ConfigError(f"`{where}` must be true or false (got {v!r}).")
            v = bool(v)
        elif key in _STR_OPTIONS:
            if not isinstance(v, str):
                raise ConfigError(f"`{where}` must be a string (got {v!r}).")
        elif isinstance(v, numbers.Real) and not isinstance(v, bool | np.bool_) and not math.isfinite(float(v)):
            raise ConfigError(f"`{where}` must be finite (got {v!r}).")
        out[key] = v
    from hybrid_oc.engines import engine_options

    try:
        opts = engine_options(engine, out)
    except ConfigError as exc:
        raise ConfigError(f"engine {engine!r}: {exc}") from None
    except TypeError as exc:  # pragma: no cover - an options class that does not validate
        raise ConfigError(f"engine {engine!r}: bad option: {exc}") from None
    if engine == "sampled":
        Ts = float(getattr(opts, "Ts", 1e-3))
        M = check_grid(horizon, Ts, name="engine.Ts")
        if not math.isclose(M * Ts, horizon, rel_tol=1e-9, abs_tol=1e-12):
            raise ConfigError(
                f"`engine.Ts` must divide the horizon into a whole number of samples "
                f"(got Ts={Ts!r}, horizon={horizon!r})."
            )
        check_sample_memory(M, net.n, net.m, name="engine.Ts")
    return out


def _state_vector(value: Any, n: int, name: str = "x0") -> np.ndarray:
    """``value`` as a finite float vector of ``n`` entries (:func:`hybrid_oc.limits.check_state`)."""
    return check_state(value, n, name)


@dataclass(frozen=True, eq=False)
class Scenario:
    """Everything one run needs: closed loop, initial state, horizon, engine.

    ``engine_options`` are keyword options of the engine's options class
    (:class:`~hybrid_oc.engines.continuous.ContinuousOptions` and friends).
    """

    name: str
    network: Network
    x0: np.ndarray
    command: Command
    coupling: CouplingLaw
    delta: float
    horizon: float
    engine: str = "continuous"
    engine_options: dict = field(default_factory=dict)
    trigger: TriggerRule | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.network, Network):
            raise ConfigError(f"`network` must be a Network (got {type(self.network).__name__}).")
        x0 = _state_vector(self.x0, self.network.n)
        x0.setflags(write=False)
        object.__setattr__(self, "x0", x0)
        for name in ("delta", "horizon"):
            v = getattr(self, name)
            # any real number (Python or numpy scalar: np.float32, np.int64, ...); not a
            # boolean, a string or an array
            if isinstance(v, bool | np.bool_) or not isinstance(v, numbers.Real):
                raise ConfigError(f"`{name}` must be a real number > 0 (got {v!r}).")
            if not (math.isfinite(float(v)) and float(v) > 0):
                raise ConfigError(f"`{name}` must be > 0 and finite (got {v!r}).")
            object.__setattr__(self, name, float(v))
        check_horizon(self.horizon)
        scale = max(1.0, float(np.max(np.abs(x0))), float(self.command.value_bound()))
        if self.delta < 1e-12 * scale:
            raise ConfigError(
                f"`delta` ({self.delta!r}) is below the floating-point resolution of the state "
                f"(must be >= 1e-12 x {scale:g})."
            )
        if not isinstance(self.engine, str) or self.engine not in ENGINES:
            raise ConfigError(f"`engine` must be one of {list(ENGINES)} (got {self.engine!r}).")
        opts = _check_engine_options(self.engine, self.engine_options, self.horizon, self.network)
        object.__setattr__(self, "engine_options", opts)
        if self.trigger is not None:
            object.__setattr__(self, "trigger", trigger_from_dict(self.trigger))

    def automaton(self) -> HybridAutomaton:
        """The hybrid automaton of this scenario."""
        return HybridAutomaton(self.network, self.command, self.coupling, self.delta, self.trigger)

    def with_overrides(self, **overrides: Any) -> Scenario:
        """A copy with options overridden, as the CLI does.

        Keys: ``coupling`` ("setc"/"petc"), ``a`` (SETC weight), any PETC parameter
        (``a_min``, ``a_max``, ``eps``, ``remark4``, ``exclusion``, ...), ``delta``,
        ``horizon``, ``x0``, ``engine``, ``name``, and any engine option. ``None`` values
        are ignored. Unknown keys raise :class:`ConfigError`.
        """
        ov = {k: v for k, v in overrides.items() if v is not None}
        kw: dict[str, Any] = {}
        trig = _trigger_override(self.trigger, self.delta if "delta" not in ov else ov["delta"], ov)
        if trig is not None:
            kw["trigger"] = trig
        for key in ("delta", "horizon", "engine", "name"):
            if key in ov:
                kw[key] = ov.pop(key)
        if "x0" in ov:
            kw["x0"] = _state_vector(ov.pop("x0"), self.network.n)
        law = self.coupling
        kind = ov.pop("coupling", law.kind)
        if not isinstance(kind, str) or kind not in ("setc", "petc"):
            raise ConfigError(f"`coupling` must be 'setc' or 'petc' (got {kind!r}).")
        petc_keys = set(OrchestratedCoupling.__dataclass_fields__) - {"kind", "dynamic"}
        law_kw = {k: ov.pop(k) for k in list(ov) if k in petc_keys or k == "a"}
        if kind == "setc":
            if set(law_kw) - {"a"}:
                raise ConfigError(f"options {sorted(set(law_kw) - {'a'})} do not apply to SETC.")
            a = law_kw.get("a", law.a if isinstance(law, StaticCoupling) else 1.0)
            new_law: CouplingLaw = StaticCoupling(a)
        else:
            if "a" in law_kw:
                raise ConfigError("option `a` applies to SETC only; use `a_min`/`a_max` for PETC.")
            base = law.to_dict() if isinstance(law, OrchestratedCoupling) else {}
            base.pop("kind", None)
            base.update(law_kw)
            new_law = OrchestratedCoupling(**base)
        kw["coupling"] = new_law
        if ov:
            engine = kw.get("engine", self.engine)
            if isinstance(engine, str) and engine in ENGINES:
                from dataclasses import fields

                from hybrid_oc.engines import get_engine

                allowed = {f.name for f in fields(get_engine(engine)[1])}
                unknown = sorted(set(ov) - allowed)
                if unknown:
                    raise ConfigError(
                        f"unknown option(s) {unknown}: not a scenario, coupling or {engine!r} engine option "
                        f"(scenario: delta, horizon, x0, engine, name, coupling, a, {', '.join(sorted(petc_keys))}; "
                        f"engine {engine!r}: {', '.join(sorted(allowed))})."
                    )
            options = dict(self.engine_options)
            options.update(ov)
            kw["engine_options"] = options
        return replace(self, **kw)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (0-based node indices)."""
        return {
            "name": self.name,
            "network": self.network.to_dict(),
            "x0": self.x0.tolist(),
            "command": self.command.to_dict(),
            "coupling": self.coupling.to_dict(),
            "delta": self.delta,
            "horizon": self.horizon,
            "engine": self.engine,
            "engine_options": dict(self.engine_options),
            "trigger": None if self.trigger is None else self.trigger.to_dict(),
        }


# --------------------------------------------------------------------------- the paper
def _example1(name: str, law: CouplingLaw) -> Scenario:
    return Scenario(
        name=name,
        network=Network(4, [(0, 1), (1, 2), (2, 3)], leaders=(0,)),
        x0=np.array([0.5, -0.3, 0.8, -0.9]),
        command=FilteredSquareWave(period=20.0, tau=0.25),
        coupling=law,
        delta=0.05,
        horizon=40.0,
    )


def _example2(name: str, law: CouplingLaw) -> Scenario:
    return Scenario(
        name=name,
        network=Network(6, [(0, 1), (1, 2), (1, 3), (2, 4), (3, 4), (4, 5)], leaders=(0,)),
        x0=np.array([0.9, -0.6, 0.2, -0.8, 0.4, -0.1]),
        command=FilteredSquareWave(period=20.0, tau=0.25),
        coupling=law,
        delta=0.01,
        horizon=40.0,
    )


def _petc(a_min: float, a_max: float, eps: float) -> OrchestratedCoupling:
    return OrchestratedCoupling(a_min=a_min, a_max=a_max, eps=eps)


#: Table 1 configurations in the paper's column order, with the paper's numbers.
TABLE1: dict[str, dict[str, float]] = {
    "ex1-setc-a1": {"rmse": 0.4998, "effort": 0.2215, "events": 303},
    "ex1-petc-0.2-3": {"rmse": 0.3751, "effort": 0.2064, "events": 290},
    "ex1-setc-a5": {"rmse": 0.2265, "effort": 0.5540, "events": 687},
    "ex1-petc-0.3-18": {"rmse": 0.2314, "effort": 0.2459, "events": 337},
}
#: Table 2 configurations in the paper's column order, with the paper's numbers.
TABLE2: dict[str, dict[str, float]] = {
    "ex2-setc-a1": {"rmse": 0.6037, "effort": 0.2515, "events": 1854},
    "ex2-setc-a7": {"rmse": 0.2393, "effort": 0.5649, "events": 3552},
    "ex2-petc-0.3-18": {"rmse": 0.2254, "effort": 0.3092, "events": 2126},
}

_BUILDERS = {
    "example1": lambda: _example1("example1", _petc(0.2, 3.0, 0.08)),
    "ex1-setc-a1": lambda: _example1("ex1-setc-a1", StaticCoupling(1.0)),
    "ex1-petc-0.2-3": lambda: _example1("ex1-petc-0.2-3", _petc(0.2, 3.0, 0.08)),
    "ex1-setc-a5": lambda: _example1("ex1-setc-a5", StaticCoupling(5.0)),
    "ex1-petc-0.3-18": lambda: _example1("ex1-petc-0.3-18", _petc(0.3, 18.0, 0.08)),
    "example2": lambda: _example2("example2", _petc(0.3, 18.0, 0.02)),
    "ex2-setc-a1": lambda: _example2("ex2-setc-a1", StaticCoupling(1.0)),
    "ex2-setc-a7": lambda: _example2("ex2-setc-a7", StaticCoupling(7.0)),
    "ex2-petc-0.3-18": lambda: _example2("ex2-petc-0.3-18", _petc(0.3, 18.0, 0.02)),
}
SCENARIOS: tuple[str, ...] = tuple(_BUILDERS)


def get_scenario(name: str) -> Scenario:
    """A named scenario (see the module docstring for the list)."""
    if name not in _BUILDERS:
        raise ConfigError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}.")
    return _BUILDERS[name]()


# --------------------------------------------------------------------------- files
_TOP_KEYS = {"name", "delta", "horizon", "x0", "network", "command", "coupling", "engine", "trigger"}

#: Override keys of the broadcast rule (``Scenario.with_overrides``, the CLI, sweeps):
#: ``trigger`` names the kind, the others are that kind's parameters.
TRIGGER_KEYS = ("trigger", "c0", "c1", "alpha", "sigma", "floor", "theta", "beta", "delta_eta", "eta0")


def _trigger_override(current: Any, delta: float, ov: dict[str, Any]) -> TriggerRule | None:
    """The rule that the trigger keys of ``ov`` (removed from it) select, or ``None``."""
    keys = {k: ov.pop(k) for k in TRIGGER_KEYS if k in ov}
    if not keys:
        return None
    kind = keys.pop("trigger", None)
    base = current.to_dict() if current is not None else {"kind": "constant", "delta": delta}
    if kind is None:
        kind = base["kind"]
    if isinstance(kind, dict):
        spec = dict(kind)
    elif not isinstance(kind, str) or kind not in TRIGGER_KINDS:
        raise ConfigError(f"`trigger` must be one of {sorted(TRIGGER_KINDS)} (got {kind!r}).")
    else:
        spec = dict(base) if base.get("kind") == kind else {"kind": kind}
        if kind == "constant":
            spec.setdefault("delta", delta)
    if spec.get("kind") == "dynamic":
        sub = {k: keys.pop(k) for k in ("sigma", "floor", "c0", "c1", "alpha") if k in keys}
        if sub:
            b = dict(spec.get("base") or {"kind": "relative"})
            b.update(sub)
            spec["base"] = b
    spec.update(keys)
    return trigger_from_dict(spec, where="trigger")


def scenario_from_dict(data: dict[str, Any], *, source: str = "scenario") -> Scenario:
    """Build a scenario from the parsed TOML structure; errors name the field."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: the top level must be a table.")
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ScenarioError(f"{source}: unknown field(s) {sorted(unknown)}; allowed: {sorted(_TOP_KEYS)}.")
    for req in ("network", "x0"):
        if req not in data:
            raise ScenarioError(f"{source}: missing required field `{req}`.")
    net = data["network"]
    if not isinstance(net, dict):
        raise ScenarioError(f"{source}: `network` must be a table.")
    bad = set(net) - {"edges", "leaders", "one_based", "n"}
    if bad:
        raise ScenarioError(f"{source}: unknown field(s) in `network`: {sorted(bad)}.")
    for req in ("edges", "leaders"):
        if req not in net:
            raise ScenarioError(f"{source}: missing required field `network.{req}`.")
    one_based = net.get("one_based", False)
    if not isinstance(one_based, bool):
        raise ScenarioError(f"{source}: `network.one_based` must be true or false (got {one_based!r}).")
    shift = 1 if one_based else 0
    try:
        for key in ("edges", "leaders"):
            try:
                raw = np.asarray(net[key])
            except (ValueError, TypeError):
                raise ScenarioError(
                    f"{source}: `network.{key}` must be a list of integer node labels (got {net[key]!r:.200})."
                ) from None
            if raw.size and (raw.dtype.kind not in "iu"):
                raise ScenarioError(
                    f"{source}: `network.{key}` must hold integer node labels (got {net[key]!r:.200})."
                )
        edges = np.asarray(net["edges"], dtype=np.int64) - shift
        if edges.size == 0:
            raise ScenarioError(
                f"{source}: `network.edges` must hold at least one edge (got {net['edges']!r})."
            )
        if edges.ndim != 2 or (edges.size and edges.shape[1] != 2):
            raise ScenarioError(
                f"{source}: `network.edges` must be a list of [i, j] pairs (got shape {edges.shape})."
            )
        if len(edges) > MAX_EDGES:
            raise ScenarioError(
                f"{source}: `network.edges` holds {len(edges)} edges, more than the limit of {MAX_EDGES} "
                "(hybrid_oc.network.MAX_EDGES)."
            )
        leaders = tuple(int(v) - shift for v in np.atleast_1d(net["leaders"]))
        x0_raw = data["x0"]
        x0_len = (
            len(x0_raw)
            if isinstance(x0_raw, list | tuple) or (isinstance(x0_raw, np.ndarray) and x0_raw.ndim == 1)
            else None
        )
        if "n" in net:
            n = integer("network.n", net["n"], minimum=2, maximum=MAX_NODES)
            origin = "`network.n`"
        else:
            n = int(edges.max()) + 1
            if n > MAX_NODES:
                raise ConfigError(
                    f"`network.edges` names node {n - 1 + shift}: more than the limit of {MAX_NODES} nodes "
                    "(hybrid_oc.network.MAX_NODES)."
                )
            origin = f"`network.edges`, whose largest node label is {n - 1 + shift}"
        if x0_len is not None and x0_len != n:
            # nodes beyond the edges' labels would be in no edge: say the lengths disagree
            # rather than that the graph is not connected
            extra = ""
            if x0_len > n and "n" not in net:
                labels = list(range(n + shift, min(x0_len, n + 10) + shift))
                extra = (
                    f", or add edges for node(s) {labels}{'...' if x0_len > n + 10 else ''}"
                    " (a node in no edge would leave the graph not connected)"
                )
            raise ScenarioError(
                f"{source}: `x0` has {x0_len} entries for a network of {n} nodes (from {origin}); "
                f"give one initial state per node{extra}."
            )
        # labels checked as written (with one_based the Network sees them shifted by one)
        lo_label, hi_label = shift, n - 1 + shift
        out_edge = np.flatnonzero(((edges < 0) | (edges >= n)).any(axis=1))
        if out_edge.size:
            raise ScenarioError(
                f"{source}: `network.edges` has a node label out of range {lo_label}..{hi_label}"
                f"{' (one_based = true)' if one_based else ''}: edge {(edges[out_edge[0]] + shift).tolist()}."
            )
        out_lead = [v + shift for v in leaders if not 0 <= v < n]
        if out_lead:
            raise ScenarioError(
                f"{source}: `network.leaders` has a node label out of range {lo_label}..{hi_label}"
                f"{' (one_based = true)' if one_based else ''}: {out_lead[0]}."
            )
        x0 = _state_vector(x0_raw, n)
        network = Network(n, edges, leaders)
    except ScenarioError:
        raise
    except ConfigError as exc:
        msg = str(exc)
        field = "" if msg.startswith(("`network.", "`x0`")) else "field `network`: "
        raise ScenarioError(f"{source}: {field}{msg}") from None
    except (ValueError, TypeError, OverflowError) as exc:
        raise ScenarioError(f"{source}: field `network`/`x0`: {exc}") from None
    try:
        command = command_from_dict(data.get("command", {"kind": "filtered_square_wave"}))
        cp = data.get("coupling", {"kind": "petc"})
        if isinstance(cp, dict) and not isinstance(cp.get("kind"), str):
            raise ConfigError(f"`coupling.kind` must be 'setc' or 'petc' (got {cp.get('kind')!r}).")
        coupling = coupling_from_dict(cp)
        eng = data.get("engine", {})
        if isinstance(eng, str):  # `engine = "exact"` is short for [engine] kind = "exact"
            eng = {"kind": eng}
        if not isinstance(eng, dict):
            raise ConfigError(
                f"`engine` must be a table ([engine] kind = ...) or an engine name (got {eng!r})."
            )
        eng = dict(eng)
        engine = eng.pop("kind", "continuous")
        trigger = data.get("trigger")
        if trigger is not None:
            trigger = trigger_from_dict(trigger, where="trigger")
        name = data.get("name", source)
        if not isinstance(name, str):
            raise ConfigError(f"`name` must be a string (got {name!r}).")
        return Scenario(
            name=name,
            network=network,
            x0=x0,
            command=command,
            coupling=coupling,
            delta=data.get("delta", 0.05),
            horizon=data.get("horizon", 40.0),
            engine=engine,
            engine_options=eng,
            trigger=trigger,
        )
    except ConfigError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


def read_text_file(path: Path, *, what: str, error: type[ConfigError] = ConfigError) -> str:
    """The UTF-8 text of ``path``; unreadable and non-UTF-8 files raise ``error`` naming the
    file, and so do files that are not regular (a FIFO or a device would block or never end)."""
    if path.exists() and not path.is_file():
        kind = "a directory" if path.is_dir() else "not a regular file (a pipe, socket or device)"
        raise error(f"{what} {str(path)!r} is {kind}.")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise error(f"cannot read {what} {str(path)!r}: {exc.strerror or exc}.") from None
    if data[:4] == b"PK\x03\x04":
        raise error(
            f"{what} {str(path)!r} is a zip/.npz archive, not TOML text"
            " (an arc file goes to `hybrid-oc verify ARC.npz`)."
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(
            f"{what} {str(path)!r} is not UTF-8 text (byte {data[exc.start]:#04x} at offset {exc.start}); "
            "save it as UTF-8."
        ) from None
    return text.removeprefix("\ufeff")


def load_scenario(path: str | Path) -> Scenario:
    """Read a TOML scenario file (format in the module docstring)."""
    path = Path(path)
    text = read_text_file(path, what="scenario file", error=ScenarioError)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    data.setdefault("name", path.stem)
    return scenario_from_dict(data, source=str(path))


def resolve(name_or_file: str | Path | Scenario) -> Scenario:
    """A :class:`Scenario` from itself, a known name, or a TOML file path."""
    if isinstance(name_or_file, Scenario):
        return name_or_file
    s = str(name_or_file)
    if s in _BUILDERS:
        return get_scenario(s)
    if Path(s).suffix == ".toml" or Path(s).exists():
        return load_scenario(s)
    raise ConfigError(f"unknown scenario {s!r}: not a known name ({', '.join(SCENARIOS)}) nor a file.")
