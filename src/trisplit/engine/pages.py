"""Memory the next rounds will write, faulted in ahead on a thread that takes only idle time.

A run's columns are reserved up front (``np.empty``) and written node by
node as the grains split. The first write to each page of them is a page
fault, in which the kernel finds a page (on a machine whose free memory is
fragmented, by compacting it: numpy asks for 2 MB pages), zeroes it and maps
it. Measured per thread, a large run spent a fifth of its time in the
kernel this way, nearly all of it on the two threads making the splits
(docs/speed.md).

:func:`ahead` asks for the pages of an array up to an index to be faulted in
now, by one thread of the lowest priority (``SCHED_IDLE``: it runs only when
a core would otherwise idle), with ``madvise(MADV_POPULATE_WRITE)`` (Linux
5.14 and later). That call maps the pages writable without reading or
writing a byte of them, so it cannot race with the run's own writes: the
arrays' contents, and so every output, are the same with it or without it.
Where the call is not available (other systems, older kernels) nothing
happens and the pages fault in when first written, as before.

Only pages inside an array's reserved capacity are touched, and the memory
guard (:mod:`trisplit.engine.memory`) counts that capacity before it is
reserved, so faulting ahead never takes memory the guard did not allow.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
import threading
import weakref

import numpy as np

from trisplit.engine.parallel import idle_priority

__all__ = ["ahead", "enabled"]

_POPULATE_WRITE = 23  # <linux/mman.h>
_STEP = 2 << 20  # bytes per call: one large page
_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


def _madvise():
    """The C library's ``madvise``, if this system has ``MADV_POPULATE_WRITE``; else None."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        fn = libc.madvise
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    fn.restype = ctypes.c_int
    probe = np.empty(4 * _PAGE, np.uint8)
    start = -probe.ctypes.data % _PAGE + probe.ctypes.data
    if fn(start, _PAGE, _POPULATE_WRITE) != 0:  # EINVAL: a kernel without it
        return None
    return fn


class _Faulter:
    """The one thread of a process that faults pages in ahead (:func:`ahead`)."""

    def __init__(self, madvise):
        self.madvise = madvise
        self.wanted: dict[int, list] = {}  # id -> [weakref, next byte, last byte]
        self.ready = threading.Condition()
        self.pid = os.getpid()
        threading.Thread(target=self._run, name="trisplit-pages", daemon=True).start()

    def want(self, array: np.ndarray, upto: int) -> None:
        base = array.ctypes.data
        last = base + min(upto, array.shape[0]) * array.strides[0]
        with self.ready:
            entry = self.wanted.get(id(array))
            if entry is None or entry[0]() is not array:
                first = base + -base % _PAGE
                entry = self.wanted[id(array)] = [weakref.ref(array), first, first]
            if last > entry[2]:
                entry[2] = last
                self.ready.notify()

    def _next(self):
        """The next range to fault in, waiting for one."""
        with self.ready:
            while True:
                for key, entry in list(self.wanted.items()):
                    if entry[0]() is None:
                        del self.wanted[key]  # freed (the state grew, or the run ended)
                    elif entry[2] - entry[1] >= _PAGE:
                        n = min(_STEP, (entry[2] - entry[1]) // _PAGE * _PAGE)
                        start = entry[1]
                        entry[1] += n
                        return start, n
                self.ready.wait()

    def _run(self):
        idle_priority()
        while True:
            start, n = self._next()
            # a range freed meanwhile fails (ENOMEM) or faults in memory that a
            # new array will use: either way no byte changes
            self.madvise(start, n, _POPULATE_WRITE)


_STATE: list = [None, None]  # the madvise function (False: unavailable), the faulter
_LOCK = threading.Lock()


def _after_fork() -> None:
    """A forked child has no faulter thread, and a lock held at the fork stays held: start over."""
    global _LOCK
    _LOCK = threading.Lock()
    _STATE[1] = None


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork)


def _faulter():
    with _LOCK:
        if _STATE[0] is None:
            _STATE[0] = _madvise() or False
        if _STATE[0] is False:
            return None
        if _STATE[1] is None or _STATE[1].pid != os.getpid():  # a fresh one after a fork
            _STATE[1] = _Faulter(_STATE[0])
        return _STATE[1]


def enabled() -> bool:
    """Whether pages are faulted in ahead on this system."""
    return _faulter() is not None


def ahead(array: np.ndarray, upto: int) -> None:
    """Fault in the pages of ``array[:upto]`` (along its first axis) soon, on the idle thread.

    ``array`` must be C-contiguous along its first axis (a column, or a
    packed record array); pages already asked for are not asked for again.
    """
    faulter = _faulter()
    if faulter is not None and upto > 0:
        faulter.want(array, upto)
