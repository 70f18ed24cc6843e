"""Running a scene into its run directory, with checkpoints, and resuming it.

:func:`run_scene` steps a :class:`~trisplit.model.simulation.Simulation`
with a :class:`~trisplit.io.checkpoint.Checkpointer` among its observers
and writes the run directory (:class:`~trisplit.io.rundir.RunDir`) as it
goes; :func:`resume_run` restores the last checkpoint into a fresh
simulation and finishes it, writing the same bytes as an uninterrupted run
(``timing.json`` apart).
"""

from __future__ import annotations

import time
from pathlib import Path

from trisplit.engine.memory import Budget
from trisplit.errors import CapacityError, DepthLimitError, RunDirError, TrisplitError
from trisplit.io import checkpoint
from trisplit.io.checkpoint import Checkpointer
from trisplit.io.interrupt import stop_on_signal
from trisplit.io.ownership import lock
from trisplit.io.rundir import RunDir
from trisplit.model.run import Run, run_id
from trisplit.model.scene import Scene
from trisplit.model.simulation import Simulation

__all__ = ["run_scene", "resume_run", "read_run_scene"]


def _execute(sim: Simulation, d: RunDir, manifest: dict | None = None) -> Run:
    """Step ``sim`` to a stop with checkpoints into ``d``; write the run, or what there is.

    ``manifest``: the checkpoint a resumed run was loaded from, which its checkpoints extend.
    """
    o = sim.scene.output
    saver = Checkpointer(d.checkpoint, sim.rng, sim.recorder, o.checkpoint_every,
                         o.checkpoint_seconds, sim.elapsed, sim.scene.to_dict(),
                         run_id=run_id(sim.scene.to_dict()), manifest=manifest)
    sim.observers.insert(0, saver)
    try:
        with stop_on_signal(saver):  # Ctrl-C: a checkpoint after this increment (io.interrupt)
            result = sim.run()
    except (DepthLimitError, CapacityError) as exc:
        _write_stopped(sim.result("error"), d, exc)
        raise
    except MemoryError as exc:
        # numpy or the records could not allocate: the documented clean stop
        err = CapacityError(f"memory: expected the run to fit, got MemoryError at increment "
                            f"{sim.increment} ({exc or 'allocation failed'}); free memory, "
                            f"then --resume (with --max-memory-gb to set a cap)")
        _write_stopped(sim.result("error"), d, err)
        raise err from None
    t_write = time.perf_counter()
    d.write_results(result)
    d.write_summary(result.summary)
    _figures(result, d)
    d.finish()
    result.path = d.path
    result.write_time = time.perf_counter() - t_write
    return result


def _figures(run: Run, d: RunDir) -> None:
    """The run's figures, if its scene asks for them (``[output] figures``)."""
    if run.scene.output.figures:
        from trisplit.plots.figures import write_run_figures  # matplotlib only when asked for

        write_run_figures(run, d.figures)


def _write_stopped(result: Run, d: RunDir, exc: Exception) -> None:
    """The files of a run that stopped on an error: everything but summary.json.

    ``stopped.json`` says why; series and levels hold the increments that
    finished, ``grains.npz`` the state where the run stopped (possibly part
    way through an increment). A failure to write these (the machine may be
    out of memory) leaves the last checkpoint as the record.
    """
    info = {"complete": False, "error": type(exc).__name__, "message": str(exc),
            "increments_done": len(result.recorder.increment), "grains": int(result.state.n_leaves),
            "deepest_level": int(result.state.levels().max()) if result.state.n_leaves else 0,
            "run_id": run_id(result.scene.to_dict())}
    result.recorder.release()  # what it holds goes to disk now; free it first
    try:
        d.write_results(result)
        _figures(result, d)
    except (MemoryError, OSError):
        info["files"] = "not written; see the last checkpoint"
    d.write_stopped(info)


def write_stopped_before(scene: Scene, d: RunDir, exc: Exception) -> None:
    """``stopped.json`` for a run refused after its directory was made (nothing ran)."""
    d.write_stopped({"complete": False, "error": type(exc).__name__, "message": str(exc),
                     "increments_done": 0, "run_id": run_id(scene.to_dict())})


def _same_scene(saved: dict | None, scene: Scene) -> bool:
    """Whether a checkpoint's scene is ``scene`` (keys added since it was written at their defaults)."""
    if saved is None:
        return True
    try:
        return Scene.from_dict(saved, scene.name).to_dict() == scene.to_dict()
    except TrisplitError:
        return False


def run_scene(scene: Scene, out: str | Path, observers: tuple = (),
              overwrite: bool = False) -> Run:
    """Simulate ``scene`` and write its run directory ``out``.

    ``scene.toml`` is written first (so the run can be resumed), checkpoints
    as the scene asks, ``summary.json`` last. If the run stops on a
    :class:`~trisplit.errors.DepthLimitError` or
    :class:`~trisplit.errors.CapacityError`, the files written so far are
    kept, ``stopped.json`` says why, no ``summary.json`` is written, and the
    error is raised again. An error found before the first increment (a
    memory cap from the environment that cannot be read, a specimen too large
    for it) leaves ``stopped.json`` beside ``scene.toml`` the same way.

    ``out`` holding another run is refused unless ``overwrite``, which
    removes that run's files first (:meth:`RunDir.start`); the directory is
    locked while the run writes (:func:`trisplit.io.ownership.lock`).
    """
    d = RunDir(out)
    with lock(d.path):
        d.start(overwrite)
        d.write_scene(scene)
        try:
            sim = Simulation(scene, observers)
        except (TrisplitError, MemoryError) as exc:
            write_stopped_before(scene, d, exc)
            raise
        return _execute(sim, d)


def read_run_scene(out: str | Path) -> Scene:
    """The scene of a run directory to resume (its ``scene.toml``)."""
    try:
        return RunDir(out).read_scene()
    except RunDirError as exc:  # the directory's error, said of the argument resume
        raise RunDirError(exc.detail, argument="resume", value=str(Path(out)), spaced=True) from None


def resume_run(out: str | Path, observers: tuple = (), max_memory_gb: float | None = None) -> Run:
    """Continue the run in ``out`` from its last checkpoint and finish it.

    Without a checkpoint (the run stopped before its first) the run starts
    again from increment 1, which gives the same files as well.

    ``max_memory_gb`` caps the memory of this part of the run in place of
    the scene's ``[output] max_memory_gb`` (and ``TRISPLIT_MAX_MEMORY_GB``):
    the way to go on past a memory stop. The scene, its run id and every
    file are unchanged by it (editing the key in ``scene.toml`` would make
    the checkpoint a different scene's).

    Raises
    ------
    RunDirError
        ``out`` is not a run directory, is already complete, or its
        checkpoint does not belong to its scene. Messages start with
        ``resume 'DIR'``.
    """
    d = RunDir(out)
    scene = read_run_scene(d.path)
    budget = None if max_memory_gb is None else Budget(max_memory_gb, source="--max-memory-gb")
    with lock(d.path):
        return _resume(d, scene, observers, budget)


def _resume(d: RunDir, scene: Scene, observers: tuple, budget) -> Run:
    if d.summary.exists():
        raise RunDirError("expected an unfinished run, got a complete one (summary.json exists)",
                          argument="resume", value=str(d.path), spaced=True)
    d.clean_partial()
    if (d / checkpoint.LEGACY).exists() and not d.has_checkpoint():
        raise RunDirError(f"expected a checkpoint of this trisplit ({checkpoint.CHECKPOINT}/), got "
                          f"{checkpoint.LEGACY} of an earlier version: resume it with that "
                          f"version, or run the scene again", argument="resume",
                          value=str(d.path), spaced=True)
    sim = Simulation(scene, observers, budget)
    manifest = None
    if d.has_checkpoint():
        cp = checkpoint.load(d.checkpoint, sim.state.specimen, sim.recorder, sim.state.budget,
                             scene.loading.max_grains)
        if not _same_scene(cp.scene, scene) or cp.run_id != d.run_id():
            raise RunDirError("expected a checkpoint of the scene in scene.toml, got one of a "
                              "different scene", argument="resume", value=str(d.path), spaced=True)
        sim.restore(cp.state, cp.rng, cp.next_increment, cp.elapsed)
        manifest = cp.manifest
    return _execute(sim, d, manifest)
