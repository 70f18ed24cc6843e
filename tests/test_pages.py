"""Pages faulted in ahead (engine/pages.py): resident afterwards, not a byte changed."""

import gc
import os
import subprocess
import sys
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


CASES = [("per-grain", "paper", "paper"), ("per-class", "paper", "paper"),
         ("per-grain", "quenched", "paper"), ("per-class", "quenched", "paper"),
         ("per-class", "paper", "weibull"), ("per-grain", "paper", "sammis"),
         ("per-grain", "paper", "epstein"), ("per-grain", "paper", "palmer-sanderson")]


@pytest.mark.parametrize("sampler, scheme, rule", CASES)
def test_a_run_asks_for_its_next_chunks_pages_within_its_capacity(monkeypatch, sampler, scheme,
                                                                   rule):
    from trisplit.engine import grains, split
    from trisplit.model.run import simulate
    from trisplit.model.scene import load_scene

    calls, asked = [], []
    fault_ahead = grains.Grains.fault_ahead

    def watched(self, nodes):
        first = len(asked)
        fault_ahead(self, nodes)
        calls.append((self.n_nodes, nodes, self.node_capacity, asked[first:],
                      len(list(self._node_arrays()))))

    monkeypatch.setattr(grains.Grains, "fault_ahead", watched)
    monkeypatch.setattr(grains.pages, "ahead", lambda col, upto: asked.append((col.shape[0], upto)))
    monkeypatch.setattr(split, "CHUNK", 512)  # many chunks a round
    state = simulate(load_scene(None, [
        "output.geometry=false", "output.state=false", "loading.sigma_max=1e9",
        "loading.max_grains=40000", f"loading.sampler={sampler}", f"loading.scheme={scheme}",
        f"breakage.rule={rule}"], seed=1)).state
    assert len(calls) > 50  # one a chunk
    for n_nodes, nodes, capacity, requests, columns in calls:
        # the chunk's nodes and at most 4 chunks or 1/64 of the tree more
        assert n_nodes < nodes <= n_nodes + 2 * 512 + min(split._AHEAD, n_nodes // 64)
        # every per-node array (quenched strengths, rules' flags included), within the capacity
        assert len(requests) == columns >= 4
        assert all(rows == capacity and upto == min(capacity, nodes) for rows, upto in requests)
    beyond = max(nodes for _, nodes, _, _, _ in calls) - state.n_nodes
    assert 0 <= beyond <= 2 * 512 + state.n_nodes // 64  # what is touched before use


_FORK = r"""
import os, threading
import numpy as np
from trisplit.engine import pages, parallel
held, release = threading.Event(), threading.Event()
def hold():
    with parallel._LOCK, pages._LOCK:
        held.set()
        release.wait()
t = threading.Thread(target=hold)
t.start()
held.wait()
pid = os.fork()
if pid == 0:  # both locks were held at the fork, by a thread the child does not have
    a = np.full(8 << 20, 3, np.uint8)
    pages.ahead(a, a.size)
    parallel.on_all_cores(lambda: None)
    os._exit(0 if (a == 3).all() else 1)
release.set()
t.join()
print(os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]))
"""


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork")
def test_a_forked_child_neither_hangs_on_a_lock_nor_loses_the_faulter():
    out = subprocess.run([sys.executable, "-c", _FORK], capture_output=True, text=True,
                         timeout=120, check=True).stdout.strip()
    assert out == "0"
