"""The anchor logs (hybrid_oc.closedform.history): records sorted by item, then in the
order they were recorded, whatever the chunks they came in."""

import numpy as np
import pytest

from hybrid_oc.closedform.history import AnchorLog


def _reference(chunks, count):
    item = np.concatenate([c[0] for c in chunks])
    time = np.concatenate([c[1] for c in chunks])
    rows = np.concatenate([c[2] for c in chunks])
    order = np.argsort(item, kind="stable")
    return item[order], time[order], rows[order], np.searchsorted(item[order], np.arange(count + 1))


def test_arrays_sort_chunks_stably_and_keep_every_record():
    rng = np.random.default_rng(7)
    count, width = 13, 4
    log, chunks, t0 = AnchorLog(count, width), [], 0.0
    for q in range(40):
        k = int(rng.integers(0, 30))
        item = rng.integers(0, count, k).astype(np.int64)
        time = t0 + np.sort(rng.uniform(0, 1, k))
        t0 += 1.0
        rows = rng.normal(size=(k, width))
        chunks.append((item, time, rows))
        if q % 2:
            log.record(item, time, rows)
        else:  # handed over: the log keeps these arrays
            log.append_owned(item.copy(), time.copy(), rows.copy())
    assert len(log) == sum(c[0].size for c in chunks)
    got = log.arrays()
    for a, b in zip(got, _reference(chunks, count), strict=True):
        np.testing.assert_array_equal(a, b)
    # frozen: a second call gives the same arrays, and records added later are kept
    assert all(x is y for x, y in zip(log.arrays(), got, strict=True))
    extra = (np.array([3, 0], np.int64), np.array([t0, t0]), rng.normal(size=(2, width)))
    log.record(*extra)
    for a, b in zip(log.arrays(), _reference([*chunks, extra], count), strict=True):
        np.testing.assert_array_equal(a, b)


def test_empty_log():
    log = AnchorLog(3, 2)
    item, time, rows, offsets = log.arrays()
    assert item.size == time.size == 0 and rows.shape == (0, 2)
    np.testing.assert_array_equal(offsets, np.zeros(4, np.int64))


def test_many_small_chunks_and_blocks():
    """More records than one block of the sort, in chunks of one to three records."""
    from hybrid_oc.closedform import history

    rng = np.random.default_rng(3)
    log, chunks = AnchorLog(50, 3), []
    t0, total = 0.0, 0
    while total < 2 * history._BLOCK_ROWS + 17:
        k = int(rng.integers(1, 4))
        c = (rng.integers(0, 50, k).astype(np.int64), np.full(k, t0), rng.normal(size=(k, 3)))
        t0 += 1.0
        total += k
        chunks.append(c)
        log.record(*c)
    for a, b in zip(log.arrays(), _reference(chunks, 50), strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_failed_sort_keeps_every_record():
    log = AnchorLog(4, 2)
    log.record(np.array([1, 0]), np.array([0.0, 0.0]), np.ones((2, 2)))
    log.append_owned(np.array([2], np.int64), np.array([1.0]), np.ones((1, 3)))  # a bad width
    try:
        log.arrays()
    except ValueError:
        pass
    else:  # pragma: no cover
        raise AssertionError("a row of the wrong width was accepted")
    assert len(log) == 3


@pytest.mark.parametrize("seed", range(6))
def test_compiled_lookup_at_sorted_times_is_the_per_item_search(seed):
    """AnchorLog.lookup at sorted times (one compiled forward scan per item) against a
    binary search per item, with records at equal times and queries on record times."""
    from hybrid_oc.closedform.history import AnchorLog

    rng = np.random.default_rng(seed)
    count = int(rng.integers(2, 40))
    log = AnchorLog(count, 2)
    log.record(np.arange(count), 0.0, np.zeros((count, 2)))  # every item has a record at 0
    t_rec = np.sort(np.round(rng.uniform(0, 5, 300), 1))  # in time order; rounded: many equal times
    for tr in t_rec:
        items = rng.choice(count, int(rng.integers(1, 4)), replace=False)
        log.record(items, tr, rng.standard_normal((items.size, 2)))
    q = np.sort(np.concatenate([rng.uniform(-1, 6, 200), t_rec[::7]]))
    items = rng.permutation(count)[: max(2, count // 2)]
    got = log.lookup(q, items)
    _, time, _, off = log.arrays()
    for j, i in enumerate(items):
        k = np.searchsorted(time[off[i] : off[i + 1]], q, side="right") - 1
        np.testing.assert_array_equal(got[:, j], off[i] + np.maximum(k, 0))
    # unsorted times take the per-item search, with the same answer per time
    perm = rng.permutation(q.size)
    np.testing.assert_array_equal(log.lookup(q[perm], items), got[perm])
    # one (time, item) pair at a time, in any order
    pk, pj = rng.integers(0, q.size, 500), rng.integers(0, items.size, 500)
    np.testing.assert_array_equal(log.lookup_pairs(q[pk], items[pj]), got[pk, pj])
