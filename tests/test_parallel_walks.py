"""A chunk of splits grown and walked on all cores, counted in order: one core's bytes.

:mod:`trisplit.engine.split` makes a chunk's children first (all cores),
then walks every split against the tree as it was before that split (all
cores: a node whose children were made later in the chunk is a leaf to it),
then counts in order. Here chunks are made tiny (so rounds have many, and
the class moves of one chunk run on the worker thread while the next is
counted), and each run must equal, column by column, the run whose
kernels have one thread and chunks of 2^15: for every rule, scheme,
sampler and boundary.
"""

import hashlib
import os
import subprocess
import sys

import numba
import numpy as np
import pytest

from trisplit.engine import contacts, sampler, split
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
def walked(monkeypatch):
    """Count the parallel walks, and those the chunk's own splits changed.

    After each parallel walk pass, the same splits are walked again in the
    chunk's fully grown tree (no split's ``limit``): a walk that differs
    met a grain split later in its chunk, so its ``limit`` mattered.
    """
    seen = {"walks": 0, "differ": 0}
    walk = split._walk_all

    def counting(ids, leaves, lo, hi, n_nodes, *args):
        walk(ids, leaves, lo, hi, n_nodes, *args)
        out = args[-1][: hi - lo]
        grown = np.empty_like(out)
        walk(ids, leaves, lo, hi, np.iinfo(np.int32).max, *args[:-1], grown)
        seen["walks"] += hi - lo
        seen["differ"] += int((grown != out).any(axis=1).sum())

    monkeypatch.setattr(split, "_walk_all", counting)
    return seen


@pytest.mark.parametrize("name", sorted(CASES))
def test_parallel_passes_give_the_sequential_bytes(name, monkeypatch, walked):
    threads = numba.get_num_threads()
    numba.set_num_threads(1)  # every pass on this thread, in order: the one-core run
    try:
        sequential = _run(CASES[name])
    finally:
        numba.set_num_threads(threads)
    walked.update(walks=0, differ=0)
    monkeypatch.setattr(split, "CHUNK", 61)
    parallel = _run(CASES[name])
    assert _digest(parallel) == _digest(sequential)
    # the limit was needed: some walks crossed grains split later in their chunk
    assert walked["walks"] > 5_000 and walked["differ"] > 0


def test_parallel_passes_keep_the_geometry_exact(monkeypatch):
    monkeypatch.setattr(split, "CHUNK", 97)
    state = _run({"loading.sampler": "per-class"}, grains=5_000).state
    report = check_state(state)
    assert report.ok, report.failures


@pytest.mark.slow
def test_a_memory_stop_in_the_class_moves_keeps_a_whole_state(monkeypatch):
    """The memory guard stops a per-class run while its class lists grow (on the worker
    thread, a chunk behind): the kept state (written as grains.npz of a stopped run)
    is whole, with its live grains read from the tree."""
    monkeypatch.setattr(split, "CHUNK", 61)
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
    leaves = state.leaf_ids()
    assert leaves.size == state.n_leaves and (state.child[leaves] == -1).all()
    assert np.array_equal(np.sort(leaves), np.flatnonzero(state.child[: state.n_nodes] == -1))
    report = check_state(state)
    assert report.ok, report.failures


@pytest.mark.parametrize("keys, module, name", [
    ({"loading.sampler": "per-class"}, sampler, "_count_tree"),
    ({}, contacts, "_count_all_tracked"),
])
def test_a_stop_between_the_passes_leaves_the_chunk_unmade(monkeypatch, keys, module, name):
    """An interrupt after a chunk is grown and walked, before it is counted: the
    state is the one before the chunk (its links taken back), and whole."""
    monkeypatch.setattr(split, "CHUNK", 61)
    count = getattr(module, name)
    calls = {"n": 0}
    kept = {}

    def interrupted(*args):
        calls["n"] += 1
        if calls["n"] == 40:
            kept["nodes"] = int(args[4] if module is sampler else args[6])
            raise KeyboardInterrupt
        return count(*args)

    monkeypatch.setattr(module, name, interrupted)
    scene = load_scene(None, {"output.geometry": False, "output.state": False,
                              "loading.sigma_max": 1e9, "loading.max_grains": 20_000,
                              "seed": 3, **keys})
    from trisplit.model.simulation import Simulation

    sim = Simulation(scene)
    with pytest.raises(KeyboardInterrupt):
        sim.run()
    state = sim.state
    assert state.n_nodes == kept["nodes"]
    assert (state.child[: state.n_nodes] < state.n_nodes).all()
    assert state.leaf_ids().size == state.n_leaves
    report = check_state(state)
    assert report.ok, report.failures


@pytest.mark.slow  # in-process: test_parallel_passes_give_the_sequential_bytes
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


@pytest.mark.slow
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


@pytest.mark.parametrize("nx, ny, boundary", [(5, 5, "walls"), (15, 15, "walls"),
                                              (6, 6, "periodic"), (20, 20, "walls")])
def test_space_order_is_numpys_stable_argsort_of_the_cells(nx, ny, boundary):
    # the counting sort of 16-bit cell keys (and the argsort fallback of wide
    # specimens) give the order the bytes of per-class runs were made with
    scene = load_scene(None, ["output.geometry=false", "output.state=false",
                              f"specimen.nx={nx}", f"specimen.ny={ny}",
                              f"specimen.boundary={boundary}", "loading.max_grains=20000"],
                       seed=3)
    state = simulate(scene).state
    rng = np.random.default_rng(0)
    sel = rng.permutation(state.leaf_ids()).astype(np.int32)
    sh = state.S - 4
    key = (state.ry[sel] >> sh) * ((nx + 1) << 4) + (state.rx[sel] >> sh)
    assert key.max() < ((ny + 1) << 4) * ((nx + 1) << 4)
    assert np.unique(key).size > 500  # many cells, many grains in each
    assert np.array_equal(split.space_order(state, sel), sel[np.argsort(key, kind="stable")])


@numba.njit(parallel=True)
def _thread_ids(out):
    for i in numba.prange(out.shape[0]):
        out[i] = numba.get_thread_id()


def test_a_small_kernel_runs_on_the_calling_thread_and_the_threads_come_back():
    from trisplit.engine.parallel import SMALL, on_all_cores

    threads = numba.get_num_threads()
    small = np.full(SMALL - 1, -1, np.int64)
    on_all_cores(_thread_ids, small, items=small.size)
    assert (small == 0).all() and numba.get_num_threads() == threads
    big = np.full(1 << 16, -1, np.int64)
    on_all_cores(_thread_ids, big, items=big.size)
    assert (big >= 0).all() and np.unique(big).size == threads  # every thread took a part


@pytest.mark.parametrize("preset", [None, "ACTIVE"])
def test_openmp_threads_sleep_between_kernels_unless_the_user_says(preset):
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if preset:
        env["OMP_WAIT_POLICY"] = preset
    # importing the engine changes nothing; its first parallel kernel sets the policy, once,
    # before numba loads the OpenMP runtime (which reads it then)
    code = """if True:
        import os, trisplit as ts, trisplit.engine.split
        from trisplit.engine import parallel
        before, loaded, set_policy = os.environ.get("OMP_WAIT_POLICY", "unset"), [], parallel.sleeping_threads
        def policy():
            maps = "/proc/self/maps"
            loaded.append(os.path.exists(maps) and "libgomp" in open(maps).read())
            set_policy()
        parallel.sleeping_threads = policy
        ts.simulate(ts.load_scene(None, {"loading.sigma_max": 1.2, "output.figures": False}))
        print(before, os.environ["OMP_WAIT_POLICY"], loaded)
    """
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == f"{preset or 'unset'} {preset or 'PASSIVE'} [False]"
