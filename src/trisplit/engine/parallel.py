"""How the engine uses more than one thread: a lock for the parallel kernels, a worker.

numba's ``parallel=True`` kernels share one pool of threads per process.
Its built-in pool (the ``workqueue`` threading layer, the one numba uses
where neither TBB nor an OpenMP runtime is installed) is not threadsafe:
two Python threads entering parallel kernels at once terminate the process.
Several runs in the threads of one process do that (a Dask worker with more
than one thread, a user's thread pool), so every parallel kernel of the
engine is entered through :func:`on_all_cores`, which holds one lock. A
second run's thread waits for the kernel, not for the whole run; within one
run the kernels never overlap, so the lock costs nothing there.

:func:`worker` is the one thread beside the caller's that a run may use
(the per-class sampler's class moves, :mod:`trisplit.engine.sampler`). It
runs at the lowest priority (``SCHED_IDLE`` on Linux): only on a core that
the splits leave idle, never in the way of a parallel kernel's threads,
whose static halves would otherwise wait for the one sharing its core.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

__all__ = ["idle_priority", "on_all_cores", "worker"]

_LOCK = threading.Lock()


def on_all_cores(kernel, *args):
    """``kernel(*args)``, a ``parallel=True`` kernel, entered under the process's one lock."""
    with _LOCK:
        return kernel(*args)


_WORKER: list = [None, None]  # the executor, and the process it belongs to


def idle_priority() -> None:
    """Make the calling thread run only when a core would otherwise idle (``SCHED_IDLE``)."""
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):  # not Linux: an ordinary thread
        pass


def worker() -> ThreadPoolExecutor:
    """A one-thread executor for work beside the caller's, at idle priority (a fresh one after a fork)."""
    if _WORKER[0] is None or _WORKER[1] != os.getpid():
        pool = ThreadPoolExecutor(1, thread_name_prefix="trisplit-worker", initializer=idle_priority)
        _WORKER[:] = [pool, os.getpid()]
    return _WORKER[0]
