"""The paper's performance metrics (Section numerical_examples), grid and exact versions.

Grid versions, on ``t_k = k Ts``, ``k = 0..M-1``, ``M = round(T / Ts)``:

* ``RMSE = (1/n) sum_i sqrt((1/M) sum_k (xs_i(t_k) - c(t_k))^2)``
* ``E = (1/M) sum_k sum_i u_i(t_k)^2``
* total events in ``[0, T)``, per node, and peak ``|u|``.

``peak_u_dense`` is ``max |u|`` on a 4x finer grid plus both one-sided limits at every
jump (an estimate of ``sup |u|``).

Exact versions replace the sample means by time averages over ``[0, T]``
(``(1/T) integral``); they do not depend on the grid.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

__all__ = ["Metrics", "exact_from_integrals", "grid"]


@dataclass(frozen=True)
class Metrics:
    """Metrics of one run (floats and ints, JSON-ready through :meth:`to_dict`)."""

    rmse: float
    effort: float
    events: int
    peak_u: float
    events_per_node: tuple[int, ...]
    rmse_exact: float
    effort_exact: float
    peak_u_dense: float
    Ts: float
    horizon: float

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["events_per_node"] = list(self.events_per_node)
        return d

    def format_row(self) -> str:
        return (
            f"RMSE {self.rmse:.4f}  E {self.effort:.4f}  events {self.events:5d}  "
            f"peak|u| {self.peak_u:.3f}  (exact: RMSE {self.rmse_exact:.4f}, "
            f"E {self.effort_exact:.4f})"
        )


def exact_from_integrals(sq_err: np.ndarray, effort_integral: float, horizon: float) -> tuple[float, float]:
    """``(RMSE_exact, E_exact)`` from ``int (xs_i - c)^2 dt`` (shape (n,)) and ``int |u|^2 dt``."""
    rmse = float(np.mean(np.sqrt(np.maximum(sq_err, 0.0) / horizon)))
    return rmse, float(effort_integral / horizon)


def grid(horizon: float, Ts: float) -> np.ndarray:
    """The paper's sample grid ``t_k = k Ts``, ``k = 0..M-1``, ``M = round(T / Ts)``."""
    M = int(round(horizon / Ts))
    if not math.isclose(M * Ts, horizon, rel_tol=1e-9, abs_tol=1e-12):
        M = int(math.floor(horizon / Ts))
    return np.arange(M) * Ts
