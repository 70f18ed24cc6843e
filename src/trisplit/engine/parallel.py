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

numba's OpenMP threads (its threading layer where an OpenMP runtime is
installed) spin for milliseconds after each kernel by default, on the core
the class moves need (docs/speed.md). The engine's first parallel kernel
(the first :func:`on_all_cores`, before numba loads the OpenMP runtime, which
reads the variable once) makes ``OMP_WAIT_POLICY`` ``PASSIVE`` unless the
user set it, so they sleep: a switch, ``OMP_WAIT_POLICY=ACTIVE`` keeps them
spinning. Importing this module changes nothing. A kernel with fewer than
:data:`SMALL` items runs on the calling thread alone (``items`` in
:func:`on_all_cores`), which then costs no wake-up.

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

import numba

__all__ = ["idle_priority", "on_all_cores", "sleeping_threads", "worker"]

_LOCK = threading.Lock()
_STARTED = [False]  # whether the wait policy was set (the first kernel)


def _after_fork() -> None:
    """In a forked child the lock may be held by a thread that does not exist there."""
    global _LOCK
    _LOCK = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork)

# below this many items a kernel runs on the calling thread: waking the
# others costs more than they would save
SMALL = 1024


def on_all_cores(kernel, *args, items: int | None = None):
    """``kernel(*args)``, a ``parallel=True`` kernel, entered under the process's one lock.

    ``items``: how much work it has; under :data:`SMALL` it runs on this
    thread alone (the same result: the kernels give the same bytes on any
    number of threads).
    """
    with _LOCK:
        if not _STARTED[0]:
            sleeping_threads()
        if items is None or items >= SMALL:
            return kernel(*args)
        threads = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            return kernel(*args)
        finally:
            numba.set_num_threads(threads)


def sleeping_threads() -> None:
    """``OMP_WAIT_POLICY=PASSIVE`` unless the user set it: numba's OpenMP threads sleep between kernels.

    Called by the first :func:`on_all_cores`, before numba starts its
    threading layer (the OpenMP runtime reads the variable when it loads;
    later it has no effect).
    """
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    _STARTED[0] = True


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
