"""The closed-loop matrix ``F(G) = L + K D`` for the analysis (eq. ``error_dynamics``).

``F`` and its rate are built in :mod:`hybrid_oc.closed_loop` (re-exported here);
this module adds the validation of hand-built matrices.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hybrid_oc.closed_loop import (
    check_weights,
    closed_loop_dense,
    closed_loop_rate_dense,
    closed_loop_sparse,
)
from hybrid_oc.errors import ConfigError

__all__ = [
    "check_weights",
    "closed_loop_dense",
    "closed_loop_rate_dense",
    "closed_loop_sparse",
    "matrix_from_dense",
]


def matrix_from_dense(F: Any, *, name: str = "F") -> np.ndarray:
    """Validate a hand-built square matrix (e.g. a graph without leader, which
    :class:`~hybrid_oc.network.Network` refuses); returns a float copy, shape (n, n).

    Examples
    --------
    >>> matrix_from_dense([[1, -1], [-1, 1]])
    array([[ 1., -1.],
           [-1.,  1.]])
    >>> matrix_from_dense([[1, 2, 3]])
    Traceback (most recent call last):
    ...
    hybrid_oc.errors.ConfigError: `F` must be a square matrix (got shape (1, 3)).
    """
    A = np.array(F, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] < 1:
        raise ConfigError(f"`{name}` must be a square matrix (got shape {A.shape}).")
    if not np.all(np.isfinite(A)):
        raise ConfigError(f"`{name}` must be finite.")
    return A
