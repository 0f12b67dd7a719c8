"""The exact engine's post-processing: the squared-error pass and the adopted event table."""

from __future__ import annotations

import numpy as np
import pytest

from hybrid_oc.closedform.kernels import squared_error_sums
from hybrid_oc.result import EventTable


def _reference(t, i, xv, c1, c2, x0, c1_0, c2_0, c1_T, c2_T, T):
    """Segments per node by sorting (the numpy formulation the pass replaced)."""
    n = x0.size
    order = np.lexsort((t, i))
    t, i, xv, c1, c2 = t[order], i[order], xv[order], c1[order], c2[order]
    first = np.ones(t.size, dtype=bool)
    first[1:] = i[1:] != i[:-1]
    t0 = np.where(first, 0.0, np.roll(t, 1))
    c1a = np.where(first, c1_0, np.roll(c1, 1))
    c2a = np.where(first, c2_0, np.roll(c2, 1))
    val = np.where(first, x0[i], np.roll(xv, 1))
    last_t, last_v = np.zeros(n), x0.copy()
    last_c1, last_c2 = np.full(n, c1_0), np.full(n, c2_0)
    last_t[i], last_v[i], last_c1[i], last_c2[i] = t, xv, c1, c2
    t0 = np.concatenate([t0, last_t])
    t1 = np.concatenate([t, np.full(n, T)])
    c1a, c2a = np.concatenate([c1a, last_c1]), np.concatenate([c2a, last_c2])
    c1b, c2b = np.concatenate([c1, np.full(n, c1_T)]), np.concatenate([c2, np.full(n, c2_T)])
    val = np.concatenate([val, last_v])
    node = np.concatenate([i, np.arange(n)])
    seg = val * val * (t1 - t0) - 2 * val * (c1b - c1a) + (c2b - c2a)
    return np.bincount(node, weights=seg, minlength=n)


@pytest.mark.parametrize("seed", range(6))
def test_squared_error_pass_equals_the_sorted_formulation(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 40))
    K = int(rng.integers(0, 400))
    T = 10.0
    t = np.sort(rng.uniform(0.0, T, K))
    if K > 3:
        t[1] = t[2]  # a tie
    i = rng.integers(0, n, K).astype(np.int64)
    xv = rng.normal(size=K)
    c1 = np.cumsum(rng.uniform(0, 1, K))  # any values: the pass only takes differences
    c2 = np.cumsum(rng.uniform(0, 1, K))
    x0 = rng.normal(size=n)
    args = (t, i, xv, c1, c2, x0, 0.0, 0.0, float(c1[-1] + 1) if K else 1.0, float(c2[-1] + 1) if K else 1.0, T)
    got = squared_error_sums(*args)
    np.testing.assert_array_equal(got, _reference(*args))  # the same sums in the same order


def test_squared_error_of_one_node_by_hand() -> None:
    # c = 0: int (xs)^2 = 1^2 * 2 + 3^2 * (5 - 2)
    got = squared_error_sums(
        np.array([2.0]), np.array([0]), np.array([3.0]), np.array([0.0]), np.array([0.0]),
        np.array([1.0]), 0.0, 0.0, 0.0, 0.0, 5.0,
    )  # fmt: skip
    assert got.tolist() == [2.0 + 27.0]


def test_adopted_table_owns_its_columns_read_only() -> None:
    cols = [np.arange(3.0), np.arange(3), np.ones(3, np.int64), np.zeros(3), np.ones(3)]
    table = EventTable.adopt(*cols)
    assert table.time is cols[0]  # no copy
    with pytest.raises(ValueError):
        table.time[0] = 1.0
    assert table.internal is None and len(table) == 3
    # a view, a foreign dtype or unequal lengths: copied as from_lists does
    base = np.arange(6.0)
    other = EventTable.adopt(base[:3], np.arange(3, dtype=np.int32), np.ones(3, np.int64), np.zeros(3), np.ones(3))
    assert not np.shares_memory(other.time, base) and other.node.dtype == np.int64
    base[0] = 99.0
    assert other.time[0] == 0.0
    # unequal lengths are not adopted either
    short = [np.arange(3.0), np.arange(2), np.ones(3, np.int64), np.zeros(3), np.ones(3)]
    assert EventTable.adopt(*short).time is not short[0]
