"""Coupling laws: constant weights (SETC) and orchestrated couplings (PETC), with behaviour.

A law is the one place that knows how its edge weights behave. For a discrete state it
answers (every engine, the arc and the analysis ask the law; none of them branches on
the kind of law):

* its **edge roles** (:meth:`CouplingLaw.edge_roles`): which directed weights follow the
  law's own filter and which are algebraic (Remark 3 for leaders, Remark 4 for
  single-neighbour followers), and the effective weights that result
  (:class:`EdgeRoles`);
* its **filter targets** (:meth:`CouplingLaw.targets`) from the recording/active flags
  and the gamma targets of the jump map;
* the **rates** of its filters (:meth:`CouplingLaw.filter_rates`, equations
  ``aij_dynamics``, ``thetaij_dynamics``, ``edge_weight_dynamics`` and
  ``gamma_update_rule``) and their **closed-form solution** between two broadcasts
  (:meth:`CouplingLaw.filter_closed_form`, an exponential polynomial per filter mode);
* its **weight bounds** (:meth:`CouplingLaw.weight_box`,
  :meth:`CouplingLaw.state_upper_bound`) and its **thresholds**
  (:meth:`CouplingLaw.thresholds`: ``delta`` for ``data_recording``, ``eps`` for
  ``inner_triggering`` when the law has an active mode).

The jump map that updates the discrete state lives in :mod:`hybrid_oc.discrete`; the
flow of one inter-jump segment in :mod:`hybrid_oc.flow`. The readings in force (Remark 4
``max``/``mirror``, Remark 2's exclusion, the resolution of algebraic rules that would
read each other) are stated in docs/readings.md.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from hybrid_oc.errors import ConfigError, real_number
from hybrid_oc.expoly import TAYLOR_TOL, Basis, cluster_centres, ep_lag, ep_scale
from hybrid_oc.network import Network

__all__ = [
    "HELD",
    "MAX_PARAMETER",
    "CouplingLaw",
    "EdgeRoles",
    "FilterClosedForm",
    "FilterTargets",
    "OrchestratedCoupling",
    "StaticCoupling",
    "coupling_from_dict",
    "filter_closed_form_parts",
]

#: Filter mode of an edge whose weight state does not move between broadcasts (static
#: weights, algebraic edges): its closed form is the constant anchor state. The other
#: modes are the law's own (``0`` idle, ``1`` active for orchestrated couplings).
HELD = 2


#: Largest weight (``a``, ``a_max``, ``a0``) and filter rate (``zeta1``, ``zeta2``, ``psi``)
#: a law accepts: beyond it the loop's time scales (``1 / (a degree)``, ``1 / zeta``) fall
#: below what double-precision event times over a horizon of seconds can resolve.
MAX_PARAMETER = 1e9


def _positive(name: str, value: Any) -> float:
    v = real_number(name, value, positive=True)
    if v > MAX_PARAMETER:
        raise ConfigError(f"`{name}` must be <= {MAX_PARAMETER:g} (got {value!r}).")
    return v


class FilterTargets(NamedTuple):
    """Per-edge inputs of the weight filters, constant between two broadcasts.

    ``rho = rho_gain * gamma + rho_idle`` is the input of the ``theta`` filter
    (``rho = gamma a_max`` while the source node is active, ``a_min`` otherwise) and
    ``gamma_target`` the input of the ``gamma`` filter (``gamma_low`` or ``gamma_high``).
    """

    rho_gain: np.ndarray
    rho_idle: np.ndarray
    gamma_target: np.ndarray


@dataclass(frozen=True, eq=False)
class FilterClosedForm:
    """Closed-form solution of a law's filters between two broadcasts.

    ``(gamma, theta, a)(s) = forms[mode, var] . inputs`` evaluated on ``basis`` at the
    time ``s`` since the anchor: ``forms`` has shape ``(3 modes, 3 variables, 5 inputs,
    nb)``, the variables are ``(gamma, theta, a)`` and the inputs, per edge,
    ``(gamma(0), theta(0), a(0), gamma_target, a_min)``. Mode :data:`HELD` keeps the
    anchor state; the other modes are the law's own.
    """

    basis: Basis
    forms: np.ndarray
    input_map: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        forms = np.asarray(self.forms, dtype=float)
        forms.setflags(write=False)
        object.__setattr__(self, "forms", forms)
        # inputs -> (mode, variable, basis) in one matrix product
        imap = np.ascontiguousarray(forms.transpose(2, 0, 1, 3).reshape(5, -1))
        imap.setflags(write=False)
        object.__setattr__(self, "input_map", imap)

    @property
    def slowest_rate(self) -> float:
        """Smallest decay rate of the basis (``inf`` when nothing decays)."""
        b = self.basis
        return float(b.lam[b.pos].min()) if b.pos.any() else math.inf

    def coefficients(self, inputs: np.ndarray, modes: np.ndarray) -> np.ndarray:
        """Coefficients ``(E, 3 variables, nb)`` for per-edge ``inputs`` (E, 5) and ``modes`` (E,)."""
        E = inputs.shape[0]
        return (inputs @ self.input_map).reshape(E, 3, 3, -1)[np.arange(E), modes]


def filter_closed_form_parts(
    rates: tuple[float, float, float] | None,
    a_max: Any,
    eye: Any = None,
    num: Callable[[Any], Any] = float,
    tol: float = TAYLOR_TOL,
) -> dict[int, tuple[dict, dict, dict]]:
    """Per-mode closed form of the cascade ``gamma -> theta -> a`` as exponential polynomials.

    Solves ``gamma_update_rule``, ``thetaij_dynamics`` and ``aij_dynamics`` between two
    broadcasts (constant targets) lag by lag with :func:`hybrid_oc.expoly.ep_lag`.

    Parameters
    ----------
    rates : (zeta1, zeta2, psi) or None
        Filter rates; ``None`` for a law whose weights do not move (only :data:`HELD`).
    a_max : number
        Active ceiling (``rho = gamma a_max`` while the source node is active).
    eye : sequence of 5 vectors, optional
        The inputs ``(gamma(0), theta(0), a(0), gamma_target, a_min)`` as vectors; the
        coefficients are linear combinations of them. Default ``numpy.eye(5)`` (float).
        An object array of ``mpmath`` numbers gives the closed form in that number type.
    num : callable, optional
        Converts ``rates``, ``a_max`` and the zero rate of the constant terms to the
        number type (default ``float``).
    tol : float, optional
        Rates that are distinct but within :data:`hybrid_oc.expoly.NEAR_RATE_GAP` of each
        other share one basis, the cluster's first rate, as series whose truncation error
        is below ``tol`` relative (:func:`hybrid_oc.expoly.ep_lag`): the float default
        ``1e-17`` is below rounding; an exact number type passes a ``tol`` below its own
        precision; ``tol = 0`` keeps the distinct formula.

    Returns
    -------
    dict
        ``{mode: (gamma, theta, a)}``, each an EP dict ``{(lam, p): coefficient vector}``.
    """
    g0, th0, a0, gt, amin = np.eye(5) if eye is None else eye
    zero = num(0.0)
    parts = {}
    if rates is not None:
        z1, z2, psi = (num(r) for r in rates)
        amax = num(a_max)
        # close but distinct rates share one basis, centred on the first of them in the
        # cascade (an empty map for equal or clearly distinct rates, or tol = 0)
        centre = cluster_centres((psi, z2, z1)) if tol > 0 else {}
        gam = ep_lag(psi, g0, {(zero, 0): psi * gt}, centre=centre.get(psi), tol=tol)
        for mode in (0, 1):
            rho = ep_scale(gam, amax) if mode else {(zero, 0): amin}
            th = ep_lag(z2, th0, ep_scale(rho, z2), centre=centre.get(z2), tol=tol)
            a = ep_lag(z1, a0, ep_scale(th, z1), centre=centre.get(z1), tol=tol)
            parts[mode] = (gam, th, a)
    parts[HELD] = ({(zero, 0): g0}, {(zero, 0): th0}, {(zero, 0): a0})
    return parts


def _closed_form(rates: tuple[float, float, float] | None, a_max: float) -> FilterClosedForm:
    """Solve the cascade ``gamma -> theta -> a`` symbolically (``rates = (zeta1, zeta2, psi)``)."""
    parts = filter_closed_form_parts(rates, a_max)
    keys = sorted({k for f in parts.values() for part in f for k in part})
    basis = Basis(keys)
    forms = np.zeros((3, 3, 5, basis.nb))
    for mode, variables in parts.items():
        for v, part in enumerate(variables):
            for key, c in part.items():
                forms[mode, v, :, basis.index[key]] = c
    return FilterClosedForm(basis, forms)


class CouplingLaw(abc.ABC):
    """Base class of the edge-weight laws: the behaviour every engine calls.

    Weight *states* ``(a, theta, gamma)`` are per directed edge in CSR order; the
    *effective* weights apply :class:`EdgeRoles`.
    """

    kind: str = "law"

    # ---------------------------------------------------------------- parameters
    @abc.abstractmethod
    def weight_box(self) -> tuple[float, float]:
        """``(lo, hi)``: every directed weight stays in ``[lo, hi]`` for all time."""

    @abc.abstractmethod
    def initial_weight(self) -> float:
        """``a_ij(0) = theta_ij(0)``."""

    @abc.abstractmethod
    def initial_gamma(self) -> float:
        """``gamma_ij(0)``."""

    @abc.abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready parameters, read back by :func:`coupling_from_dict`."""

    @abc.abstractmethod
    def label(self) -> str:
        """Short human-readable name."""

    @abc.abstractmethod
    def thresholds(self, delta: float) -> dict[str, float]:
        """The thresholds the discrete logic compares broadcast differences with.

        ``{"delta": delta}`` (``data_recording``) and, for a law with an active mode,
        ``"eps"`` (``inner_triggering``).
        """

    @property
    def exclusion(self) -> bool:
        """Whether Remark 2's exclusion from the count comparison is in force."""
        return False

    # ---------------------------------------------------------------- behaviour
    @abc.abstractmethod
    def edge_roles(self, network: Network) -> EdgeRoles:
        """Which directed weights are the law's own states and which are algebraic."""

    @abc.abstractmethod
    def targets(self, active_src: np.ndarray, low: np.ndarray) -> FilterTargets:
        """Filter inputs per edge from the source's active flag and the gamma targets."""

    @abc.abstractmethod
    def filter_rates(
        self,
        a: np.ndarray,
        theta: np.ndarray,
        gamma: np.ndarray,
        targets: FilterTargets,
        own: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rates ``(a', theta', gamma')`` of the weight states (zero where ``own`` is 0)."""

    @abc.abstractmethod
    def state_upper_bound(
        self, a: np.ndarray, theta: np.ndarray, gamma: np.ndarray, targets: FilterTargets
    ) -> np.ndarray:
        """Per-edge bound on the weight state ``a`` until the next broadcast."""

    @abc.abstractmethod
    def fastest_rate(self) -> float:
        """Largest filter rate (0 for constant weights): the stiffness of the flow."""

    @abc.abstractmethod
    def filter_closed_form(self) -> FilterClosedForm:
        """Closed form of the filters between broadcasts (exact engine, evaluation)."""

    def filter_modes(self, own: np.ndarray, active_src: np.ndarray) -> np.ndarray:
        """Per-edge filter mode (index into :attr:`FilterClosedForm.forms`)."""
        return np.full(own.shape, HELD, dtype=np.int64)

    def filter_closed_form_parts(
        self, eye: Any = None, num: Callable[[Any], Any] = float, tol: float = TAYLOR_TOL
    ) -> dict:
        """Per-mode EP dicts of the filters' closed form in a chosen number type.

        See :func:`filter_closed_form_parts`; :meth:`filter_closed_form` is the float
        version of the same construction. A law without moving filters has only
        :data:`HELD`.
        """
        return filter_closed_form_parts(None, 0.0, eye, num, tol)

    def filter_inputs(self, anchor: np.ndarray, low: np.ndarray, *, num: Callable[[Any], Any] | None = None) -> np.ndarray:
        """Per-edge inputs ``(gamma0, theta0, a0, gamma_target, a_min)`` of the closed form.

        With ``num`` (a number constructor, e.g. exact decimal to ``mpmath``), the result
        is an object array: ``anchor`` is taken as given and the law's parameters are
        converted by ``num``.
        """
        if num is not None:
            inp = np.empty((anchor.shape[0], 5), dtype=object)
            inp[:, :3] = anchor
            inp[:, 3] = num(1.0)
            inp[:, 4] = num(0.0)
            return inp
        inp = np.empty((anchor.shape[0], 5))
        inp[:, :3] = anchor
        inp[:, 3] = 1.0
        inp[:, 4] = 0.0
        return inp


@dataclass(frozen=True)
class StaticCoupling(CouplingLaw):
    """Standard ETC (SETC): every directed weight is the constant ``a``.

    The same automaton and engines run it: the weight states have zero rate and every
    edge is :data:`HELD`. ``data_recording`` and the broadcast counts are still
    evaluated and reported; the law has no active mode (no ``eps``), so no node is ever
    active, and the counts do not act on the weights.
    """

    a: float = 1.0
    kind: str = field(default="setc", init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _positive("a", self.a))

    def weight_box(self) -> tuple[float, float]:
        return (self.a, self.a)

    def initial_weight(self) -> float:
        return self.a

    def initial_gamma(self) -> float:
        return 1.0

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "setc", "a": self.a}

    def label(self) -> str:
        return f"SETC a={self.a:g}"

    def thresholds(self, delta: float) -> dict[str, float]:
        return {"delta": float(delta)}

    def edge_roles(self, network: Network) -> EdgeRoles:
        return EdgeRoles.build(network, remark4=None)

    def targets(self, active_src: np.ndarray, low: np.ndarray) -> FilterTargets:
        z = np.zeros(low.shape)
        return FilterTargets(z, z, z)

    def filter_rates(self, a, theta, gamma, targets, own):
        z = np.zeros_like(a)
        return z, z, z

    def state_upper_bound(self, a, theta, gamma, targets):
        return a

    def fastest_rate(self) -> float:
        return 0.0

    def filter_closed_form(self) -> FilterClosedForm:
        return _closed_form(None, 0.0)


@dataclass(frozen=True)
class OrchestratedCoupling(CouplingLaw):
    """Orchestrated couplings (PETC): equations ``aij_dynamics``, ``thetaij_dynamics``,
    ``edge_weight_dynamics`` and ``gamma_update_rule`` with Remarks 2-4.

    Between broadcasts, per directed edge ``i -> j`` following the law:
    ``a' = -zeta1 (a - theta)``, ``theta' = -zeta2 (theta - rho)`` with
    ``rho = gamma a_max`` while node ``i`` is active and ``a_min`` otherwise,
    ``gamma' = -psi (gamma - target)``.

    Parameters
    ----------
    a_min, a_max : float
        Idle weight and active ceiling (``rho = a_min`` idle, ``gamma a_max`` active).
    eps : float
        Threshold of ``inner_triggering`` (node active when a neighbour's broadcast
        differs from its own by more than ``eps``).
    zeta1, zeta2, psi : float
        Filter rates of ``a``, ``theta`` and ``gamma`` (paper: 500 each).
    gamma_low, gamma_high : float
        Targets of ``gamma`` (paper: 0.3 and 1), ``0 < gamma_low < gamma_high``.
    a0 : float
        Initial ``a_ij(0) = theta_ij(0)`` (paper: 1).
    remark4 : {"max", "mirror"}
        Weight of a single-neighbour follower ``i`` with neighbour ``j``:
        ``max_{r in N_j} a_jr`` (default) or ``a_ji``.
    exclusion : bool
        Remark 2's exclusion from the count comparison (default on).

    Examples
    --------
    >>> law = OrchestratedCoupling(a_min=0.2, a_max=3.0, eps=0.08)
    >>> law.weight_box(), law.thresholds(0.05)
    ((0.2, 3.0), {'delta': 0.05, 'eps': 0.08})
    """

    a_min: float = 0.2
    a_max: float = 3.0
    eps: float = 0.08
    zeta1: float = 500.0
    zeta2: float = 500.0
    psi: float = 500.0
    gamma_low: float = 0.3
    gamma_high: float = 1.0
    a0: float = 1.0
    remark4: str = "max"
    exclusion: bool = True
    kind: str = field(default="petc", init=False, repr=False)

    def __post_init__(self) -> None:
        for name in (
            "a_min",
            "a_max",
            "eps",
            "zeta1",
            "zeta2",
            "psi",
            "gamma_low",
            "gamma_high",
            "a0",
        ):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        if not self.gamma_low < self.gamma_high:
            raise ConfigError(
                f"`gamma_low` must be < `gamma_high` (got {self.gamma_low!r} >= {self.gamma_high!r})."
            )
        if self.a_min > self.a_max:
            raise ConfigError(f"`a_min` must be <= `a_max` (got {self.a_min!r} > {self.a_max!r}).")
        if self.remark4 not in ("max", "mirror"):
            raise ConfigError(f"`remark4` must be 'max' or 'mirror' (got {self.remark4!r}).")
        if not isinstance(self.exclusion, bool | np.bool_):
            raise ConfigError(f"`exclusion` must be a bool (got {self.exclusion!r}).")
        object.__setattr__(self, "exclusion", bool(self.exclusion))

    def weight_box(self) -> tuple[float, float]:
        """``(lo, hi)``: the interval every directed weight stays in for all time.

        ``gamma`` starts at ``gamma_high`` and lags towards ``gamma_low`` or
        ``gamma_high`` (``gamma_update_rule``), so it stays in ``[gamma_low, gamma_high]``;
        the input ``rho`` of ``theta`` (``edge_weight_dynamics``) is ``a_min`` (idle) or
        ``gamma a_max`` (active), so it stays in
        ``{a_min} u [gamma_low a_max, gamma_high a_max]``; ``theta`` and ``a`` start at
        ``a0`` and are first-order lags (``thetaij_dynamics``, ``aij_dynamics``), each
        staying in the convex hull of its initial value and the range of its input. Hence

        ``lo = min(a0, a_min, gamma_low a_max)``, ``hi = max(a0, a_min, gamma_high a_max)``.

        Both ends count ``a_min``: with ``gamma_high a_max < a_min`` idle weights settle
        at ``a_min`` above the active range, with ``a_min < gamma_low a_max`` below it.
        The algebraic weights (Remarks 3, 4) copy or take maxima of such weights.
        """
        lo = min(self.a0, self.a_min, self.gamma_low * self.a_max)
        hi = max(self.a0, self.a_min, self.gamma_high * self.a_max)
        return (lo, hi)

    def initial_weight(self) -> float:
        return self.a0

    def initial_gamma(self) -> float:
        return self.gamma_high

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "petc",
            "a_min": self.a_min,
            "a_max": self.a_max,
            "eps": self.eps,
            "zeta1": self.zeta1,
            "zeta2": self.zeta2,
            "psi": self.psi,
            "gamma_low": self.gamma_low,
            "gamma_high": self.gamma_high,
            "a0": self.a0,
            "remark4": self.remark4,
            "exclusion": self.exclusion,
        }

    def label(self) -> str:
        return f"PETC [{self.a_min:g}, {self.a_max:g}]"

    def thresholds(self, delta: float) -> dict[str, float]:
        return {"delta": float(delta), "eps": self.eps}

    def edge_roles(self, network: Network) -> EdgeRoles:
        return EdgeRoles.build(network, remark4=self.remark4)

    def targets(self, active_src: np.ndarray, low: np.ndarray) -> FilterTargets:
        return FilterTargets(
            np.where(active_src, self.a_max, 0.0),
            np.where(active_src, 0.0, self.a_min),
            np.where(low, self.gamma_low, self.gamma_high),
        )

    def filter_rates(self, a, theta, gamma, targets, own):
        rho = targets.rho_gain * gamma + targets.rho_idle
        return (
            own * (-self.zeta1 * (a - theta)),
            own * (-self.zeta2 * (theta - rho)),
            own * (-self.psi * (gamma - targets.gamma_target)),
        )

    def state_upper_bound(self, a, theta, gamma, targets):
        # The cascade gamma -> theta -> a is a chain of first-order lags (a positive
        # system): each state stays below the largest of its own value and its inputs.
        rho_max = targets.rho_gain * np.maximum(gamma, targets.gamma_target) + targets.rho_idle
        return np.maximum(np.maximum(a, theta), rho_max)

    def fastest_rate(self) -> float:
        return max(self.zeta1, self.zeta2, self.psi)

    def filter_closed_form(self) -> FilterClosedForm:
        return _closed_form((self.zeta1, self.zeta2, self.psi), self.a_max)

    def filter_modes(self, own: np.ndarray, active_src: np.ndarray) -> np.ndarray:
        return np.where(own, active_src.astype(np.int64), HELD)

    def filter_closed_form_parts(
        self, eye: Any = None, num: Callable[[Any], Any] = float, tol: float = TAYLOR_TOL
    ) -> dict:
        return filter_closed_form_parts((self.zeta1, self.zeta2, self.psi), self.a_max, eye, num, tol)

    def filter_inputs(self, anchor: np.ndarray, low: np.ndarray, *, num: Callable[[Any], Any] | None = None) -> np.ndarray:
        if num is not None:
            inp = np.empty((anchor.shape[0], 5), dtype=object)
            inp[:, :3] = anchor
            lo, hi = num(self.gamma_low), num(self.gamma_high)
            inp[:, 3] = [lo if v else hi for v in np.asarray(low, dtype=bool).tolist()]
            inp[:, 4] = num(self.a_min)
            return inp
        inp = np.empty((anchor.shape[0], 5))
        inp[:, :3] = anchor
        inp[:, 3] = np.where(low, self.gamma_low, self.gamma_high)
        inp[:, 4] = self.a_min
        return inp


def coupling_from_dict(spec: dict[str, Any], *, where: str = "coupling") -> CouplingLaw:
    """Build a law from ``{"kind": "setc", "a": 5}`` or ``{"kind": "petc", ...}``."""
    if not isinstance(spec, dict):
        raise ConfigError(f"`{where}` must be a table/dict (got {spec!r}).")
    spec = dict(spec)
    kind = spec.pop("kind", None)
    classes = {"setc": StaticCoupling, "petc": OrchestratedCoupling}
    if not isinstance(kind, str) or kind not in classes:
        raise ConfigError(f"`{where}.kind` must be 'setc' or 'petc' (got {kind!r}).")
    cls = classes[kind]
    allowed = {f for f in cls.__dataclass_fields__ if f != "kind"}
    unknown = set(spec) - allowed
    if unknown:
        raise ConfigError(
            f"`{where}` has unknown field(s) {sorted(unknown)} for kind {kind!r}; allowed: {sorted(allowed)}."
        )
    try:
        return cls(**spec)
    except ConfigError as exc:
        raise ConfigError(f"`{where}`: {exc}") from None



# --------------------------------------------------------------------------- edge roles
@dataclass(frozen=True, eq=False)
class EdgeRoles:
    """Which directed weights follow the dynamic law and which are algebraic.

    Resolution (docs/readings.md, "Algebraic weights"):

    * **Remark 3** (``mirror`` role): edge ``i -> j`` with ``i`` a leader and ``j`` not a
      leader has ``a_ij = a_ji``. Two adjacent leaders would define their weights from
      each other, so both of their edges stay dynamic.
    * **Remark 4** (``max`` or ``mirror`` role by ``remark4``): edge ``i -> j`` with ``i`` a
      follower of degree 1 and ``j`` not a leader. If ``j`` is a leader the rule would
      read the leader's algebraic weights (``max``) or ``a_ji`` which Remark 3 defines
      from ``a_ij`` itself (``mirror``), so the edge stays dynamic (a leaf adjacent to a
      leader uses the dynamic law; the leader's edge to it mirrors it).
    * Every other edge is dynamic. Sources of algebraic edges are always dynamic edges.

    For a static law every edge is dynamic (its own, constant, state).
    """

    dynamic: np.ndarray  # (m,) bool
    mirror: np.ndarray  # edge indices e with a_e = a_state[rev[e]]
    maxrule: np.ndarray  # edge indices e with a_e = max over out-edges of dst[e]
    network: Network

    @classmethod
    def build(cls, network: Network, *, remark4: str | None) -> EdgeRoles:
        """Roles on ``network``; ``remark4`` is ``"max"``, ``"mirror"`` or ``None`` (no
        algebraic weights: every edge keeps its own state, as for constant weights)."""
        m = network.m
        if remark4 is None:
            empty = np.empty(0, dtype=np.int64)
            return cls(np.ones(m, dtype=bool), empty, empty, network)
        src, dst = network.src, network.dst
        lead = network.is_leader
        leader_rule = lead[src] & ~lead[dst]
        leaf_rule = ~lead[src] & (network.degree[src] == 1) & ~lead[dst]
        mirror = leader_rule.copy()
        maxrule = np.zeros(m, dtype=bool)
        if remark4 == "mirror":
            mirror |= leaf_rule
        else:
            maxrule |= leaf_rule
        dynamic = ~(mirror | maxrule)
        roles = cls(dynamic, np.flatnonzero(mirror), np.flatnonzero(maxrule), network)
        # Invariant: every algebraic weight reads dynamic weights only.
        assert dynamic[network.rev[roles.mirror]].all()
        return roles

    @property
    def algebraic(self) -> bool:
        """Whether any weight is algebraic (Remarks 3/4)."""
        return bool(self.mirror.size or self.maxrule.size)

    def effective(self, a_state: np.ndarray) -> np.ndarray:
        """Effective weights from the weight states, shape (..., m) -> (..., m).

        Returns ``a_state`` itself when no weight is algebraic.
        """
        if not (self.mirror.size or self.maxrule.size):
            return a_state
        a = np.array(a_state, dtype=float, copy=True)
        if self.mirror.size:
            a[..., self.mirror] = a_state[..., self.network.rev[self.mirror]]
        if self.maxrule.size:
            rowmax = np.maximum.reduceat(a_state, self.network.indptr[:-1], axis=-1)
            a[..., self.maxrule] = rowmax[..., self.network.dst[self.maxrule]]
        return a

    def effective_rates(self, a_state: np.ndarray, a_rate: np.ndarray) -> np.ndarray:
        """``d/dt`` of the effective weights (right derivative at ``max`` kinks).

        ``a_rate`` is the rate of the weight states (zero on non-dynamic edges).
        """
        r = np.array(a_rate, dtype=float, copy=True)
        if self.mirror.size:
            r[..., self.mirror] = a_rate[..., self.network.rev[self.mirror]]
        if self.maxrule.size:
            net = self.network
            starts = net.indptr[:-1]
            rowmax = np.maximum.reduceat(a_state, starts, axis=-1)
            at_max = a_state >= rowmax[..., net.src]
            # Right derivative of a max: the largest rate among the maximisers.
            cand = np.where(at_max, a_rate, -np.inf)
            rowrate = np.maximum.reduceat(cand, starts, axis=-1)
            r[..., self.maxrule] = rowrate[..., net.dst[self.maxrule]]
        return r
