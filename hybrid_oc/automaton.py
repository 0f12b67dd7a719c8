"""The closed loop as a hybrid automaton: state layout, initial state, segments, jumps.

State layout
------------
Continuous state ``y``, one flat float vector of length ``n + 3 m``::

    y = [ x (n) | a (m) | theta (m) | gamma (m) ]

with directed edges in the network's CSR order. ``a`` holds the *weight states*; the
*effective* weights used by the control law also apply the algebraic rules of Remarks 3
and 4 (:meth:`HybridAutomaton.weights`). For a static law (SETC) ``a``, ``theta`` and
``gamma`` have zero rate.

Discrete state: :class:`hybrid_oc.discrete.DiscreteState` (``xs``, ``phi``, exclusions,
recording ``R``, active ``A``, gamma targets), constant between broadcasts.

Flow map: per inter-jump segment, :meth:`HybridAutomaton.segment` hands out one immutable
:class:`hybrid_oc.flow.FlowSegment` (``control_signal``, ``node_dynamics``, the law's
filters and the guard of ``outer_event_rule``). Jump map:
:func:`hybrid_oc.discrete.apply_broadcasts_in_place` (:meth:`HybridAutomaton.jump`).
The model, term by term, is in docs/model.md.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hybrid_oc.command import Command
from hybrid_oc.coupling import CouplingLaw, EdgeRoles
from hybrid_oc.discrete import (
    THRESHOLD_RTOL,
    DiscreteState,
    WorkingDiscreteState,
    apply_broadcasts_in_place,
    initial_discrete_state,
)
from hybrid_oc.errors import ConfigError, real_number
from hybrid_oc.flow import FlowSegment
from hybrid_oc.limits import check_state
from hybrid_oc.network import Network
from hybrid_oc.trigger import ConstantThreshold, TriggerRule, trigger_from_dict

__all__ = ["HybridAutomaton"]


@dataclass(frozen=True, eq=False)
class HybridAutomaton:
    """Closed loop of ``node_dynamics``, ``control_signal`` and the coupling law.

    Parameters
    ----------
    network : Network
        Graph and leaders.
    command : Command
        Leader command ``c(t)``.
    law : CouplingLaw
        :class:`~hybrid_oc.coupling.StaticCoupling` (SETC) or
        :class:`~hybrid_oc.coupling.OrchestratedCoupling` (PETC).
    delta : float
        Broadcast threshold of ``outer_event_rule`` and threshold of ``data_recording``.
    trigger : TriggerRule, optional
        The broadcast rule (:mod:`hybrid_oc.trigger`); default the paper's constant
        threshold ``|x_i - xs_i| >= delta``. The recording/active logic keeps ``delta``
        and ``eps`` whatever the rule.
    """

    network: Network
    command: Command
    law: CouplingLaw
    delta: float
    trigger: TriggerRule | None = None
    roles: EdgeRoles = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.network, Network):
            raise ConfigError(f"`network` must be a Network (got {type(self.network).__name__}).")
        if not isinstance(self.command, Command):
            raise ConfigError(
                f"`command` must be a Command (got {type(self.command).__name__}); wrap a function of t "
                "in hybrid_oc.command.CallableCommand."
            )
        d = real_number("delta", self.delta, positive=True)
        if not isinstance(self.law, CouplingLaw):
            raise ConfigError(f"`law` must be a CouplingLaw (got {type(self.law).__name__}).")
        object.__setattr__(self, "delta", d)
        object.__setattr__(self, "roles", self.law.edge_roles(self.network))
        rule = ConstantThreshold(d) if self.trigger is None else trigger_from_dict(self.trigger)
        object.__setattr__(self, "trigger", rule)

    @property
    def constant_trigger(self) -> bool:
        """Whether the broadcast rule is the paper's ``|x_i - xs_i| >= delta``."""
        return isinstance(self.trigger, ConstantThreshold) and self.trigger.delta == self.delta

    def require_trigger(self, engine: str, kinds: tuple[str, ...] = ("constant",)) -> None:
        """Raise :class:`ConfigError` unless ``engine`` supports this automaton's rule."""
        ok = self.constant_trigger if kinds == ("constant",) else self.trigger.kind in kinds
        if not ok:
            raise ConfigError(
                f"`trigger`: the {engine} engine does not run the rule {self.trigger.label()!r} "
                f"(supported: {', '.join(kinds)}"
                + (" with the automaton's delta" if kinds == ("constant",) else "")
                + ")."
            )

    # ------------------------------------------------------------------ layout
    @property
    def n(self) -> int:
        return self.network.n

    @property
    def m(self) -> int:
        return self.network.m

    @property
    def size(self) -> int:
        """Length of the continuous state ``y``."""
        return self.n + 3 * self.m

    def split(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Views ``(x, a, theta, gamma)`` of a state ``y`` (shape (..., n + 3m))."""
        n, m = self.n, self.m
        return (
            y[..., :n],
            y[..., n : n + m],
            y[..., n + m : n + 2 * m],
            y[..., n + 2 * m : n + 3 * m],
        )

    # ------------------------------------------------------------------ initial state
    def initial_state(self, x0: Any, *, rtol: float = THRESHOLD_RTOL) -> tuple[np.ndarray, DiscreteState]:
        """``(y0, discrete0)``: ``a = theta = a0``, ``gamma = gamma(0)``, ``xs = x0`` (``rtol``:
        the threshold tests' tolerance, :func:`hybrid_oc.discrete.tie_rtol`)."""
        x0 = check_state(x0, self.n)
        y0 = np.empty(self.size)
        x, a, th, ga = self.split(y0)
        x[:] = x0
        a[:] = self.law.initial_weight()
        th[:] = self.law.initial_weight()
        ga[:] = self.law.initial_gamma()
        return y0, initial_discrete_state(self.network, self.law, self.delta, x0, rtol=rtol)

    # ------------------------------------------------------------------ flow
    def weights(self, y: np.ndarray) -> np.ndarray:
        """Effective directed weights ``a_ij`` (Remarks 3 and 4 applied), shape (..., m)."""
        return self.roles.effective(self.split(y)[1])

    def segment(
        self,
        t0: float,
        disc: DiscreteState | WorkingDiscreteState,
        command: Callable[[float], Any] | None = None,
    ) -> FlowSegment:
        """The flow on the segment that starts at ``t0`` with discrete state ``disc``.

        ``command`` evaluates ``c(t)`` on the segment; the default is the command's own
        closed-form piece around ``t0`` (:meth:`~hybrid_oc.command.Command.segment`).
        """
        cmd = self.command.segment(t0) if command is None else command
        return FlowSegment.build(
            self.network, self.law, self.roles, self.delta, t0, disc.xs, disc.active, disc.low, cmd
        )

    # ------------------------------------------------------------------ jumps
    def jump(
        self, disc: WorkingDiscreteState, nodes: np.ndarray, values: np.ndarray, *, rtol: float = THRESHOLD_RTOL
    ) -> None:
        """Jump map for the broadcasting ``nodes`` with states ``values``, in place (``rtol``:
        the threshold tests' tolerance, :func:`hybrid_oc.discrete.tie_rtol`)."""
        apply_broadcasts_in_place(self.network, self.law, self.delta, disc, nodes, values, rtol=rtol)
