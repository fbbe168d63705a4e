"""Independent pieces of work on every core, with results in a fixed order (issue 12.4).

:func:`ordered_map` runs ``fn(shared, item)`` for every item in worker processes (standard
library ``multiprocessing``) and returns the results in the items' order, so whatever the
number of workers, the caller merges the same list the same way: the result never depends on
``workers``. ``shared`` (the surface, its dual graph) is sent to each worker once.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

_SHARED: Any = None


def default_workers() -> int:
    """The number of cores this process may run on (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _init(shared: Any) -> None:
    global _SHARED
    _SHARED = shared
    # a worker ends when it is told to; Ctrl-C and SIGTERM are the parent's to handle (it
    # then terminates the workers), not the handlers a forked worker inherited
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # an error of ``fn`` travels back to the parent as its exception; what a worker could
    # still print itself is the pool's own noise when the parent stops it mid-answer
    sys.stderr = open(os.devnull, "w")  # noqa: SIM115 - lives as long as the worker


def _call(fn: Callable, item: Any) -> Any:
    return fn(_SHARED, item)


def ordered_map(fn: Callable[[Any, Any], Any], items: Sequence[Any], workers: int = 1,
                shared: Any = None, on_result: Callable[[Any], None] | None = None,
                fork: bool = False) -> list:
    """``[fn(shared, item) for item in items]``, computed by up to ``workers`` processes.

    ``fn`` must be a module-level function (it is sent to the workers by name); results come
    back in the items' order and ``on_result`` (progress) is called on each in that order.
    One worker, or one item, runs in this process. ``fork``: the workers are forked, so they
    inherit ``shared`` as it is (objects that cannot be pickled, such as OpenCascade shapes).
    Cost: the work, plus a process start and one copy of ``shared`` per worker.
    """
    workers = max(1, min(workers, len(items)))
    out = []
    if workers == 1:
        for item in items:
            out.append(fn(shared, item))
            if on_result is not None:
                on_result(out[-1])
        return out
    ctx = multiprocessing.get_context("fork" if fork else None)
    pool = ctx.Pool(workers, initializer=_init, initargs=(shared,))
    try:
        for res in pool.imap(partial(_call, fn), items):
            out.append(res)
            if on_result is not None:
                on_result(res)
    except BaseException:
        pool.terminate()  # interrupted (or failed): stop the workers now, not after their work
        raise
    else:
        pool.close()
    finally:
        pool.join()
    return out


class Background:
    """``fn(shared, item)`` started in one forked worker process (:func:`start`); :meth:`get`
    waits for its result, :meth:`cancel` stops it. Without a second core, or inside a
    daemonic worker (which may not start processes), it runs in this process at :meth:`get`."""

    def __init__(self, fn: Callable, shared: Any, item: Any) -> None:
        self._call = (fn, shared, item)
        self._pool = None
        self._res = None
        if default_workers() >= 2 and not multiprocessing.current_process().daemon:
            ctx = multiprocessing.get_context("fork")
            self._pool = ctx.Pool(1, initializer=_init, initargs=(shared,))
            self._res = self._pool.apply_async(partial(_call, fn), (item,))

    def get(self) -> Any:
        """The result (an error of ``fn`` is raised here)."""
        if self._pool is None:
            fn, shared, item = self._call
            return fn(shared, item)
        try:
            out = self._res.get()
        except BaseException:
            self._pool.terminate()
            raise
        else:
            self._pool.close()
        finally:
            self._pool.join()
        return out

    def cancel(self) -> None:
        """Stop the work (its result is not wanted)."""
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()


def start(fn: Callable[[Any, Any], Any], shared: Any, item: Any) -> Background:
    """:class:`Background` ``fn(shared, item)``, started now in a forked process, so that this
    process does other work meanwhile (the build's checks while it plans the unfolding). Cost:
    one process start."""
    return Background(fn, shared, item)


__all__ = ["Background", "default_workers", "ordered_map", "start"]
