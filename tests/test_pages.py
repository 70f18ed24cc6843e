"""Pages faulted in ahead (engine/pages.py): resident afterwards, not a byte changed."""

import gc
import time

import numpy as np
import pytest

from trisplit.engine import pages

pytestmark = pytest.mark.skipif(not pages.enabled(),
                                reason="no madvise(MADV_POPULATE_WRITE) on this system")


def _rss() -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) * 1024
    raise AssertionError("no VmRSS")


def _settled(array, timeout=20.0):
    """Wait until the faulter has done everything asked for ``array``."""
    faulter = pages._STATE[1]
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        with faulter.ready:
            entry = faulter.wanted.get(id(array))
            if entry is None or entry[2] - entry[1] < 4096:
                return
        time.sleep(0.01)
    raise AssertionError("the pages were not faulted in")


def test_pages_asked_for_become_resident_and_only_those():
    n = 96 << 20
    a = np.empty(n, np.uint8)  # reserved, not touched
    before = _rss()
    pages.ahead(a, n // 2)
    _settled(a)
    grown = _rss() - before
    assert 40 << 20 <= grown <= 56 << 20, grown  # half of it, give or take a page
    pages.ahead(a, n // 4)  # already done: nothing more
    _settled(a)
    assert _rss() - before <= 56 << 20


def test_no_byte_changes_while_the_array_is_written():
    # the engine writes the front of a column while its tail is faulted in
    a = np.empty((3 << 20, 3), np.int32)
    a[: 1 << 20] = np.arange(3 << 20, dtype=np.int32).reshape(-1, 3)[: 1 << 20]
    pages.ahead(a, a.shape[0])
    for lo in range(1 << 20, 3 << 20, 1 << 18):
        a[lo : lo + (1 << 18)] = np.arange(3 * lo, 3 * (lo + (1 << 18)),
                                           dtype=np.int32).reshape(-1, 3)
    _settled(a)
    assert np.array_equal(a.ravel(), np.arange(9 << 20, dtype=np.int32))


def test_an_array_freed_before_its_pages_are_faulted_in():
    for _ in range(20):
        a = np.empty(8 << 20, np.uint8)
        pages.ahead(a, a.size)
        del a
    gc.collect()
    b = np.full(4 << 20, 7, np.uint8)
    pages.ahead(b, b.size)
    _settled(b)
    assert (b == 7).all()
    # the freed arrays' requests are dropped, not kept (or faulted in) forever
    faulter = pages._STATE[1]
    time.sleep(0.1)
    with faulter.ready:
        assert all(entry[0]() is not None for entry in faulter.wanted.values())
