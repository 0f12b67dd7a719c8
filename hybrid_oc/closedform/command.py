"""The command as an exponential polynomial around any time (exact engine)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hybrid_oc.command import Constant, FilteredSquareWave, half_period_index
from hybrid_oc.errors import ConfigError
from hybrid_oc.expoly import Basis, product_keys
from hybrid_oc.limits import check_switches

__all__ = ["CommandExpansion"]


class CommandExpansion:
    """The command as an exponential polynomial around any ``t0``: ``c = C . basis(t - t0)``."""

    def __init__(self, cmd: Any, horizon: float) -> None:
        #: whether ``c`` moves (a filtered square wave) or is a constant level
        self.moving = isinstance(cmd, FilteredSquareWave)
        if isinstance(cmd, FilteredSquareWave):
            mu = 1.0 / cmd.tau
            self.keys = [(0.0, 0), (mu, 0), (mu, 1), (mu, 2)]
            self.mu = mu
            check_switches(cmd, horizon, engine="exact")
            self.switches = [float(v) for v in cmd.switching_times(0.0, horizon)]
        elif isinstance(cmd, Constant):
            self.keys = [(0.0, 0)]
            self.switches = []
        else:
            raise ConfigError(
                f"the exact engine needs a closed-form command (FilteredSquareWave or Constant); "
                f"got {type(cmd).__name__}. Use engine='continuous' for this command."
            )
        self.cmd = cmd
        self.basis = Basis(self.keys)
        self._starts: dict[int, tuple[float, np.ndarray]] = {}

    def coef(self, t0: float) -> tuple[np.ndarray, float]:
        """``(C, t_end)``: ``c(t) = C . basis(t - t0)`` on ``[t0, t_end)``."""
        cmd = self.cmd
        if isinstance(cmd, Constant):
            return np.array([cmd.level]), math.inf
        # filter deviations at the start of the half period (public closed form, cached),
        # propagated to t0 by the same closed form
        k = half_period_index(t0, cmd.half)
        if k not in self._starts:
            s_k, z_k, _tau, _ = cmd.local_expansion(k * cmd.half)
            self._starts[k] = (s_k, z_k)
        s, zk = self._starts[k]
        r = (t0 - k * cmd.half) / cmd.tau
        e = math.exp(-r)
        z = (zk[0] * e, (zk[1] + zk[0] * r) * e, (zk[2] + zk[1] * r + zk[0] * r * r / 2) * e)
        t_end = (k + 1) * cmd.half
        mu = self.mu
        C = np.zeros(4)
        C[self.basis.index[(0.0, 0)]] = s
        C[self.basis.index[(mu, 0)]] = z[2]
        C[self.basis.index[(mu, 1)]] = z[1] * mu
        C[self.basis.index[(mu, 2)]] = z[0] * mu * mu / 2
        return C, t_end

    def _start_coefs(self, starts: np.ndarray) -> np.ndarray:
        """``C`` of :meth:`coef` at every start of a half period (``starts[0] = 0`` and the
        switching times), shape ``(len(starts), nb)``: the filter deviations at the starts
        in one vectorised pass (``r = 0`` there, so they are the deviations themselves)."""
        if not self.moving:
            return np.array([self.coef(float(t0))[0] for t0 in starts], dtype=float).reshape(starts.size, -1)
        s, z, _ = self.cmd.local_expansions(starts)
        mu = self.mu
        C = np.zeros((starts.size, 4))
        idx = self.basis.index
        C[:, idx[(0.0, 0)]] = s
        C[:, idx[(mu, 0)]] = z[:, 2]
        C[:, idx[(mu, 1)]] = z[:, 1] * mu
        C[:, idx[(mu, 2)]] = z[:, 0] * mu * mu / 2
        return C

    def cumulative(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(int_0^t c, int_0^t c^2)`` at times ``t`` in closed form (vectorised over the
        half periods: a run of 10^6 command switches takes well under a second)."""
        t = np.asarray(t, dtype=float)
        starts = np.array([0.0, *self.switches])
        if t.size:  # only the half periods up to the last time asked for
            starts = starts[: max(1, int(np.searchsorted(starts, float(t.max()), side="right")))]
        nodes_ = np.append(starts, np.inf)
        b = self.basis
        sq_keys, sq_map = product_keys(b.keys, b.keys)
        sqb = Basis(sq_keys)
        W1 = self._start_coefs(starts)
        W2 = np.einsum("ki,kj->kij", W1, W1).reshape(starts.size, b.nb * b.nb) @ sq_map
        S = np.diff(starts)
        c1 = np.zeros(starts.size + 1)
        c2 = np.zeros(starts.size + 1)
        if S.size:  # the integrals over the whole half periods before each start
            np.cumsum(np.einsum("kb,kb->k", W1[:-1], b.integrals(S)), out=c1[1 : starts.size])
            np.cumsum(np.einsum("kb,kb->k", W2[:-1], sqb.integrals(S)), out=c2[1 : starts.size])
        from hybrid_oc.closedform.kernels import basis_integral_sums  # numba: imported on use

        k = np.clip(np.searchsorted(nodes_, t, side="right") - 1, 0, starts.size - 1)
        W2 = np.ascontiguousarray(W2)
        flat = np.ascontiguousarray(t.reshape(-1))
        kf = np.ascontiguousarray(k.reshape(-1), dtype=np.int64)
        out1, out2 = basis_integral_sums(
            flat - starts[kf], kf, c1, W1, b.lam, b.pw.astype(np.int64), b.fact,
            c2, W2, sqb.lam, sqb.pw.astype(np.int64), sqb.fact,
        )  # fmt: skip
        return out1.reshape(t.shape), out2.reshape(t.shape)
