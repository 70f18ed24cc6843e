"""Issue 25, item 1: checkpoints that cost what changed, survive a kill mid-write, and are counted.

* each checkpoint appends the rows made since the last one (its segments),
  and rewrites only the small arrays;
* a SIGKILL inside a checkpoint (half a segment appended, half a manifest
  written) leaves the previous checkpoint, which ``--resume`` continues to
  the same bytes, in both dimensions;
* the buffer a checkpoint needs is asked of the memory guard first: a run
  capped just above its need without checkpoints stays under the cap with a
  checkpoint after every increment (what it allocates is what it asked for,
  by ``tracemalloc``), and a cap too small for the buffer is the clean
  memory stop, keeping the files, from which a larger cap resumes.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from trisplit.cli.main import main
from trisplit.engine.grains import Grains
from trisplit.engine.records import Recorder
from trisplit.engine.specimen import Specimen
from trisplit.errors import CapacityError
from trisplit.io import checkpoint, checkpoint_store
from trisplit.io.runner import resume_run, run_scene
from trisplit.model.run import run_id
from trisplit.model.scene import Scene

DIMS = {2: [], 3: ["--set", "specimen.dim=3", "--set", "specimen.nx=2", "--set", "specimen.ny=2",
                   "--set", "specimen.nz=2", "--set", "loading.max_grains=1500"]}
SCENE = ["--set", "loading.sigma_max=1.6", "--set", "loading.max_increments=60",
         "--set", "output.checkpoint_every=1", "--set", "output.checkpoint_seconds=0",
         "--set", "output.snapshot_every=10", "--set", "output.geometry=true", "--seed", "3",
         "--quiet"]


def _tree(d: Path) -> dict[str, bytes]:
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file() and p.name != "timing.json"}


def test_a_checkpoint_appends_what_was_made_since_the_last(tmp_path):
    g = Grains(Specimen(3, 2))
    scene = Scene.from_dict({"specimen": {"nx": 3, "ny": 2}}).to_dict()
    rng, rec, path = np.random.default_rng(0), Recorder(), tmp_path / "cp"
    store = checkpoint.save(path, g, rng, rec, 1, scene=scene, run_id=run_id(scene))
    first = (path / "seg-1.bin").read_bytes()
    g.split(np.array([0, 3, 5]), 1)
    checkpoint.save(path, g, rng, rec, 2, scene=scene, run_id=run_id(scene), store=store)
    assert (path / "seg-1.bin").read_bytes() == first  # kept as it was
    m = checkpoint_store.read_manifest(path)
    rx = m["arrays"]["g_rx"]["segments"]
    assert [(s[0], s[1]) for s in rx] == [(12, 1), (18, 2)]  # 12 roots, then 6 children
    assert m["arrays"]["g_cnt_split"]["shape"] == [3, 3]
    assert m["arrays"]["g_level_counts"]["kind"] == "whole"
    # the second file holds the new rows only: 6 nodes x 26 bytes, 3 splits x 12
    assert (path / "seg-2.bin").stat().st_size == 6 * 26 + 3 * 12
    assert sorted(p.name for p in path.glob("*.bin")) == ["seg-1.bin", "seg-2.bin", "whole-2.bin"]
    z, _ = checkpoint.read_parts(path)
    for k in ("rx", "ry", "dirs", "level", "parent", "birth"):
        assert np.array_equal(z[f"g_{k}"], getattr(g, k)[: g.n_nodes]), k
    assert np.array_equal(z["g_cnt_split"], g.cnt[[0, 3, 5]])
    for seq in range(3, checkpoint_store.MAX_FILES + 3):  # past MAX_FILES: every row again, once
        checkpoint.save(path, g, rng, rec, seq, scene=scene, run_id=run_id(scene), store=store)
        assert len(list(path.glob("seg-*.bin"))) <= checkpoint_store.MAX_FILES
    assert np.array_equal(checkpoint.read_parts(path)[0]["g_rx"], g.rx[: g.n_nodes])


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("where", ["segment", "manifest"])
def test_a_kill_inside_a_checkpoint_resumes_from_the_one_before(tmp_path, dim, where):
    args = [*SCENE, *DIMS[dim]]
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    assert main(["run", "--out", str(ref), *args]) == 0
    n = json.loads((ref / "summary.json").read_text())["increments"]
    kill_in = max(2, n // 2)  # the checkpoint after increment kill_in
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    cmd = [sys.executable, str(Path(__file__).with_name("kill_in_checkpoint.py")), str(kill_in),
           where, "run", "--out", str(cut), *args]
    assert subprocess.run(cmd, env=env, timeout=300).returncode == -signal.SIGKILL
    folder = cut / checkpoint.CHECKPOINT
    m = checkpoint_store.read_manifest(folder)
    assert m["meta"]["next_increment"] == kill_in  # the last complete one: after kill_in - 1
    if where == "segment":  # rows the manifest does not name, in a file it does not name
        assert (folder / f"seg-{m['seq'] + 1}.bin").stat().st_size > 0
    else:
        assert list(folder.glob(".*.tmp"))
    assert main(["run", "--resume", str(cut), "--quiet"]) == 0
    assert _tree(cut) == _tree(ref)


def _scene(cap_gb: float | None, every: int) -> Scene:
    out = {"checkpoint_every": every, "checkpoint_seconds": 0, "geometry": False,
           "figures": False}
    if cap_gb is not None:
        out["max_memory_gb"] = cap_gb
    return Scene.from_dict({"seed": 7, "loading": {"sigma_max": 1e9, "max_grains": 60_000},
                            "output": out})


def _traced(scene: Scene, where: Path):
    tracemalloc.start()
    try:
        run = run_scene(scene, where)
        return run, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_the_memory_guard_counts_what_a_checkpoint_needs(tmp_path, monkeypatch):
    # small chunks, so a run of a few MB outgrows its checkpoint buffer
    monkeypatch.setattr(checkpoint_store, "CHUNK_BYTES", 1 << 16)
    base, peak0 = _traced(_scene(1.0, 0), tmp_path / "base")
    need = base.state.budget.peak  # what the guard was asked for without checkpoints
    assert need > 4e6
    buffer = 2 * 65536  # a chunk gathered and its index (Rows.cost), at most
    run, peak1 = _traced(_scene((need + buffer) / 1e9, 1), tmp_path / "ckpt")
    assert run.state.budget.peak <= need + buffer  # under the cap, and asked
    # what checkpoints allocate beyond the run's own peak is the buffer they asked for (a
    # whole-file checkpoint held about twice the state here)
    assert peak1 - peak0 < buffer + 1e6, (peak0, peak1, need)
    _same(tmp_path / "ckpt", tmp_path / "base")
    # a cap the state fits but not the state and a checkpoint's buffer: the clean stop
    out = tmp_path / "tight"
    with pytest.raises(CapacityError, match="checkpoint's buffer"):
        run_scene(_scene((need + 1000) / 1e9, 1), out)
    stopped = json.loads((out / "stopped.json").read_text())
    assert stopped["error"] == "CapacityError" and (out / "series.csv").is_file()
    assert checkpoint.exists(out / checkpoint.CHECKPOINT)  # the last one is kept
    resume_run(out, max_memory_gb=1.0)
    _same(out, tmp_path / "base")


def _same(a: Path, b: Path) -> None:
    """The same results (the scenes differ in their caps and checkpoints, so the run ids do)."""
    for name in ("series.csv", "levels.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    za, zb = np.load(a / "grains.npz"), np.load(b / "grains.npz")
    assert all(np.array_equal(za[k], zb[k]) for k in zb.files if k != "run_id")
