"""Checkpoints of the closed forms, in order.

The exact engine re-anchors a node's closed form (``x_i`` at the anchor and the
coefficients of ``u_i``) or an edge's (the coefficients of ``gamma``, ``theta``, ``a``)
whenever a jump, a kink or a command switch changes it. :class:`AnchorLog` keeps each
node record, and an edge's record where its filter's mode or target changed (a
re-anchoring that keeps them restates the same closed form at a later anchor), so an exact arc is evaluated at any sorted times by looking up, per node
or edge, the record in force (``O(records + points)``, no replay of the jump map): the
record anchored at ``t_a <= t`` that came last (right-continuous at jumps).
"""

from __future__ import annotations

import numpy as np

__all__ = ["NODE_U", "NODE_X", "AnchorLog"]

#: Columns of a node record's row: ``x_i`` at the anchor, then the coefficients of ``u_i``
#: on the machine's ``u`` basis (an edge record's row holds the coefficients of
#: ``gamma``, ``theta``, ``a`` on the weight basis, in blocks of its length).
NODE_X, NODE_U = 0, 1

#: Records moved at a time when a log is sorted (:meth:`AnchorLog.arrays`).
_BLOCK_ROWS = 1 << 16


class AnchorLog:
    """Records ``(item, anchor time, row)`` appended in time order.

    Parameters
    ----------
    count : int
        Number of items (nodes or edges).
    width : int
        Length of a record's row.
    """

    def __init__(self, count: int, width: int) -> None:
        self.count = int(count)
        self.width = int(width)
        self._items: list[np.ndarray] = []
        self._times: list[np.ndarray] = []
        self._rows: list[np.ndarray] = []
        self._frozen: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    def record(self, items: np.ndarray, times: np.ndarray | float, rows: np.ndarray) -> None:
        items = np.asarray(items, dtype=np.int64)
        if items.size == 0:
            return
        self._items.append(items.copy())
        self._times.append(np.broadcast_to(np.asarray(times, dtype=float), items.shape).copy())
        self._rows.append(np.array(rows, dtype=float, copy=True).reshape(items.size, self.width))
        self._frozen = None

    def append_owned(self, items: np.ndarray, times: np.ndarray, rows: np.ndarray) -> None:
        """:meth:`record` without the copies: the caller hands the arrays over (int64
        items, float times and rows of shape (len(items), width), in time order)."""
        if items.size == 0:
            return
        self._items.append(items)
        self._times.append(times)
        self._rows.append(rows)
        self._frozen = None

    def __len__(self) -> int:
        return int(sum(a.size for a in self._items))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(item, time, rows, offsets)`` sorted by item, then in record order."""
        if self._frozen is None:
            item = np.concatenate(self._items) if self._items else np.empty(0, np.int64)
            order = np.argsort(item, kind="stable")
            item = item[order]
            pos = np.empty_like(order)
            pos[order] = np.arange(order.size)
            del order
            # the records go to their sorted places a block of chunks at a time: the chunks
            # and the sorted log are held, not also a concatenation of the whole log (the
            # chunks stay until the end: an error midway loses nothing)
            time = np.empty(item.size)
            rows = np.empty((item.size, self.width))
            lo, tb, rb, size = 0, [], [], 0
            for k, (tc, rc) in enumerate(zip(self._times, self._rows, strict=True)):
                tb.append(tc)
                rb.append(rc)
                size += tc.size
                if size >= _BLOCK_ROWS or k == len(self._rows) - 1:
                    at = pos[lo : lo + size]
                    time[at] = np.concatenate(tb) if len(tb) > 1 else tb[0]
                    rows[at] = np.concatenate(rb) if len(rb) > 1 else rb[0]
                    lo, tb, rb, size = lo + size, [], [], 0
            offsets = np.searchsorted(item, np.arange(self.count + 1))
            self._items, self._times, self._rows = [item], [time], [rows]
            self._frozen = (item, time, rows, offsets)
        return self._frozen

    def lookup(self, t: np.ndarray, items: np.ndarray | None = None) -> np.ndarray:
        """Record index in force at each time for each item: shape (len(t), len(items))."""
        _, time, _, offsets = self.arrays()
        items = np.arange(self.count) if items is None else np.asarray(items, dtype=np.int64)
        out = np.empty((t.size, items.size), dtype=np.int64)
        t = np.asarray(t, dtype=float)
        if items.size > 1 and bool(np.all(t[1:] >= t[:-1])):
            from hybrid_oc.closedform.log_kernels import lookup_sorted  # numba: imported on use

            lookup_sorted(time, offsets, np.ascontiguousarray(items), np.ascontiguousarray(t), out)
            return out
        for q, i in enumerate(items.tolist()):
            lo, hi = offsets[i], offsets[i + 1]
            k = np.searchsorted(time[lo:hi], t, side="right") - 1
            out[:, q] = lo + np.maximum(k, 0)
        return out

    def lookup_pairs(self, t: np.ndarray, items: np.ndarray) -> np.ndarray:
        """Record index in force at ``t[p]`` for item ``items[p]``: shape (len(t),)."""
        from hybrid_oc.closedform.log_kernels import lookup_pairs  # numba: imported on use

        _, time, _, offsets = self.arrays()
        out = np.empty(np.size(t), dtype=np.int64)
        lookup_pairs(time, offsets, np.ascontiguousarray(items, dtype=np.int64),
                     np.ascontiguousarray(t, dtype=float), out)  # fmt: skip
        return out

    def to_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        item, time, rows, _ = self.arrays()
        return {f"{prefix}_item": item, f"{prefix}_time": time, f"{prefix}_rows": rows}

    @classmethod
    def from_arrays(cls, count: int, arrs: dict[str, np.ndarray], prefix: str) -> AnchorLog:
        rows = np.asarray(arrs[f"{prefix}_rows"], dtype=float)
        log = cls(count, rows.shape[1] if rows.ndim == 2 else 0)
        log.record(arrs[f"{prefix}_item"], arrs[f"{prefix}_time"], rows)
        return log
