"""A chunk's walks on all cores, its splits in order: the same bytes as one core.

:mod:`trisplit.engine.split` walks the splits of a chunk in parallel against
the tree as it was before the chunk, flags every walk that visited a grain
splitting earlier in the chunk, and walks those again in order. Here chunks
are made tiny (so rounds have many, and the class moves of one chunk run on
the worker thread while the next splits) and every chunk is walked in
parallel, and each run must equal, column by column, the run where no chunk
is: for every rule, scheme, sampler and boundary.
"""

import hashlib
import os
import subprocess
import sys

import numpy as np
import pytest

from trisplit.engine import split
from trisplit.engine.classes import ClassIndex
from trisplit.errors import CapacityError
from trisplit.io.validate.geometry import check_state
from trisplit.model.run import simulate
from trisplit.model.scene import load_scene

CASES = {
    "paper per-grain": {},
    "paper per-class": {"loading.sampler": "per-class"},
    "quenched per-grain": {"loading.scheme": "quenched"},
    "quenched per-class": {"loading.scheme": "quenched", "loading.sampler": "per-class"},
    "periodic per-grain": {"specimen.boundary": "periodic", "specimen.nx": 6, "specimen.ny": 6},
    "periodic per-class": {"specimen.boundary": "periodic", "specimen.nx": 6, "specimen.ny": 6,
                           "loading.sampler": "per-class"},
    "sammis": {"breakage.rule": "sammis"},
    "palmer-sanderson": {"breakage.rule": "palmer-sanderson"},
    "epstein": {"breakage.rule": "epstein"},
    "weibull per-class": {"breakage.rule": "weibull", "loading.sampler": "per-class"},
}


def _run(keys, grains=12_000):
    scene = load_scene(None, {"output.geometry": False, "output.state": False,
                              "loading.sigma_max": 1e9, "loading.max_grains": grains,
                              "seed": 3, **keys})
    return simulate(scene)


def _digest(run):
    """The grain columns and every per-increment record."""
    h = hashlib.sha256()
    for name, col in [*sorted(run.state.columns().items()), *sorted(run.recorder.arrays().items())]:
        h.update(name.encode())
        h.update(np.ascontiguousarray(col).tobytes())
    return h.hexdigest()


@pytest.fixture
def flagged(monkeypatch):
    """Count the parallel walks, and the flagged ones, of every chunk walked."""
    seen = {"walks": 0, "flagged": 0}
    walk = split._walk_marked

    def counting(ids, leaves, lo, hi, *args):
        walk(ids, leaves, lo, hi, *args)
        out = args[-1][: hi - lo]
        seen["walks"] += hi - lo
        seen["flagged"] += int(((out[:, 1] >> 1) & 1).sum())

    monkeypatch.setattr(split, "_walk_marked", counting)
    return seen


@pytest.mark.parametrize("name", sorted(CASES))
def test_parallel_walks_give_the_sequential_bytes(name, monkeypatch, flagged):
    monkeypatch.setattr(split, "_PARALLEL_MIN", 1 << 40)
    sequential = _run(CASES[name])
    assert flagged["walks"] == 0
    monkeypatch.setattr(split, "CHUNK", 61)
    monkeypatch.setattr(split, "_PARALLEL_MIN", 1)
    parallel = _run(CASES[name])
    assert _digest(parallel) == _digest(sequential)
    # the redo path ran: some walks met a grain that split before them
    assert flagged["walks"] > 5_000 and flagged["flagged"] > 0
    state = parallel.state
    assert (state.child[: state.n_nodes] >= -1).all()  # no mark left behind


def test_parallel_walks_keep_the_geometry_exact(monkeypatch):
    monkeypatch.setattr(split, "CHUNK", 97)
    monkeypatch.setattr(split, "_PARALLEL_MIN", 1)
    state = _run({"loading.sampler": "per-class"}, grains=5_000).state
    report = check_state(state)
    assert report.ok, report.failures


def test_a_stop_inside_a_chunk_leaves_no_mark(monkeypatch):
    """The memory guard stops a per-class run while its class lists grow: the kept
    state (written as grains.npz of a stopped run) has no marked grain."""
    monkeypatch.setattr(split, "CHUNK", 61)
    monkeypatch.setattr(split, "_PARALLEL_MIN", 1)
    calls = {"n": 0}
    grow = ClassIndex.make_room
    kept = {}

    def failing(self):
        calls["n"] += 1
        kept["state"] = self.state
        if calls["n"] == 3:
            raise CapacityError("memory: test stop")
        grow(self)

    monkeypatch.setattr(ClassIndex, "make_room", failing)
    with pytest.raises(CapacityError, match="test stop"):
        _run({"loading.sampler": "per-class"}, grains=200_000)
    state = kept["state"]
    assert (state.child[: state.n_nodes] >= -1).all()


@pytest.mark.parametrize("sampler", ["per-grain", "per-class"])
def test_one_thread_or_two_give_the_same_files(tmp_path, sampler):
    """The CLI's files with NUMBA_NUM_THREADS=1 and with the default (both cores)."""
    out = {}
    for threads in ("1", None):
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_NUM_THREADS"}
        if threads:
            env["NUMBA_NUM_THREADS"] = threads
        d = tmp_path / f"t{threads}"
        subprocess.run([sys.executable, "-m", "trisplit", "run", "--out", str(d), "--quiet",
                        "--set", "loading.max_grains=60000", "--set", "loading.sigma_max=1e9",
                        "--set", f"loading.sampler={sampler}", "--set", "output.figures=false"],
                       env=env, check=True, timeout=600)
        out[threads] = {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*"))
                        if p.is_file() and p.name != "timing.json"}
    assert out["1"].keys() == out[None].keys() and "grains.npz" in out["1"]
    assert out["1"] == out[None]


_THREADS = """
import hashlib, sys, threading
import numpy as np
from trisplit.model.run import simulate
from trisplit.model.scene import load_scene

def run(sampler, out, i):
    scene = load_scene(None, {"output.geometry": False, "loading.sigma_max": 1e9,
                              "loading.max_grains": 60_000, "loading.sampler": sampler, "seed": 3})
    h = hashlib.sha256()
    for name, col in sorted(simulate(scene).state.columns().items()):
        h.update(name.encode())
        h.update(np.ascontiguousarray(col).tobytes())
    out[i] = h.hexdigest()

out = {}
threads = [threading.Thread(target=run, args=(s, out, i))
           for i, s in enumerate(["per-class", "per-grain", "per-class", "per-grain"])]
for t in threads:
    t.start()
for t in threads:
    t.join()
print(out[0], out[1], out[2], out[3])
"""


def test_runs_in_threads_of_one_process_share_the_parallel_kernels():
    """numba's built-in thread pool (workqueue) aborts the process when two threads enter
    parallel kernels at once (it did, before engine/parallel.py's lock); four runs in four
    threads must finish, each with the bytes of the same run alone."""
    env = {**os.environ, "NUMBA_THREADING_LAYER": "workqueue"}
    proc = subprocess.run([sys.executable, "-c", _THREADS], env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    pc, pg, pc2, pg2 = proc.stdout.split()
    assert pc == pc2 and pg == pg2 and pc != pg

    def alone(sampler):
        state = _run({"loading.sampler": sampler}, grains=60_000).state
        h = hashlib.sha256()
        for name, col in sorted(state.columns().items()):
            h.update(name.encode())
            h.update(np.ascontiguousarray(col).tobytes())
        return h.hexdigest()

    assert (pc, pg) == (alone("per-class"), alone("per-grain"))
