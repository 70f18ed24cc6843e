"""Nothing lost on a crash: atomic files, checkpoints, --resume, memory guard."""

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from trisplit.cli.main import main
from trisplit.engine.grains import Grains
from trisplit.engine.memory import ENV_MAX_MEMORY, Budget
from trisplit.engine.records import Recorder
from trisplit.engine.specimen import Specimen
from trisplit.errors import CapacityError
from trisplit.io import checkpoint
from trisplit.io.files import atomic_write
from trisplit.io.rundir import resume_run, run_scene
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
@pytest.mark.parametrize("crash_at", [3, 7, 30, 60])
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


def test_checkpoints_by_time(tmp_path):
    ticks = iter(range(1000))
    saver = checkpoint.Checkpointer(tmp_path / "cp.npz", np.random.default_rng(0),
                                    Recorder(),
                                    every=0, seconds=3.0, clock=lambda: float(next(ticks)))
    state = Grains(Specimen(1, 1))
    row = type("Row", (), {"increment": 1})()
    for i in range(1, 8):
        row.increment = i
        saver.on_increment(state, row)
    assert saver.written == 2 and (tmp_path / "cp.npz").exists()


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
    (done / checkpoint.CHECKPOINT).write_bytes(b"PK\x03\x04 truncated")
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


KILL_SCENE = ["--set", "loading.sigma_max=4", "--set", "loading.dlnsigma=0.003",
              "--set", "output.checkpoint_every=10", "--set", "output.checkpoint_seconds=0",
              "--seed", "11", "--quiet"]


def _cli(*args):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    return [sys.executable, "-m", "trisplit.cli.main", "run", *args], env


@pytest.mark.slow
def test_sigkill_then_resume_is_byte_identical(tmp_path):
    ref = tmp_path / "ref"
    cmd, env = _cli("--out", str(ref), *KILL_SCENE)
    subprocess.run(cmd, env=env, check=True, timeout=300)
    rnd = random.Random(20260)
    for attempt in range(6):
        cut = tmp_path / f"cut{attempt}"
        cmd, env = _cli("--out", str(cut), *KILL_SCENE)
        proc = subprocess.Popen(cmd, env=env)
        # wait for the first checkpoint, then kill at a random point after it
        t_end = time.monotonic() + 120
        while not (cut / checkpoint.CHECKPOINT).exists() and proc.poll() is None:
            assert time.monotonic() < t_end
            time.sleep(0.01)
        time.sleep(rnd.uniform(0.0, 2.0 / (attempt + 1)))
        if proc.poll() is not None:  # finished before the kill: try a shorter delay
            continue
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        assert not (cut / "summary.json").exists()
        done = checkpoint.load(cut / checkpoint.CHECKPOINT, Specimen(5, 5)).next_increment - 1
        assert done >= 10
        cmd, env = _cli("--resume", str(cut), "--quiet")
        subprocess.run(cmd, env=env, check=True, timeout=300)
        assert _outputs(cut) == _outputs(ref)
        return
    pytest.fail("every run finished before it could be killed")


def test_memory_guard_stops_cleanly_and_keeps_files(tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["run", "--out", str(out), "--quiet", "--set", "loading.sigma_max=3",
            "--set", "output.max_memory_gb=0.0005", "--set", "output.checkpoint_every=5",
            "--set", "output.checkpoint_seconds=0"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "memory: expected the grain state to fit in 0.0005 GB" in err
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


def test_memory_budget_from_the_environment(monkeypatch):
    monkeypatch.setenv(ENV_MAX_MEMORY, "0.000001")  # 1 kB: not even the initial 50 grains
    with pytest.raises(CapacityError, match=ENV_MAX_MEMORY):
        Grains(Specimen(5, 5))
    monkeypatch.setenv(ENV_MAX_MEMORY, "lots")
    with pytest.raises(CapacityError, match="expected a number of GB > 0, got 'lots'"):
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
