"""3D checkpoints and --resume: a killed 3D run resumes to the same bytes (as tests/test_resume.py)."""

import json
import os
import random
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import slow_but
from trisplit.cli.main import main
from trisplit.engine.constants import SAMPLERS
from trisplit.engine3d.contacts3 import contact_pairs
from trisplit.engine3d.grains3 import Grains3
from trisplit.engine3d.rebuild3 import RebuildError, rebuild, saved
from trisplit.engine3d.replay3 import ReplayError, replay, split_history
from trisplit.engine3d.specimen3 import Specimen3
from trisplit.engine3d.split3 import split_batch
from trisplit.errors import RunDirError
from trisplit.io import checkpoint
from trisplit.io.checkpoint import CHECKPOINT
from trisplit.io.runner import resume_run, run_scene
from trisplit.model.scene import Scene

RULES3 = ("paper", "weibull", "epstein", "palmer-sanderson", "sammis")
SELECTING3 = ("epstein", "palmer-sanderson", "sammis")
PAIRS3 = [(r, s) for r in RULES3 for s in ("paper", "quenched") if s == "paper" or r not in SELECTING3]


def _tree(d: Path) -> dict[str, bytes]:
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file() and p.name != "timing.json"}


def _cli(*args, kill_after: int = 0):
    """``trisplit run ARGS``, killed after its ``kill_after``-th checkpoint (tests/kill_after.py)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    return [sys.executable, str(Path(__file__).with_name("kill_after.py")), str(kill_after), "run",
            *args], env


def _args(rule, scheme, boundary="walls"):
    return ["--set", "specimen.dim=3", "--set", "specimen.nx=2", "--set", "specimen.ny=2",
            "--set", "specimen.nz=2", "--set", f"specimen.boundary={boundary}",
            "--set", "loading.sigma_max=1.6", "--set", "loading.max_grains=1500",
            "--set", "loading.max_increments=70", "--set", "output.checkpoint_every=1",
            "--set", "output.checkpoint_seconds=0", "--set", "output.snapshot_every=10",
            "--set", "output.geometry=true",
            "--set", f"breakage.rule={rule}", "--set", f"loading.scheme={scheme}",
            "--seed", "3", "--quiet"]


def test_replay_rebuilds_the_state_entry_for_entry():
    rng = np.random.default_rng(0)
    g = Grains3(Specimen3(2, 1, 1))
    for inc in range(1, 30):
        split_batch(g, np.flatnonzero(rng.random(g.n_leaves) < 0.1), inc)
    h = replay(Grains3(Specimen3(2, 1, 1)), *split_history(g))
    n = g.n_nodes
    assert h.n_nodes == n and h.n_leaves == g.n_leaves
    for name in ("V", "level", "child", "parent", "birth", "cnt", "head"):
        assert np.array_equal(getattr(h, name)[:n], getattr(g, name)[:n]), name
    assert np.array_equal(h.leaf_ids(), g.leaf_ids())
    assert np.array_equal(contact_pairs(h), contact_pairs(g))
    used = int(g.ptr[0])
    assert np.array_equal(h.oth[:used], g.oth[:used]) and np.array_equal(h.ptr, g.ptr)
    assert np.array_equal(h.level_counts, g.level_counts)
    parents, births = split_history(g)
    bad = parents.copy()
    bad[5] = bad[4]  # the same grain twice
    with pytest.raises(ReplayError, match="split 5: its parent had already split"):
        replay(Grains3(Specimen3(2, 1, 1)), bad, births)
    with pytest.raises(ReplayError, match="not a node"):
        replay(Grains3(Specimen3(2, 1, 1)), np.array([10**6]), np.array([1]))


def _split_some(g, n=30, p=0.1):
    rng = np.random.default_rng(0)
    for inc in range(1, n):
        split_batch(g, np.flatnonzero(rng.random(g.n_leaves) < p), inc)
    return g


@pytest.mark.parametrize("boundary", ["walls", "periodic"])
def test_rebuild_gives_the_tree_and_the_same_lists_in_the_same_order(boundary):
    g = _split_some(Grains3(Specimen3(2, 1, 1, boundary)))
    parts = saved(g)
    h = rebuild(Grains3(Specimen3(2, 1, 1, boundary)), *parts)
    n = g.n_nodes
    assert h.n_nodes == n and h.n_leaves == g.n_leaves
    for name in ("V", "level", "child", "parent", "birth"):
        assert np.array_equal(getattr(h, name)[:n], getattr(g, name)[:n]), name
    live = g.leaf_ids()
    assert np.array_equal(h.leaf_ids(), live)
    for name in ("cnt", "pcode"):
        assert np.array_equal(getattr(h, name)[live], getattr(g, name)[live]), name
    assert all(np.array_equal(a, b) for a, b in zip(saved(h), parts))  # lists in their order
    assert np.array_equal(contact_pairs(h), contact_pairs(g))
    assert np.array_equal(h.level_counts, g.level_counts)
    assert np.array_equal(h.level_splits, g.level_splits)
    # and the next splits are the same
    for x in (g, h):
        split_batch(x, np.arange(0, x.n_leaves, 3), 40)
    assert all(np.array_equal(a, b) for a, b in zip(saved(h), saved(g)))
    assert np.array_equal(h.V[: g.n_nodes], g.V[: g.n_nodes])


def test_rebuild_refuses_lists_no_run_makes():
    g = _split_some(Grains3(Specimen3(2, 1, 1)))
    parents, births, leaves, degree, contacts = saved(g)

    def refused(match, **change):
        parts = dict(parents=parents, births=births, leaves=leaves, degree=degree,
                     contacts=contacts)
        parts.update(change)
        with pytest.raises(RebuildError, match=match):
            rebuild(Grains3(Specimen3(2, 1, 1)), **parts)

    refused("listed by one grain only", degree=np.r_[degree[:-1], degree[-1] - 1],
            contacts=contacts[:-1])
    far = int(np.argmax(np.abs(g.V[leaves].sum(axis=(1, 2)) - g.V[leaves[0]].sum())))
    refused("share no face", degree=np.r_[degree[0] + 1, degree[1:far], degree[far] + 1,
                                          degree[far + 1:]],
            contacts=np.r_[leaves[far], contacts[: degree[:far].sum()], leaves[0],
                           contacts[degree[:far].sum():]])
    bad = contacts.copy()
    bad[0] = parents[0]  # a split node
    refused("not another live grain", contacts=bad)
    refused("not the .* live grains", leaves=leaves[::-1][1:])
    refused("split 3: its parent had already split",
            parents=np.r_[parents[:3], parents[2], parents[4:]])


def _accepted(rule, scheme, sampler) -> bool:
    """Whether a 3D scene takes this sampler (the matrix grows with what 3D supports)."""
    from trisplit.errors import SceneError

    try:
        Scene.from_dict({"specimen": {"dim": 3, "nx": 2, "ny": 2, "nz": 2},
                         "breakage": {"rule": rule}, "loading": {"scheme": scheme,
                                                                 "sampler": sampler}})
    except SceneError:
        return False
    return True


TRIPLES3 = [(r, s, smp) for r, s in PAIRS3 for smp in SAMPLERS if _accepted(r, s, smp)]


@pytest.mark.parametrize(("rule", "scheme", "sampler"),
                         slow_but(TRIPLES3, ("paper", "quenched", "per-grain"), unpack=True))
def test_sigkill_then_resume_is_byte_identical_3d(tmp_path, rule, scheme, sampler):
    args = [*_args(rule, scheme), "--set", f"loading.sampler={sampler}"]
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    assert main(["run", "--out", str(ref), *args]) == 0
    n = json.loads((ref / "summary.json").read_text())["increments"]
    assert n >= 3
    inc, grains = np.loadtxt(ref / "series.csv", delimiter=",", skiprows=1, usecols=(0, 2),
                             unpack=True)
    split = [int(i) for i, g in zip(inc, grains) if g > 48 and i < n]  # a state with splits
    kill_after = random.Random(f"3d/{rule}/{scheme}/{sampler}").choice(split)
    cmd, env = _cli("--out", str(cut), *args, kill_after=kill_after)
    assert subprocess.run(cmd, env=env, timeout=300).returncode == -signal.SIGKILL
    assert not (cut / "summary.json").exists()
    cp = checkpoint.load(cut / CHECKPOINT, Specimen3(2, 2, 2))
    assert cp.next_increment == kill_after + 1 and cp.state.n_leaves > 48
    assert main(["run", "--resume", str(cut), "--quiet"]) == 0
    assert _tree(cut) == _tree(ref)
    assert not (cut / CHECKPOINT).exists()


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["paper", "quenched"])
def test_periodic_3d_resume_is_byte_identical(tmp_path, scheme):
    args = _args("paper", scheme, "periodic")
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    assert main(["run", "--out", str(ref), *args]) == 0
    cmd, env = _cli("--out", str(cut), *args, kill_after=9)
    assert subprocess.run(cmd, env=env, timeout=300).returncode == -signal.SIGKILL
    assert main(["run", "--resume", str(cut), "--quiet"]) == 0
    assert _tree(cut) == _tree(ref)


class _CrashAt:
    def __init__(self, n):
        self.n = n

    def on_increment(self, state, row):
        if row.increment == self.n:
            raise KeyboardInterrupt

    def on_end(self, state, reason):
        pass


def test_a_crafted_3d_checkpoint_is_refused_in_one_line(tmp_path, capsys):
    scene = Scene.from_dict({"seed": 2, "specimen": {"dim": 3, "nx": 2, "ny": 1, "nz": 1},
                             "loading": {"sigma_max": 1.5},
                             "output": {"checkpoint_every": 5, "checkpoint_seconds": 0}})
    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        run_scene(scene, cut, (_CrashAt(40),))
    z, meta = checkpoint.read_parts(cut / CHECKPOINT)
    z["t_parent"] = z["t_parent"].copy()
    z["t_parent"][-1] = z["t_parent"][0]
    checkpoint.write_parts(cut / CHECKPOINT, z, meta)  # consistent digests: crafted
    with pytest.raises(RunDirError, match="expected a consistent 3D checkpoint, got a state "
                                          "no run makes"):
        resume_run(cut)
    assert main(["run", "--resume", str(cut), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_a_3d_checkpoint_with_a_foreign_column_is_refused(tmp_path):
    scene = Scene.from_dict({"seed": 2, "specimen": {"dim": 3, "nx": 2, "ny": 1, "nz": 1},
                             "loading": {"sigma_max": 1.5, "scheme": "quenched"},
                             "output": {"checkpoint_every": 5, "checkpoint_seconds": 0}})
    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        run_scene(scene, cut, (_CrashAt(30),))
    z, meta = checkpoint.read_parts(cut / CHECKPOINT)
    assert z["x_ln_strength"].dtype == np.float64
    z["x_ln_strength"] = z["x_ln_strength"].astype(np.float32)
    checkpoint.write_parts(cut / CHECKPOINT, z, meta)
    with pytest.raises(RunDirError, match="column 'x_ln_strength' of .* float32 entries"):
        resume_run(cut)


def test_3d_lists_are_written_whole_and_a_history_only_checkpoint_is_replayed(tmp_path):
    scene = Scene.from_dict({"seed": 2, "specimen": {"dim": 3, "nx": 2, "ny": 1, "nz": 1},
                             "loading": {"sigma_max": 1.5, "scheme": "quenched"},
                             "output": {"checkpoint_every": 5, "checkpoint_seconds": 0}})
    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        run_scene(scene, cut, (_CrashAt(30),))
    kinds = {k: e["kind"] for k, e in
             checkpoint.checkpoint_store.read_manifest(cut / CHECKPOINT)["arrays"].items()}
    assert [kinds[k] for k in ("t_parent", "t_birth", "x_ln_strength")] == ["append"] * 3
    assert [kinds[k] for k in ("t_leaves", "t_degree", "t_contacts")] == ["whole"] * 3
    full = checkpoint.load(cut / CHECKPOINT, Specimen3(2, 1, 1)).state
    z, meta = checkpoint.read_parts(cut / CHECKPOINT)
    for k in ("t_leaves", "t_degree", "t_contacts"):
        del z[k]
    checkpoint.write_parts(cut / CHECKPOINT, z, meta)
    old = checkpoint.load(cut / CHECKPOINT, Specimen3(2, 1, 1)).state  # replayed
    assert all(np.array_equal(a, b) for a, b in zip(saved(old), saved(full)))
    assert np.array_equal(old.extra["ln_strength"][: old.n_nodes],
                          full.extra["ln_strength"][: full.n_nodes])
