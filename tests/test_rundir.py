"""The model object (Simulation) and the one run directory (RunDir, open_run)."""

import subprocess
import sys

import numpy as np
import pytest

from trisplit.errors import RunDirError
from trisplit.io.run_reader import open_run
from trisplit.io.rundir import SERIES_COLUMNS, RunDir, snapshot_order
from trisplit.io.runner import resume_run
from trisplit.model.run import simulate
from trisplit.model.scene import Scene
from trisplit.model.simulation import Simulation


def _scene(**output):
    return Scene.from_dict({"seed": 2, "loading": {"sigma_max": 1.5},
                            "output": {"snapshot_every": 15, **output}})


def test_step_runs_one_increment_and_run_finishes_like_simulate():
    scene = _scene()
    sim = Simulation(scene)
    rows = [sim.step() for _ in range(3)]
    assert [r.increment for r in rows] == [1, 2, 3] and sim.increment == 4
    assert not sim.stopped and sim.reason is None
    assert rows[1].sigma == pytest.approx(rows[0].sigma * (1 + scene.loading.dlnsigma))
    run = sim.run()
    assert sim.stopped and sim.reason == "sigma_max" and sim.step() is None
    whole = simulate(scene)
    assert run.summary == whole.summary
    assert all(np.array_equal(run.series[k], whole.series[k]) for k in whole.series)


def test_observers_hear_every_increment_and_the_end_once():
    heard = []

    class Ear:
        def on_increment(self, state, row):
            heard.append(row.increment)

        def on_end(self, state, reason):
            heard.append(reason)

    run = Simulation(_scene(), (Ear(),)).run()
    assert heard == [*range(1, run.summary["increments"] + 1), "sigma_max"]


@pytest.mark.parametrize("geometry", [True, False])
def test_open_run_gives_back_the_run_in_memory(tmp_path, geometry):
    run = simulate(_scene(geometry=geometry, state=geometry))
    again = open_run(run.write(tmp_path / "out"))
    assert again.summary == run.summary
    assert again.summary["fractal_dimension"] == run.summary["fractal_dimension"]
    for col in SERIES_COLUMNS:
        assert again.series[col].dtype.kind == run.series[col].dtype.kind
        assert np.array_equal(again.series[col], run.series[col]), col
    assert len(run.snapshots) >= 3
    for k in ("snapshot", "increment", "sigma", "counts"):
        assert np.array_equal(again.levels[k], run.levels[k]), k
    for a, b in zip(again.snapshots, run.snapshots, strict=True):
        assert (a.label, a.increment, a.sigma) == (b.label, b.increment, b.sigma)
        assert (a.geometry is None) == (not geometry)
        if geometry:
            assert a.geometry.keys() == b.geometry.keys()
            assert all(np.array_equal(a.geometry[k], b.geometry[k]) for k in b.geometry)
    if geometry:
        assert np.array_equal(again.state.level_counts, run.state.level_counts)
        assert np.array_equal(again.state.vertices_float(), run.state.vertices_float())
        assert np.array_equal(again.state.level_splits, run.state.level_splits)
    else:
        assert again.state is None and again.recorder is None


def test_an_opened_run_writes_the_same_bytes_again(tmp_path):
    first = simulate(_scene(geometry=True)).write(tmp_path / "a")
    open_run(first).write(tmp_path / "b")
    files = sorted(p.relative_to(first) for p in first.rglob("*")
                   if p.is_file() and p.name != "timing.json")
    assert len(files) >= 8 and "grains.npz" in {f.name for f in files}
    for f in files:
        assert (first / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f


def test_open_run_gives_nan_back_for_null(tmp_path):
    run = simulate(Scene.from_dict({"loading": {"sigma_max": 1.2}}))  # too short for a slope
    assert np.isnan(run.summary["compression_exponent"])
    again = open_run(run.write(tmp_path))
    same = {k: v for k, v in run.summary.items() if v == v}  # noqa: PLR0124 - NaN test
    assert {k: again.summary[k] for k in same} == same
    assert all(np.isnan(again.summary[k]) for k in run.summary.keys() - same.keys())


def test_snapshot_labels_sort_past_z(tmp_path):
    d = RunDir(tmp_path)
    (tmp_path / "snapshots").mkdir()
    for label in ("B", "AA", "Z", "A", "AB"):
        (tmp_path / "snapshots" / f"{label}.npz").write_bytes(b"")
    assert d.snapshot_labels() == ["A", "B", "Z", "AA", "AB"]
    assert sorted(["AB", "BA", "C"], key=snapshot_order) == ["C", "AB", "BA"]


def test_open_run_and_resume_errors_name_no_cli_flag(tmp_path):
    with pytest.raises(RunDirError, match="expected a finished trisplit run directory") as e:
        open_run(tmp_path)
    assert "--" not in str(e.value)
    with pytest.raises(RunDirError, match=r"^resume '.*': expected a run directory") as e:
        resume_run(tmp_path / "nothing")
    assert "--" not in str(e.value)


def test_readers_of_run_directories_do_not_load_the_loop():
    code = ("import sys, trisplit.io.export._load, trisplit.io.validate.files, "
            "trisplit.plots.figures; "
            "print(sorted(m for m in ('trisplit.io.runner', 'trisplit.model.simulation') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"PYTHONPATH": ":".join(sys.path)}, check=True).stdout
    assert out.strip() == "[]"
