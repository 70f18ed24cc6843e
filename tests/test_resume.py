"""Nothing lost on a crash: atomic files, checkpoints, --resume, memory guard."""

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
from trisplit.engine.grains import BYTES_PER_LEAF, BYTES_PER_NODE, Grains
from trisplit.engine.loading import SCHEMES
from trisplit.engine.memory import ENV_MAX_MEMORY, Budget
from trisplit.engine.records import Recorder
from trisplit.engine.rules import RULES, SELECTING_RULES
from trisplit.engine.specimen import Specimen
from trisplit.errors import CapacityError, SceneError
from trisplit.io import checkpoint
from trisplit.io.files import atomic_write
from trisplit.io.runner import resume_run, run_scene
from trisplit.model.scene import Scene

COMPARED = ("summary.json", "series.csv", "levels.csv", "grains.npz")


def _outputs(d: Path) -> dict[str, bytes]:
    files = {name: (d / name).read_bytes() for name in COMPARED}
    files.update({f"snapshots/{p.name}": p.read_bytes() for p in sorted((d / "snapshots").glob("*.npz"))})
    return files


class _Crash(Exception):
    pass


class _CrashAt:
    """Observer that raises after increment ``n``, like a crash between increments."""

    def __init__(self, n):
        self.n = n

    def on_increment(self, state, row):
        if row.increment == self.n:
            raise _Crash

    def on_end(self, state, reason):
        pass


def _scene(**loading):
    return Scene.from_dict({"seed": 5, "loading": {"sigma_max": 1.6, **loading},
                            "output": {"checkpoint_every": 7, "checkpoint_seconds": 0,
                                       "snapshot_every": 20}})


@pytest.mark.parametrize("scheme", ["paper", "quenched"])
@pytest.mark.parametrize("crash_at", slow_but([3, 7, 30, 60], 3, 30))
def test_resume_after_a_crash_gives_the_same_bytes(tmp_path, scheme, crash_at):
    scene = _scene(scheme=scheme)
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    run_scene(scene, ref)
    with pytest.raises(_Crash):
        run_scene(scene, cut, (_CrashAt(crash_at),))
    assert not (cut / "summary.json").exists() and (cut / "scene.toml").exists()
    if crash_at >= 7:
        cp = checkpoint.load(cut / checkpoint.CHECKPOINT, Specimen(5, 5))
        assert cp.next_increment == 7 * (crash_at // 7) + 1
    resume_run(cut)
    assert _outputs(cut) == _outputs(ref)
    assert not (cut / checkpoint.CHECKPOINT).exists()


def test_resume_from_the_last_increment_ends_there(tmp_path):
    # the checkpoint after the final increment: resuming must not run one more
    scene = _scene(max_increments=14)
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    run_scene(scene, ref)
    with pytest.raises(_Crash):
        run_scene(scene, cut, (_CrashAt(14),))
    assert checkpoint.load(cut / checkpoint.CHECKPOINT, Specimen(5, 5)).next_increment == 15
    resume_run(cut)
    assert _outputs(cut) == _outputs(ref)
    assert json.loads((cut / "summary.json").read_text())["increments"] == 14


class _Clock:
    """A clock that moves only when told (``advance``) or while a checkpoint is saved."""

    def __init__(self, save_cost=0.0):
        self.t, self.save_cost = 0.0, save_cost

    def __call__(self):
        return self.t

    def advance(self, dt):
        self.t += dt


def _tick(saver, clock, state, row, dt):
    written = saver.written
    clock.advance(dt)
    row.increment += 1
    real = checkpoint.save

    def slow_save(*a, **k):
        real(*a, **k)
        clock.advance(clock.save_cost)

    checkpoint.save = slow_save
    try:
        saver.on_increment(state, row)
    finally:
        checkpoint.save = real
    return saver.written > written


def test_checkpoints_by_time(tmp_path):
    clock = _Clock()
    saver = checkpoint.Checkpointer(tmp_path / "cp.npz", np.random.default_rng(0), Recorder(),
                                    every=0, seconds=3.0, clock=clock)
    state, row = Grains(Specimen(1, 1)), type("Row", (), {"increment": 0})()
    saved = [_tick(saver, clock, state, row, 1.0) for _ in range(7)]
    assert saved == [False, False, True, False, False, True, False]
    assert (tmp_path / "cp.npz").exists()


def test_a_slow_checkpoint_spaces_the_next_ones(tmp_path):
    # a save that takes 10 s: the next by time waits 9 x 10 s, not 3 s,
    # so saving a big state takes at most a tenth of the run
    clock = _Clock(save_cost=10.0)
    saver = checkpoint.Checkpointer(tmp_path / "cp.npz", np.random.default_rng(0), Recorder(),
                                    every=0, seconds=3.0, clock=clock)
    state, row = Grains(Specimen(1, 1)), type("Row", (), {"increment": 0})()
    assert _tick(saver, clock, state, row, 3.0)
    gaps = []
    for _ in range(3):
        waited = 0.0
        while not _tick(saver, clock, state, row, 1.0):
            waited += 1.0
        gaps.append(waited + 1.0)
    assert gaps == [90.0, 90.0, 90.0]


def test_resume_cli_errors_are_one_line(tmp_path, capsys):
    assert main(["run", "--resume", str(tmp_path / "nothing")]) == 2
    assert "expected a run directory, got no such directory" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["run", "--resume", str(tmp_path / "empty")]) == 2
    assert "with scene.toml, got none" in capsys.readouterr().err
    assert main(["run", "--resume", str(tmp_path), "--seed", "3"]) == 2
    assert "--resume: expected no other scene options" in capsys.readouterr().err
    done = tmp_path / "done"
    assert main(["run", "--out", str(done), "--quiet", "--set", "loading.sigma_max=0.6"]) == 0
    assert main(["run", "--resume", str(done)]) == 2
    assert "got a complete one" in capsys.readouterr().err
    # a truncated checkpoint is named, not a traceback
    (done / "summary.json").unlink()
    (done / checkpoint.CHECKPOINT).mkdir()
    (done / checkpoint.CHECKPOINT / "manifest.json").write_bytes(b'{"format": 3, "tru')
    assert main(["run", "--resume", str(done)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "expected a trisplit checkpoint" in err


def test_resume_without_a_checkpoint_starts_again(tmp_path):
    scene = _scene()
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    run_scene(scene, ref)
    with pytest.raises(_Crash):
        run_scene(scene, cut, (_CrashAt(2),))
    assert not (cut / checkpoint.CHECKPOINT).exists()
    assert main(["run", "--resume", str(cut), "--quiet"]) == 0
    assert _outputs(cut) == _outputs(ref)


def test_atomic_write_leaves_no_partial_file(tmp_path):
    target = tmp_path / "f.bin"
    atomic_write(target, b"old")

    with pytest.raises(TypeError):
        atomic_write(target, object())  # fails while writing the temporary file
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.bin"]


def _cli(*args, kill_after: int = 0):
    """``trisplit run ARGS``, killed after its ``kill_after``-th checkpoint (tests/kill_after.py)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    return [sys.executable, str(Path(__file__).with_name("kill_after.py")), str(kill_after), "run",
            *args], env


def _tree(d: Path) -> dict[str, bytes]:
    """Every file of a run directory but timing.json, by relative path."""
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file() and p.name != "timing.json"}


# the resume matrix: every rule x every scheme it runs under (issue 11)
BUILT_IN = ("paper", "weibull", "epstein", "palmer-sanderson", "sammis")
PAIRS = [(rule, scheme) for rule in BUILT_IN for scheme in SCHEMES
         if scheme == "paper" or rule not in SELECTING_RULES]
MATRIX_SCENE = ["--set", "loading.sigma_max=1.6", "--set", "loading.max_grains=3000",
                "--set", "loading.max_increments=80", "--set", "output.checkpoint_every=1",
                "--set", "output.checkpoint_seconds=0", "--set", "output.snapshot_every=10",
                "--seed", "3", "--quiet"]


def test_the_matrix_lists_every_valid_pair_and_the_scene_refuses_the_rest():
    assert set(BUILT_IN) <= set(RULES) and set(SCHEMES) == {"paper", "quenched"}
    assert PAIRS == [("paper", "paper"), ("paper", "quenched"), ("weibull", "paper"),
                     ("weibull", "quenched"), ("epstein", "paper"),
                     ("palmer-sanderson", "paper"), ("sammis", "paper")]
    for rule in SELECTING_RULES:
        with pytest.raises(SceneError, match="quenched"):
            Scene.from_dict({"breakage": {"rule": rule}, "loading": {"scheme": "quenched",
                                                                      "max_grains": 100}})


# ... x every sampler (issue 25: the per-class sampler's live list is saved, the other's rebuilt)
TRIPLES = [(rule, scheme, sampler) for rule, scheme in PAIRS for sampler in SAMPLERS]


@pytest.mark.parametrize(("rule", "scheme", "sampler"),
                         slow_but(TRIPLES, ("paper", "paper", "per-grain"),
                                  ("weibull", "quenched", "per-class"), unpack=True))
def test_sigkill_at_a_random_increment_then_resume_is_byte_identical(tmp_path, rule, scheme,
                                                                      sampler):
    args = [*MATRIX_SCENE, "--set", f"breakage.rule={rule}", "--set", f"loading.scheme={scheme}",
            "--set", f"loading.sampler={sampler}"]
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    assert main(["run", "--out", str(ref), *args]) == 0
    n = json.loads((ref / "summary.json").read_text())["increments"]
    assert n >= 3, "the scene must run a few increments to be killed in between"
    kill_after = random.Random(f"{rule}/{scheme}/{sampler}").randint(1, n - 1)
    cmd, env = _cli("--out", str(cut), *args, kill_after=kill_after)
    proc = subprocess.run(cmd, env=env, timeout=300)
    assert proc.returncode == -signal.SIGKILL
    assert not (cut / "summary.json").exists()
    cp = checkpoint.load(cut / checkpoint.CHECKPOINT, Specimen(5, 5))
    assert cp.next_increment == kill_after + 1
    assert main(["run", "--resume", str(cut), "--quiet"]) == 0
    assert _tree(cut) == _tree(ref)


def test_memory_guard_stops_cleanly_and_keeps_files(tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["run", "--out", str(out), "--quiet", "--set", "loading.sigma_max=3",
            "--set", "output.max_memory_gb=0.0005", "--set", "output.checkpoint_every=5",
            "--set", "output.checkpoint_seconds=0"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    # the state or the records (issue 16.3: both count) reach the cap first
    assert "memory: expected the " in err and "to fit in 0.0005 GB" in err
    assert "[output] max_memory_gb" in err
    assert not (out / "summary.json").exists()
    stopped = json.loads((out / "stopped.json").read_text())
    assert stopped["error"] == "CapacityError" and not stopped["complete"]
    # what was written is kept: the finished increments and the last checkpoint
    assert (out / checkpoint.CHECKPOINT).exists() and (out / "series.csv").exists()
    rows = (out / "series.csv").read_text().splitlines()[1:]
    assert stopped["increments_done"] == len(rows) > 5
    # 0.5 MB at 42 bytes per node: the state held at most ~11900 nodes ~ 6000 grains
    assert int(rows[-1].split(",")[2]) * 2 * 42 <= 0.0005e9


def test_a_memory_stop_is_resumed_with_a_larger_cap(tmp_path, capsys):
    """The stop's message names the way on (``--resume DIR --max-memory-gb GB``); a resume
    under too small a cap stops again naming that option; a larger one finishes the run,
    the same run as one never capped, with the scene (and run id) it was started with."""
    keys = ["--set", "loading.sigma_max=3", "--set", "output.checkpoint_every=5",
            "--set", "output.checkpoint_seconds=0", "--quiet"]
    out, ref = tmp_path / "o", tmp_path / "ref"
    assert main(["run", "--out", str(out), "--set", "output.max_memory_gb=0.0005", *keys]) == 2
    err = capsys.readouterr().err
    assert "--resume DIR --max-memory-gb GB" in err
    scene_before = (out / "scene.toml").read_bytes()
    assert main(["run", "--resume", str(out), "--max-memory-gb", "0.0006", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--max-memory-gb = 0.0006" in err
    assert "a larger --max-memory-gb" in err
    assert main(["run", "--resume", str(out), "--max-memory-gb", "2", "--quiet"]) == 0
    assert (out / "scene.toml").read_bytes() == scene_before
    assert not (out / "stopped.json").exists()
    assert main(["run", "--out", str(ref), "--set", "output.max_memory_gb=2", *keys]) == 0
    for name in ("series.csv", "levels.csv", "distributions.csv"):
        assert (out / name).read_bytes() == (ref / name).read_bytes(), name
    a, b = (json.loads((d / "summary.json").read_text()) for d in (out, ref))
    assert a["run_id"] != b["run_id"]  # the scenes differ by their cap, and only by it
    assert a["grains"] == b["grains"] and a["fractal_dimension"] == b["fractal_dimension"]


def test_max_memory_gb_needs_resume(tmp_path, capsys):
    assert main(["run", "--out", str(tmp_path / "o"), "--max-memory-gb", "1"]) == 2
    err = capsys.readouterr().err
    assert "--max-memory-gb: expected --resume DIR" in err and "output.max_memory_gb" in err
    assert not (tmp_path / "o").exists()
    assert main(["run", "--resume", str(tmp_path / "o"), "--max-memory-gb", "0"]) == 2
    assert "--max-memory-gb: expected a number of GB > 0" in capsys.readouterr().err


def test_memory_budget_from_the_environment(monkeypatch):
    monkeypatch.setenv(ENV_MAX_MEMORY, "0.000001")  # 1 kB: not even the initial 50 grains
    with pytest.raises(CapacityError, match=ENV_MAX_MEMORY):
        Grains(Specimen(5, 5))
    monkeypatch.setenv(ENV_MAX_MEMORY, "lots")
    with pytest.raises(CapacityError, match="expected a number of GB > 0 and <= 1e.09, got 'lots'"):
        Budget()
    monkeypatch.delenv(ENV_MAX_MEMORY)
    assert Budget().limit()[0] > 0  # MemAvailable


def test_huge_specimen_is_refused_before_allocating(tmp_path, capsys):
    assert main(["run", "--out", str(tmp_path), "--set", "specimen.nx=100000",
                 "--set", "specimen.ny=100000"]) == 2
    err = capsys.readouterr().err
    assert "memory: expected the grain state to fit" in err and "20000000000 grains" in err


def test_capacity_hint_is_cut_to_the_budget():
    g = Grains(Specimen(5, 5), capacity=2**30, budget=Budget(0.01))
    assert g.nbytes <= 0.01e9 and g.n_leaves == 50


@pytest.mark.parametrize("crash_at", [3, 5])
def test_palmer_sanderson_resume_gives_the_same_summary(tmp_path, crash_at):
    # issue 11: the rule kept "this generation split nothing" outside the state
    scene = Scene.from_dict({"seed": 1, "specimen": {"nx": 1, "ny": 1},
                             "breakage": {"rule": "palmer-sanderson", "p": 0.3},
                             "loading": {"max_increments": 40},
                             "output": {"checkpoint_every": 1, "checkpoint_seconds": 0}})
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    run_scene(scene, ref)
    with pytest.raises(_Crash):
        run_scene(scene, cut, (_CrashAt(crash_at),))
    resume_run(cut)
    assert _outputs(cut) == _outputs(ref)


@pytest.mark.slow
@pytest.mark.parametrize("kill_after", [1, 6, 17])
def test_palmer_sanderson_p01_seed2_sigkill_resume_is_byte_identical(tmp_path, kill_after):
    # issue 16.2, its exact case: resumed ended with 56 grains, uninterrupted with 53
    args = ["--seed", "2", "--set", "breakage.rule=palmer-sanderson", "--set", "breakage.p=0.1",
            "--set", "loading.max_increments=40", "--set", "output.checkpoint_every=1",
            "--set", "output.checkpoint_seconds=0", "--quiet"]
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    assert main(["run", "--out", str(ref), *args]) == 0
    cmd, env = _cli("--out", str(cut), *args, kill_after=kill_after)
    assert subprocess.run(cmd, env=env, timeout=300).returncode == -signal.SIGKILL
    assert main(["run", "--resume", str(cut), "--quiet"]) == 0
    assert _tree(cut) == _tree(ref)


@pytest.mark.parametrize(("rule", "scheme"), slow_but(PAIRS, ("weibull", "quenched"), unpack=True))
def test_resume_counts_the_checkpoints_arrays_while_the_state_is_rebuilt(tmp_path, rule, scheme):
    """A checkpoint's arrays are held while the state is built beside them: the guard
    counts both (a cap the state alone fits, but not both, is refused before allocating),
    for every rule and scheme (quenched adds its strengths to the file)."""
    out = tmp_path / "o"
    scene = Scene.from_dict({"breakage": {"rule": rule},
                             "loading": {"sigma_max": 1e9, "max_grains": 60_000, "scheme": scheme},
                             "output": {"checkpoint_every": 1, "checkpoint_seconds": 0,
                                        "geometry": False}})

    class CrashPast:  # after the checkpoint of the first increment past 20 000 grains
        def on_increment(self, state, row):
            if state.n_leaves > 20_000:
                raise _Crash

        def on_end(self, state, reason):
            pass

    with pytest.raises(_Crash):
        run_scene(scene, out, (CrashPast(),))
    path = out / checkpoint.CHECKPOINT
    before = {p.name: p.read_bytes() for p in path.iterdir()}
    z, _ = checkpoint.read_parts(path)
    # the node columns the state is rebuilt from (child, cnt and leaves follow from the tree)
    known = {"g_level_counts", "g_level_splits", "g_cnt_split"}
    held = sum(z[k].nbytes for k in z if k.startswith("g_") and k not in known)
    n_nodes, n_splits = z["g_rx"].size, z["g_cnt_split"].shape[0]
    n_leaves = n_nodes - n_splits
    known |= {"g_rx", "g_ry", "g_dirs", "g_level", "g_parent", "g_birth"}
    extra = sum(z[k].dtype.itemsize for k in z if k.startswith("g_") and k not in known)
    assert (extra > 0) == (scheme == "quenched")  # the strengths, one float64 per node
    need = n_nodes * (BYTES_PER_NODE + extra) + n_leaves * BYTES_PER_LEAF
    total = sum(z[k].nbytes for k in z)  # what the reader checks against the cap
    assert need > 10_000 * BYTES_PER_NODE and total < need + held
    tight = Budget((total + need + held) / 2 / 1e9)
    with pytest.raises(CapacityError, match=r"checkpoint's arrays \(.* GB, held while the state "
                                            r"is rebuilt\) and the grain state of \d+ grains"):
        checkpoint.load(path, Specimen(5, 5), budget=tight)
    assert {p.name: p.read_bytes() for p in path.iterdir()} == before  # nothing lost
    cp = checkpoint.load(path, Specimen(5, 5), budget=Budget((need + held) * 1.01 / 1e9))
    assert cp.state.n_leaves == n_leaves and cp.state.n_nodes == n_nodes
