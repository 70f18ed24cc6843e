"""The compiled kernels that run on all cores are entered by one thread at a time.

numba's ``parallel=True`` kernels share one pool of threads per process.
Its built-in pool (the ``workqueue`` threading layer, the one numba uses
where neither TBB nor an OpenMP runtime is installed) is not threadsafe:
two Python threads entering parallel kernels at once terminate the process.
Several runs in the threads of one process do that (a Dask worker with more
than one thread, a user's thread pool), so every parallel kernel of the
engine is entered through :func:`on_all_cores`, which holds one lock. A
second run's thread waits for the kernel, not for the whole run; within one
run the kernels never overlap, so the lock costs nothing there.
"""

from __future__ import annotations

import threading

__all__ = ["on_all_cores"]

_LOCK = threading.Lock()


def on_all_cores(kernel, *args):
    """``kernel(*args)``, a ``parallel=True`` kernel, entered under the process's one lock."""
    with _LOCK:
        return kernel(*args)
