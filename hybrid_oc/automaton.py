"""The closed loop as a hybrid automaton: state layout, flow map, guards, jump map.

State layout
------------
Continuous state ``y``, one flat float vector of length ``n + 3 m``::

    y = [ x (n) | a (m) | theta (m) | gamma (m) ]

with directed edges in the network's CSR order. ``a`` holds the *weight states*; the
*effective* weights used by the control law also apply the algebraic rules of Remarks 3
and 4 (:meth:`HybridAutomaton.weights`). For a static law (SETC) ``a``, ``theta`` and
``gamma`` are constant (zero rate).

Discrete state: :class:`hybrid_oc.coupling.DiscreteState` (``xs``, ``phi``, exclusions,
recording ``R``, active ``A``, gamma targets), constant between broadcasts.

Flow map (paper labels)
-----------------------
* ``node_dynamics``: ``x_i' = u_i``;
* ``control_signal``: ``u_i = -sum_j a_ij ((xs_i - xs_j) + k_i (xs_i - c(t)))``;
* ``aij_dynamics``: ``a_ij' = -zeta1 (a_ij - theta_ij)``;
* ``thetaij_dynamics`` / ``edge_weight_dynamics``:
  ``theta_ij' = -zeta2 (theta_ij - rho_ij)``, ``rho_ij = gamma_ij a_max`` if ``A_i``
  else ``a_min``;
* ``gamma_update_rule``: ``gamma_ij' = -psi (gamma_ij - target_ij)``.

Guard (``outer_event_rule``): node ``i`` jumps when ``g_i = |x_i - xs_i| - delta``
reaches 0 from below. Jump map: :func:`hybrid_oc.coupling.apply_broadcasts`.

All maps are array code over the directed-edge arrays: ``O(n + m)`` per call, no Python
loop over nodes or edges, no dense ``n x n`` matrix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hybrid_oc.command import Command
from hybrid_oc.coupling import (
    CouplingLaw,
    DiscreteState,
    EdgeRoles,
    apply_broadcasts,
    initial_discrete_state,
)
from hybrid_oc.errors import ConfigError
from hybrid_oc.network import Network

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
        Broadcast threshold of ``outer_event_rule``.
    """

    network: Network
    command: Command
    law: CouplingLaw
    delta: float
    roles: EdgeRoles = field(init=False, repr=False)

    def __post_init__(self) -> None:
        try:
            d = float(self.delta)
        except (TypeError, ValueError):
            raise ConfigError(f"`delta` must be a real number (got {self.delta!r}).") from None
        if not (math.isfinite(d) and d > 0):
            raise ConfigError(f"`delta` must be > 0 and finite (got {self.delta!r}).")
        object.__setattr__(self, "delta", d)
        object.__setattr__(self, "roles", EdgeRoles.build(self.network, self.law))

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
    def initial_state(self, x0: Any) -> tuple[np.ndarray, DiscreteState]:
        """``(y0, discrete0)``: ``a = theta = a0``, ``gamma = gamma_high``, ``xs = x0``."""
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (self.n,):
            raise ConfigError(f"`x0` must have shape ({self.n},) (got shape {x0.shape}).")
        if not np.all(np.isfinite(x0)):
            bad = int(np.flatnonzero(~np.isfinite(x0))[0])
            raise ConfigError(f"`x0` must be finite (got x0[{bad}] = {x0[bad]!r}).")
        y0 = np.empty(self.size)
        x, a, th, ga = self.split(y0)
        x[:] = x0
        a[:] = self.law.initial_weight()
        th[:] = self.law.initial_weight()
        ga[:] = getattr(self.law, "gamma_high", 1.0)
        return y0, initial_discrete_state(self.network, self.law, self.delta, x0)

    # ------------------------------------------------------------------ flow map
    def weights(self, y: np.ndarray) -> np.ndarray:
        """Effective directed weights ``a_ij`` (Remarks 3 and 4 applied), shape (..., m)."""
        return self.roles.effective(self.split(y)[1])

    def control(self, t: Any, y: np.ndarray, disc: DiscreteState) -> np.ndarray:
        """``control_signal``: ``u(t)``, shape (..., n) for ``y`` of shape (..., n + 3m)."""
        net = self.network
        a = self.weights(y)
        xs = disc.xs
        c = np.asarray(self.command.value(t), dtype=float)
        rel = (xs[net.src] - xs[net.dst]) * a
        deg = net.row_sum(a)
        return -(net.row_sum(rel) + net.k * deg * (xs - c[..., None] if c.ndim else xs - c))

    def weight_state_rates(
        self, y: np.ndarray, disc: DiscreteState
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rates ``(a', theta', gamma')`` of the weight states (``aij_dynamics`` ...)."""
        _, a, th, ga = self.split(y)
        law = self.law
        if not law.dynamic:
            z = np.zeros_like(a)
            return z, z, z
        act = disc.active[self.network.src]
        rho = np.where(act, ga * law.a_max, law.a_min)
        target = np.where(disc.low, law.gamma_low, law.gamma_high)
        dyn = self.roles.dynamic
        da = np.where(dyn, -law.zeta1 * (a - th), 0.0)
        dth = np.where(dyn, -law.zeta2 * (th - rho), 0.0)
        dga = np.where(dyn, -law.psi * (ga - target), 0.0)
        return da, dth, dga

    def flow(self, t: float, y: np.ndarray, disc: DiscreteState) -> np.ndarray:
        """Right-hand side ``y' = f(t, y; discrete)`` (1-D ``y``)."""
        dy = np.empty_like(y)
        n, m = self.n, self.m
        dy[:n] = self.control(t, y, disc)
        da, dth, dga = self.weight_state_rates(y, disc)
        dy[n : n + m] = da
        dy[n + m : n + 2 * m] = dth
        dy[n + 2 * m :] = dga
        return dy

    def weight_rates(self, y: np.ndarray, disc: DiscreteState) -> np.ndarray:
        """Closed-form ``d/dt`` of the effective weights (for ``F'(t)``), shape (..., m)."""
        da, _, _ = self.weight_state_rates(y, disc)
        return self.roles.effective_rates(self.split(y)[1], da)

    # ------------------------------------------------------------------ guards and jumps
    def guard(self, y: np.ndarray, disc: DiscreteState) -> np.ndarray:
        """``outer_event_rule`` guard ``g_i = |x_i - xs_i| - delta`` (event at ``g_i = 0``)."""
        return np.abs(self.split(y)[0] - disc.xs) - self.delta

    def jump(
        self, y: np.ndarray, disc: DiscreteState, nodes: np.ndarray, *, in_place: bool = False
    ) -> DiscreteState:
        """Jump map for the broadcasting ``nodes``; the continuous state is unchanged."""
        x = self.split(y)[0]
        return apply_broadcasts(self.network, self.law, self.delta, disc, nodes, x[nodes], in_place=in_place)

    def weight_upper_bound(self, y: np.ndarray, disc: DiscreteState) -> np.ndarray:
        """Per-edge bound on the effective weights until the next jump, shape (m,).

        Between jumps the targets are constant and the cascade ``gamma -> theta -> a``
        is a chain of first-order lags (a positive system), so each state stays below
        the largest of its own value and its upstream values:
        ``a <= max(a, theta, rho_max)`` with ``rho_max = a_max max(gamma, target)``
        while active and ``a_min`` otherwise.
        """
        _, a, th, ga = self.split(y)
        law = self.law
        if not law.dynamic:
            return self.roles.effective(a)
        act = disc.active[self.network.src]
        target = np.where(disc.low, law.gamma_low, law.gamma_high)
        rho_max = np.where(act, law.a_max * np.maximum(ga, target), law.a_min)
        return self.roles.effective(np.maximum(np.maximum(a, th), rho_max))

    def speed_bound(self, disc: DiscreteState, y: np.ndarray | None = None) -> np.ndarray:
        """Bound ``U_i >= |x_i'|`` valid until the next jump.

        ``|u_i| <= sum_j w_ij (|xs_i - xs_j| + k_i (|xs_i| + sup|c|))`` with ``w`` the
        weight box's upper end, or :meth:`weight_upper_bound` when the state ``y`` is
        given.
        """
        net = self.network
        w = self.law.weight_box()[1] if y is None else self.weight_upper_bound(y, disc)
        cb = self.command.value_bound()
        diff = np.abs(disc.xs[net.src] - disc.xs[net.dst]) + net.k[net.src] * (np.abs(disc.xs[net.src]) + cb)
        return net.row_sum(w * diff)
