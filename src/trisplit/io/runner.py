"""Running a scene into its run directory, with checkpoints, and resuming it.

:func:`run_scene` steps a :class:`~trisplit.model.simulation.Simulation`
with a :class:`~trisplit.io.checkpoint.Checkpointer` among its observers
and writes the run directory (:class:`~trisplit.io.rundir.RunDir`) as it
goes; :func:`resume_run` restores the last checkpoint into a fresh
simulation and finishes it, writing the same bytes as an uninterrupted run
(``timing.json`` apart).
"""

from __future__ import annotations

from pathlib import Path

from trisplit.errors import CapacityError, DepthLimitError, RunDirError
from trisplit.io import checkpoint
from trisplit.io.checkpoint import Checkpointer
from trisplit.io.rundir import RunDir
from trisplit.model.run import Run
from trisplit.model.scene import Scene
from trisplit.model.simulation import Simulation

__all__ = ["run_scene", "resume_run", "read_run_scene"]


def _execute(sim: Simulation, d: RunDir) -> Run:
    """Step ``sim`` to a stop with checkpoints into ``d``; write the run, or what there is."""
    o = sim.scene.output
    saver = Checkpointer(d.checkpoint, sim.rng, sim.recorder, o.checkpoint_every,
                         o.checkpoint_seconds, sim.elapsed, sim.scene.to_dict())
    sim.observers.insert(0, saver)
    try:
        result = sim.run()
    except (DepthLimitError, CapacityError) as exc:
        _write_stopped(sim.result("error"), d, exc)
        raise
    d.write_results(result)
    d.write_summary(result.summary)
    d.finish()
    result.path = d.path
    return result


def _write_stopped(result: Run, d: RunDir, exc: Exception) -> None:
    """The files of a run that stopped on an error: everything but summary.json.

    ``stopped.json`` says why; series and levels hold the increments that
    finished, ``grains.npz`` the state where the run stopped (possibly part
    way through an increment). A failure to write these (the machine may be
    out of memory) leaves the last checkpoint as the record.
    """
    info = {"complete": False, "error": type(exc).__name__, "message": str(exc),
            "increments_done": len(result.recorder.increment), "grains": int(result.state.n_leaves),
            "deepest_level": int(result.state.levels().max()) if result.state.n_leaves else 0}
    try:
        d.write_results(result)
    except (MemoryError, OSError):
        info["files"] = "not written; see the last checkpoint"
    d.write_stopped(info)


def run_scene(scene: Scene, out: str | Path, observers: tuple = ()) -> Run:
    """Simulate ``scene`` and write its run directory ``out``.

    ``scene.toml`` is written first (so the run can be resumed), checkpoints
    as the scene asks, ``summary.json`` last. If the run stops on a
    :class:`~trisplit.errors.DepthLimitError` or
    :class:`~trisplit.errors.CapacityError`, the files written so far are
    kept, ``stopped.json`` says why, no ``summary.json`` is written, and the
    error is raised again.
    """
    d = RunDir(out)
    d.start()
    d.write_scene(scene)
    return _execute(Simulation(scene, observers), d)


def read_run_scene(out: str | Path) -> Scene:
    """The scene of a run directory to resume (its ``scene.toml``)."""
    try:
        return RunDir(out).read_scene()
    except RunDirError as exc:
        raise RunDirError(f"resume {exc}") from None


def resume_run(out: str | Path, observers: tuple = ()) -> Run:
    """Continue the run in ``out`` from its last checkpoint and finish it.

    Without a checkpoint (the run stopped before its first) the run starts
    again from increment 1, which gives the same files as well.

    Raises
    ------
    RunDirError
        ``out`` is not a run directory, is already complete, or its
        checkpoint does not belong to its scene. Messages start with
        ``resume 'DIR'``.
    """
    d = RunDir(out)
    scene = read_run_scene(d.path)
    if d.summary.exists():
        raise RunDirError(f"resume {str(d.path)!r}: expected an unfinished run, got a complete "
                          f"one (summary.json exists)")
    if scene.specimen.dim == 3:
        raise RunDirError(f"resume {str(d.path)!r}: expected a 2D run, got one with "
                          f"specimen.dim = 3 (3D runs cannot be resumed yet; run the scene again)")
    d.clean_partial()
    sim = Simulation(scene, observers)
    if d.checkpoint.exists():
        cp = checkpoint.load(d.checkpoint, sim.state.specimen, sim.recorder, sim.state.budget)
        if cp.scene is not None and cp.scene != scene.to_dict():
            raise RunDirError(f"resume {str(d.path)!r}: expected checkpoint.npz of the scene in "
                              f"scene.toml, got one of a different scene")
        sim.restore(cp.state, cp.rng, cp.next_increment, cp.elapsed)
    return _execute(sim, d)
