"""Own process pools that stop when told to, and SIGTERM handled like Ctrl-C.

``concurrent.futures.ProcessPoolExecutor.shutdown`` waits for the runs in flight, even
with ``cancel_futures=True``, and a pool whose parent is killed leaves its workers
blocked forever. :class:`OwnPool` knows its workers (each reports its pid when it
starts) and :meth:`OwnPool.stop` terminates them, and no other process. Its workers ignore SIGINT: Ctrl-C reaches
the whole process group, and only the parent decides what an interruption means (it
keeps the rows written so far and stops the pool).

:func:`terminate_as_interrupt` turns SIGTERM (``kill``, ``timeout``, a batch scheduler)
into :class:`Terminated`, a :class:`KeyboardInterrupt`, so that a sweep or an ensemble
ends the same way as on Ctrl-C: the pool stopped, the results so far on disk, exit code
``128 + signal``.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable, Iterator
from typing import Any

__all__ = ["OwnPool", "Terminated", "interrupt_exit_code", "interrupt_in", "max_local_workers", "terminate_as_interrupt"]


def max_local_workers() -> int:
    """The most processes an own pool may start: 8 per core, at least 16. Each worker
    holds an interpreter with numpy and scipy (about 60 MB); more workers than cores only
    add memory, and a pool of 10^5 would exhaust it."""
    return max(16, 8 * (os.cpu_count() or 1))


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the main thread is (see :func:`terminate_as_interrupt`)."""

    signum = int(signal.SIGTERM)


def interrupt_exit_code(exc: BaseException) -> int:
    """130 for Ctrl-C, 143 for SIGTERM."""
    return 128 + (exc.signum if isinstance(exc, Terminated) else int(signal.SIGINT))


def interrupt_in(exc: BaseException | None) -> KeyboardInterrupt | None:
    """The interrupt behind ``exc``: a signal handled while compiled (numba) code returns
    reaches Python as ``SystemError(... returned a result with an exception set)`` whose
    cause or context is the handler's exception."""
    seen = 0
    while exc is not None and seen < 8:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        exc, seen = exc.__cause__ or exc.__context__, seen + 1
    return None


def _raise_terminated(signum: int, frame: Any) -> None:
    raise Terminated()


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Terminated` in the main thread (no-op
    elsewhere: signal handlers can only be set there)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _worker_init(pids: Any) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    pids.put(os.getpid())  # the pool's parent terminates exactly these on stop()


class OwnPool:
    """A :class:`~concurrent.futures.ProcessPoolExecutor` of ``workers`` processes that
    can be stopped at once (:meth:`stop`). Each worker reports its pid when it starts, so
    that :meth:`stop` terminates the pool's own workers and nothing else."""

    def __init__(self, workers: int) -> None:
        if not 1 <= workers <= max_local_workers():
            raise ValueError(f"a pool of {workers} workers (1..{max_local_workers()})")  # callers validate first
        self.pids = multiprocessing.SimpleQueue()
        self.pool = cf.ProcessPoolExecutor(max_workers=workers, initializer=_worker_init, initargs=(self.pids,))

    def submit(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> cf.Future:
        return self.pool.submit(fn, *args, **kwargs)

    def close(self) -> None:
        """Wait for the runs submitted and shut the pool down."""
        self.pool.shutdown(wait=True)

    def stop(self) -> None:
        """Drop the queued runs and terminate the workers now (the runs in flight are lost)."""
        self.pool.shutdown(wait=False, cancel_futures=True)
        pids = set()
        while not self.pids.empty():
            pids.add(self.pids.get())
        mine = [c for c in multiprocessing.active_children() if c.pid in pids]
        for child in mine:
            child.terminate()
        for child in mine:
            child.join(5.0)

    def __enter__(self) -> OwnPool:
        return self

    def __exit__(self, exc_type: Any, *rest: Any) -> None:
        if exc_type is None:
            self.close()
        else:
            self.stop()
