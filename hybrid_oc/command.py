"""Commands ``c(t)`` for the leaders (paper Assumption 1: ``c`` is C^1 with bounded C^1 ``c'``).

Every command evaluates ``c`` and ``c'`` in closed form, vectorised over ``t``, and
lists its *switching times* (points where a higher derivative is discontinuous) so that
engines can stop the integrator there instead of detecting them.

The canonical command of the paper's examples (``FilteredSquareWave``) is a square wave
through three identical cascaded first-order lags; docs/model.md states its shape.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hybrid_oc.errors import ConfigError, real_number

__all__ = [
    "CallableCommand",
    "Command",
    "Constant",
    "FilteredSquareWave",
    "Sinusoid",
    "SmoothStep",
    "command_from_dict",
]


def half_period_index(t: Any, half: Any) -> Any:
    """``k >= 0`` with ``k half <= t < (k + 1) half`` (scalar or array ``t``).

    ``floor(t / half)`` alone is not enough: the quotient is rounded, so at a switch
    time ``t = k half`` computed as a product it can give ``k - 1`` (``2.4851685877228897
    / 0.8283895292409633`` is ``2.9999999999999996``), and the command would keep the old
    level from its own switch on. The result is corrected against the products ``k half``
    themselves, in the number type of ``t`` (floats, numpy arrays, ``mpmath`` numbers).
    """
    if isinstance(t, np.ndarray):
        k = np.floor(t / half)
        k = k + ((k + 1) * half <= t) - (k * half > t)
        return np.maximum(k, 0).astype(np.int64)
    k = int(math.floor(t / half))
    if (k + 1) * half <= t:
        k += 1
    elif k * half > t:
        k -= 1
    return max(k, 0)


_finite = real_number

#: Largest accepted magnitude of a command level (``level``, ``amplitude``, ``offset``,
#: ``start_level``, ``end_level``): beyond it squared errors and efforts overflow.
MAX_LEVEL = 1e9
#: Largest accepted ``period`` and ``|t_start|``, ``duration`` [s].
MAX_TIME = 1e12


def _level(name: str, value: Any) -> float:
    return real_number(name, value, max_abs=MAX_LEVEL)


def _duration(name: str, value: Any) -> float:
    return real_number(name, value, positive=True, maximum=MAX_TIME)


class Command:
    """Base class: a command ``c(t)`` with closed-form ``c`` and ``c'``."""

    kind: str = "command"

    def value(self, t: Any) -> np.ndarray:
        """``c(t)``, same shape as ``t``."""
        raise NotImplementedError

    def derivative(self, t: Any) -> np.ndarray:
        """``c'(t)``, same shape as ``t``."""
        raise NotImplementedError

    def switching_times(self, t0: float, t1: float) -> np.ndarray:
        """Times in the open interval ``(t0, t1)`` where the command's law switches."""
        return np.empty(0)

    def switch_count(self, horizon: float) -> float:
        """How many switching times lie in ``(0, horizon)`` (an upper bound, computed
        without listing them: engines refuse horizons with too many, see
        :func:`hybrid_oc.limits.check_switches`)."""
        return 0.0

    def value_bound(self) -> float:
        """``sup_t |c(t)|`` (an upper bound)."""
        raise NotImplementedError

    def segment(self, t0: float) -> Callable[[float], float]:
        """Fast scalar ``t -> c(t)`` valid from ``t0`` up to the next switching time.

        Engines call it once per flow segment; the default wraps :meth:`value`.
        """
        return lambda t: float(self.value(t))

    def derivative_bound(self) -> float:
        """``sup_t |c'(t)|`` (an upper bound)."""
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description that :func:`command_from_dict` reads back."""
        raise NotImplementedError


@dataclass(frozen=True)
class Constant(Command):
    """Constant command ``c(t) = level``."""

    level: float = 0.0
    kind: str = field(default="constant", init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "level", _level("level", self.level))

    def value(self, t: Any) -> np.ndarray:
        return np.full(np.shape(t), self.level)

    def segment(self, t0: float) -> Callable[[float], float]:
        level = self.level
        return lambda t: level

    def expansion(
        self,
        t0: Any,
        *,
        num: Callable[[Any], Any] = float,
        exp: Callable[[Any], Any] = math.exp,
        starts: list | None = None,
    ) -> tuple[dict, Any]:
        """Closed form around ``t0`` in a chosen number type: ``({(0, 0): level}, inf)``.

        Same contract as :meth:`FilteredSquareWave.expansion` (``num`` converts the
        parameters, e.g. exact decimal to ``mpmath``; ``exp`` and ``starts`` are unused).
        """
        return {(num(0.0), 0): num(self.level)}, num(math.inf)

    def derivative(self, t: Any) -> np.ndarray:
        return np.zeros(np.shape(t))

    def value_bound(self) -> float:
        return abs(self.level)

    def derivative_bound(self) -> float:
        return 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "level": self.level}


@dataclass(frozen=True)
class Sinusoid(Command):
    """``c(t) = offset + amplitude * sin(2 pi t / period + phase)``."""

    amplitude: float = 1.0
    period: float = 20.0
    phase: float = 0.0
    offset: float = 0.0
    kind: str = field(default="sinusoid", init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _level("amplitude", self.amplitude))
        object.__setattr__(self, "period", _duration("period", self.period))
        object.__setattr__(self, "phase", _finite("phase", self.phase, max_abs=1e6))
        object.__setattr__(self, "offset", _level("offset", self.offset))

    def value(self, t: Any) -> np.ndarray:
        w = 2 * np.pi / self.period
        return self.offset + self.amplitude * np.sin(w * np.asarray(t, float) + self.phase)

    def derivative(self, t: Any) -> np.ndarray:
        w = 2 * np.pi / self.period
        return self.amplitude * w * np.cos(w * np.asarray(t, float) + self.phase)

    def value_bound(self) -> float:
        return abs(self.offset) + abs(self.amplitude)

    def derivative_bound(self) -> float:
        return abs(self.amplitude) * 2 * np.pi / self.period

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "amplitude": self.amplitude,
            "period": self.period,
            "phase": self.phase,
            "offset": self.offset,
        }


@dataclass(frozen=True)
class SmoothStep(Command):
    """Quintic smooth step from ``start_level`` to ``end_level`` over ``[t_start, t_start + duration]``.

    ``c`` is C^2 (``c'`` and ``c''`` vanish at both ends), constant outside the ramp.
    """

    start_level: float = 0.0
    end_level: float = 1.0
    t_start: float = 1.0
    duration: float = 1.0
    kind: str = field(default="smooth_step", init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("start_level", "end_level"):
            object.__setattr__(self, name, _level(name, getattr(self, name)))
        object.__setattr__(self, "t_start", _finite("t_start", self.t_start, max_abs=MAX_TIME))
        object.__setattr__(self, "duration", _duration("duration", self.duration))

    def _s(self, t: Any) -> np.ndarray:
        return np.clip((np.asarray(t, float) - self.t_start) / self.duration, 0.0, 1.0)

    def value(self, t: Any) -> np.ndarray:
        s = self._s(t)
        return self.start_level + (self.end_level - self.start_level) * s**3 * (10 - 15 * s + 6 * s**2)

    def derivative(self, t: Any) -> np.ndarray:
        s = self._s(t)
        return (self.end_level - self.start_level) * 30 * s**2 * (1 - s) ** 2 / self.duration

    def switching_times(self, t0: float, t1: float) -> np.ndarray:
        pts = np.array([self.t_start, self.t_start + self.duration])
        return pts[(pts > t0) & (pts < t1)]

    def switch_count(self, horizon: float) -> float:
        return 2.0

    def value_bound(self) -> float:
        return max(abs(self.start_level), abs(self.end_level))

    def derivative_bound(self) -> float:
        return abs(self.end_level - self.start_level) * 30 / 16 / self.duration

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "start_level": self.start_level,
            "end_level": self.end_level,
            "t_start": self.t_start,
            "duration": self.duration,
        }


@dataclass(frozen=True)
class FilteredSquareWave(Command):
    """Square wave through three identical cascaded first-order lags (docs/model.md, "Command").

    The square wave is ``+amplitude`` on ``[0, P/2)`` and ``-amplitude`` on ``[P/2, P)``,
    repeating; the lags ``y_1' = (s - y_1)/tau``, ``y_2' = (y_1 - y_2)/tau``,
    ``y_3' = (y_2 - y_3)/tau`` start at rest at ``+amplitude``, and ``c = y_3``.
    On each half period ``[t_k, t_{k+1})`` with level ``s_k`` and ``r = (t - t_k)/tau``,
    ``z_j = y_j - s_k`` solve in closed form::

        z1 = z1k e^{-r},  z2 = (z2k + z1k r) e^{-r},  z3 = (z3k + z2k r + z1k r^2/2) e^{-r}

    so ``c = s_k + z3`` and ``c' = (z2 - z3) / tau``, expanded around ``t_k`` (never
    around 0, where ``e^{t/tau}`` would overflow).

    Examples
    --------
    >>> cmd = FilteredSquareWave()
    >>> float(cmd.value(5.0)), round(float(cmd.value(10.0 + 5.0)), 5)
    (1.0, -1.0)
    >>> cmd.switching_times(0.0, 40.0).tolist()
    [10.0, 20.0, 30.0]
    """

    period: float = 20.0
    tau: float = 0.25
    amplitude: float = 1.0
    kind: str = field(default="filtered_square_wave", init=False, repr=False)
    # [filter states at the start of half periods 0, 1, ... (rows; grown by doubling), rows filled]
    _table: list = field(default_factory=list, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "period", _duration("period", self.period))
        object.__setattr__(self, "tau", _duration("tau", self.tau))
        object.__setattr__(self, "amplitude", _level("amplitude", self.amplitude))
        if self.period / self.tau > 1e12:
            raise ConfigError(
                f"`tau` must be at least period * 1e-12 (got tau={self.tau!r}, period={self.period!r})."
            )
        # Filter states at the start of half period 0: at rest at +amplitude.
        self._table[:] = [np.full((64, 3), float(self.amplitude)), 1]

    @property
    def half(self) -> float:
        return self.period / 2.0

    def level(self, k: np.ndarray) -> np.ndarray:
        """Square-wave level of half period ``k``."""
        return np.where(np.asarray(k) % 2 == 0, self.amplitude, -self.amplitude)

    def _states_at(self, k: np.ndarray) -> np.ndarray:
        """Filter states ``y(t_k)`` at the start of half periods ``k`` (shape (..., 3))."""
        k = np.asarray(k, dtype=np.int64)
        kmax = int(k.max()) if k.size else 0
        table, filled = self._table
        if kmax >= filled:  # extend the recursion (amortised O(1) per half period)
            if kmax >= table.shape[0]:
                grown = np.empty((max(2 * table.shape[0], kmax + 1), 3))
                grown[:filled] = table[:filled]
                table = grown
            r = self.half / self.tau
            e = math.exp(-r)
            amp = float(self.amplitude)
            t0, t1, t2 = (float(v) for v in table[filled - 1])
            for kk in range(filled - 1, kmax):
                s = amp if kk % 2 == 0 else -amp  # level(kk)
                z0, z1, z2 = t0 - s, t1 - s, t2 - s
                t0 = z0 * e + s
                t1 = (z1 + z0 * r) * e + s
                t2 = (z2 + z1 * r + z0 * r * r / 2) * e + s
                table[kk + 1] = (t0, t1, t2)
                if kk >= 2 and (t0, t1, t2) == tuple(table[kk - 1]):
                    # the states repeat with the levels' period 2 from here on, bit for
                    # bit (the recursion is deterministic): fill the rest by that period
                    rest = np.arange(kk + 2, kmax + 1)
                    table[rest] = table[kk + (rest - kk) % 2]
                    break
            self._table[:] = [table, kmax + 1]
        return table[k]

    def _local(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(t)):
            raise ConfigError("`t` must be finite for FilteredSquareWave.")
        k = half_period_index(t, self.half)
        y = self._states_at(k)
        s = self.level(k)
        z = y - s[..., None]
        r = (t - k * self.half) / self.tau
        return s, z, r, np.exp(-r)

    def value(self, t: Any) -> np.ndarray:
        s, z, r, e = self._local(t)
        return s + (z[..., 2] + z[..., 1] * r + z[..., 0] * r * r / 2) * e

    def derivative(self, t: Any) -> np.ndarray:
        _, z, r, e = self._local(t)
        z2 = z[..., 1] + z[..., 0] * r
        z3 = z[..., 2] + z[..., 1] * r + z[..., 0] * r * r / 2
        return (z2 - z3) * e / self.tau

    def second_derivative(self, t: Any) -> np.ndarray:
        """``c''(t) = (z1 - 2 z2 + z3) / tau^2`` in closed form."""
        _, z, r, e = self._local(t)
        z1 = z[..., 0]
        z2 = z[..., 1] + z[..., 0] * r
        z3 = z[..., 2] + z[..., 1] * r + z[..., 0] * r * r / 2
        return (z1 - 2 * z2 + z3) * e / self.tau**2

    def switch_count(self, horizon: float) -> float:
        return float(horizon) / self.half

    def switching_times(self, t0: float, t1: float) -> np.ndarray:
        k0 = half_period_index(float(t0), self.half) + 1
        k1 = math.ceil(t1 / self.half)
        ts = np.arange(max(k0, 1), k1) * self.half
        return ts[(ts > t0) & (ts < t1)]

    def local_expansion(self, t0: float) -> tuple[float, np.ndarray, float, float]:
        """Data of the closed form around ``t0`` within its half period.

        Returns ``(s, z, tau, t_end)``: on ``[t0, t_end)`` the command is
        ``c(t) = s + (z[2] + z[1] r + z[0] r^2 / 2) e^{-r}`` with ``r = (t - t0)/tau``,
        where ``z`` are the filter deviations at ``t0`` and ``t_end`` the next switch.
        """
        s, z, t_end = self.local_expansions(np.array([t0]))
        return float(s[0]), z[0], self.tau, float(t_end[0])

    def local_expansions(self, t0: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`local_expansion` at every time of the 1-D array ``t0``: ``(s, z, t_end)``
        with ``z`` of shape ``(len(t0), 3)`` (the same operations, element by element)."""
        t0 = np.asarray(t0, dtype=float)
        s, z, r, e = self._local(t0)
        z1 = z[:, 0] * e
        z2 = (z[:, 1] + z[:, 0] * r) * e
        z3 = (z[:, 2] + z[:, 1] * r + z[:, 0] * r * r / 2) * e
        k = half_period_index(t0, self.half)
        return s.astype(float), np.stack([z1, z2, z3], axis=1), (k + 1) * self.half

    def expansion(
        self,
        t0: Any,
        *,
        num: Callable[[Any], Any] = float,
        exp: Callable[[Any], Any] = math.exp,
        starts: list | None = None,
    ) -> tuple[dict, Any]:
        """The closed form around ``t0`` as an exponential polynomial, in a chosen number type.

        Returns ``(ep, t_end)``: on ``[t0, t_end)`` (``t_end`` the next switch)
        ``c(t) = sum_{(lam, p)} ep[(lam, p)] s^p e^{-lam s}`` with ``s = t - t0``, i.e.
        ``s_k + (z3 + z2 r + z1 r^2 / 2) e^{-r}``, ``r = s / tau``, with keys ``(0, 0)``
        (the level) and ``(1/tau, 0..2)``. ``num`` converts the parameters (``period``,
        ``tau``, ``amplitude``; default ``float``), ``exp`` is the exponential of the
        number type; ``t0`` is given in that type. The filter states at the start of each
        half period are propagated from rest at ``+amplitude`` with the same closed form,
        in that type (nothing of the float path changes). ``starts``, a list the caller
        keeps for one number type, holds those states as they are computed (entry ``k``:
        the start of half period ``k``), so that expansions at increasing times cost
        O(1) each instead of O(k); the values are the same either way.
        """
        half = num(self.period) / 2
        tau = num(self.tau)
        amp = num(self.amplitude)
        k = half_period_index(t0, half)
        rr = half / tau
        ee = exp(-rr)
        if starts is None:
            starts = []
        if not starts:
            starts.append([amp, amp, amp])
        while len(starts) <= k:
            kk = len(starts) - 1
            lev = amp if kk % 2 == 0 else -amp
            z = [v - lev for v in starts[kk]]
            starts.append(
                [
                    z[0] * ee + lev,
                    (z[1] + z[0] * rr) * ee + lev,
                    (z[2] + z[1] * rr + z[0] * rr * rr / 2) * ee + lev,
                ]
            )
        y = starts[k]
        lev = amp if k % 2 == 0 else -amp
        z = [v - lev for v in y]
        r = (t0 - k * half) / tau
        e = exp(-r)
        z1 = z[0] * e
        z2 = (z[1] + z[0] * r) * e
        z3 = (z[2] + z[1] * r + z[0] * r * r / 2) * e
        mu = num(1.0) / tau
        ep = {(num(0.0), 0): lev, (mu, 0): z3, (mu, 1): z2 * mu, (mu, 2): z1 * mu * mu / 2}
        return ep, (k + 1) * half

    def segment(self, t0: float) -> Callable[[float], float]:
        s, z, tau, _ = self.local_expansion(t0)
        z1, z2, z3 = (float(v) for v in z)
        exp = math.exp

        def c(t: float) -> float:
            r = (t - t0) / tau
            return s + (z3 + z2 * r + z1 * r * r / 2) * exp(-r)

        return c

    def value_bound(self) -> float:
        return abs(self.amplitude)

    def derivative_bound(self) -> float:
        # The step response of three lags has peak slope 2 e^{-2} A / tau for a step of 2A
        # from rest; states are never far from rest after P/2 >> tau, so bound by the
        # response to a jump of 2A from rest plus the residual deviation.
        r = self.half / self.tau
        residual = (1 + r + r * r / 2) * math.exp(-r) * 2 * abs(self.amplitude)
        return (2 * abs(self.amplitude) + residual) * 2 * math.exp(-2) / self.tau * 1.0000001

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "period": self.period,
            "tau": self.tau,
            "amplitude": self.amplitude,
        }


class CallableCommand(Command):
    """A user command from two callables ``c(t)`` and ``c'(t)``.

    Parameters
    ----------
    value : callable
        ``c(t)``, vectorised over a NumPy array ``t`` (it is called with arrays).
    derivative : callable
        ``c'(t)``, likewise.
    value_bound, derivative_bound : float
        Bounds on ``sup|c|`` and ``sup|c'|``, used for step-size and Zeno bounds.
    switching_times : sequence of float, optional
        Times where the user's law switches (breakpoints for the integrator).
    """

    kind = "callable"

    def __init__(
        self,
        value: Callable[[np.ndarray], Any],
        derivative: Callable[[np.ndarray], Any],
        *,
        value_bound: float,
        derivative_bound: float,
        switching_times: Any = (),
    ) -> None:
        if not callable(value):
            raise ConfigError(f"`value` must be callable (got {value!r}).")
        if not callable(derivative):
            raise ConfigError(f"`derivative` must be callable (got {derivative!r}).")
        self._c = value
        self._dc = derivative
        self._vb = _finite("value_bound", value_bound)
        self._db = _finite("derivative_bound", derivative_bound)
        if self._vb < 0 or self._db < 0:
            raise ConfigError(
                f"`value_bound` and `derivative_bound` must be >= 0 (got {value_bound!r}, {derivative_bound!r})."
            )
        self._sw = np.sort(np.asarray(switching_times, dtype=float))
        probe = np.array([0.0])
        for name, f in (("value", value), ("derivative", derivative)):
            out = np.asarray(f(probe), dtype=float)
            if out.shape != probe.shape:
                raise ConfigError(
                    f"`{name}` must map an array of times to an array of the same shape "
                    f"(got shape {out.shape} for input shape {probe.shape})."
                )
            if not np.all(np.isfinite(out)):
                raise ConfigError(f"`{name}` is not finite at t = 0 (got {out.tolist()}).")

    def _eval(self, f: Callable, name: str, t: Any) -> np.ndarray:
        tt = np.asarray(t, dtype=float)
        out = np.asarray(f(np.atleast_1d(tt)), dtype=float).reshape(tt.shape)
        if not np.all(np.isfinite(out)):
            bad = np.atleast_1d(tt)[~np.isfinite(np.atleast_1d(out))][0]
            raise ConfigError(f"command `{name}` is not finite at t = {bad!r}.")
        return out

    def value(self, t: Any) -> np.ndarray:
        return self._eval(self._c, "value", t)

    def derivative(self, t: Any) -> np.ndarray:
        return self._eval(self._dc, "derivative", t)

    def switching_times(self, t0: float, t1: float) -> np.ndarray:
        return self._sw[(self._sw > t0) & (self._sw < t1)]

    def switch_count(self, horizon: float) -> float:
        return float(self._sw.size)

    def value_bound(self) -> float:
        return self._vb

    def derivative_bound(self) -> float:
        return self._db

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "repr": repr(self._c)}


_KINDS: dict[str, type] = {
    "filtered_square_wave": FilteredSquareWave,
    "constant": Constant,
    "sinusoid": Sinusoid,
    "smooth_step": SmoothStep,
}


def command_from_dict(spec: dict[str, Any], *, where: str = "command") -> Command:
    """Build a command from a dict such as ``{"kind": "sinusoid", "period": 10}``.

    Unknown kinds and unknown fields raise :class:`ConfigError` naming the field.
    """
    if not isinstance(spec, dict):
        raise ConfigError(f"`{where}` must be a table/dict (got {spec!r}).")
    spec = dict(spec)
    kind = spec.pop("kind", "filtered_square_wave")
    if not isinstance(kind, str) or kind not in _KINDS:
        raise ConfigError(f"`{where}.kind` must be one of {sorted(_KINDS)} (got {kind!r}).")
    cls = _KINDS[kind]
    allowed = {f for f in cls.__dataclass_fields__ if f != "kind" and not f.startswith("_")}
    unknown = set(spec) - allowed
    if unknown:
        raise ConfigError(
            f"`{where}` has unknown field(s) {sorted(unknown)} for kind {kind!r}; allowed: {sorted(allowed)}."
        )
    try:
        return cls(**spec)
    except ConfigError as exc:
        raise ConfigError(f"`{where}`: {exc}") from None
