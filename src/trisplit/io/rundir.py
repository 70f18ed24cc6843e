"""A run directory: the files of one run, written as it goes, resumable.

The run directory holds (DESIGN.md, product contract):

* ``summary.json``: final figures, the seed and the resolved scene;
* ``series.csv``: one row per increment (``increment, sigma, grains,
  splits, rounds, new_surface, voids_ratio, uniformity``);
* ``levels.csv``: counts per level at each snapshot ``A, B, C, ...``;
* ``distributions.csv``: per snapshot and level, ``d`` (mm), ``N(L >= d)``,
  % by number larger and % finer by mass (Fig. 5(a)-(d));
* ``fits.csv``: per snapshot, ``D`` and ``A`` of eq. (25) and the levels fitted;
* ``snapshots/<label>.npz``: grain geometry at each snapshot, if the scene
  asks for it (``[output] geometry``);
* ``grains.npz``: every node of the split tree (level, parent, birth
  increment, exact lattice geometry), if ``[output] state``;
* ``scene.toml``: the scene as run, written first; ``timing.json``: wall time;
* ``checkpoint.npz`` while the run is going (:mod:`trisplit.io.checkpoint`),
  removed once ``summary.json`` is written;
* ``stopped.json`` instead of ``summary.json`` if the run stopped on an
  error (depth or memory limit): the partial files are kept.
* ``figures/``: Fig. 1, the Fig. 5/6 panels and the Fig. 7 array (PNG and
  SVG), if ``[output] figures``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import tomli_w

from trisplit.analysis import measures as analysis
from trisplit.errors import CapacityError, DepthLimitError, RunDirError
from trisplit.io import checkpoint
from trisplit.io.checkpoint import CHECKPOINT, Checkpointer
from trisplit.io.files import atomic_write, write_csv, write_json, write_npz
from trisplit.model.run import Run, _Parts
from trisplit.model.scene import Scene, load_scene

__all__ = ["run_scene", "resume_run", "read_run_scene", "write_run", "run_dir_file",
           "SERIES_COLUMNS", "STOPPED"]

STOPPED = "stopped.json"

SERIES_COLUMNS = ["increment", "sigma", "grains", "splits", "rounds",
                  "new_surface", "voids_ratio", "uniformity"]


def _write_results(result: Run, out: Path) -> None:
    s = result.series
    write_csv(out / "series.csv", SERIES_COLUMNS, zip(*(s[c] for c in SERIES_COLUMNS)))
    snaps = result.recorder.snapshots
    deepest = max([int(np.flatnonzero(sn.level_counts)[-1]) for sn in snaps] + [0])
    header = ["snapshot", "increment", "sigma", "grains"] + [f"level_{k}" for k in range(deepest + 1)]
    write_csv(out / "levels.csv", header, (
        [sn.label, sn.increment, sn.sigma, int(sn.level_counts.sum()), *sn.level_counts[: deepest + 1]]
        for sn in snaps
    ))
    d0 = result.scene.material.d0
    rows = []
    for sn in snaps:
        c = sn.level_counts[: deepest + 1]
        cols = (analysis.sizes(deepest + 1, d0), c, analysis.number_larger(c),
                analysis.percent_larger(c), analysis.percent_finer_by_mass(c))
        rows += [[sn.label, sn.sigma, k, *(col[k] for col in cols)] for k in range(deepest + 1)]
    write_csv(out / "distributions.csv", ["snapshot", "sigma", "level", "d_mm", "count",
                                          "number_larger", "percent_larger",
                                          "percent_finer_by_mass"], rows)
    fits = analysis.fractal_fits([sn.level_counts for sn in snaps]) if snaps else []
    write_csv(out / "fits.csv", ["snapshot", "sigma", "D", "A", "first_level", "last_level", "r2"],
              ([sn.label, sn.sigma, f.D, f.A, *f.levels, f.r2] for sn, f in zip(snaps, fits)))
    for sn in snaps:
        if sn.geometry is not None:
            write_npz(out / "snapshots" / f"{sn.label}.npz",
                      {**sn.geometry, "increment": np.int64(sn.increment), "sigma": np.float64(sn.sigma)})
    if result.scene.output.state:
        sp = result.state.specimen
        write_npz(out / "grains.npz", {
            **result.state.columns(),
            "specimen": np.array([sp.nx, sp.ny, result.state.S, int(sp.periodic)], dtype=np.int64),
        })
    if result.scene.output.figures:
        from trisplit.plots.figures import (
            write_run_figures,  # matplotlib only when asked for
        )

        write_run_figures(out)
    write_json(out / "timing.json", {"wall_time_s": round(result.wall_time, 3)})


def _write_scene(scene: Scene, out: Path) -> None:
    atomic_write(out / "scene.toml", tomli_w.dumps(scene.to_dict()).encode())


def write_run(result: Run, out: str | Path) -> Path:
    """Write a finished run's files into ``out`` (summary.json last)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _write_scene(result.scene, out)
    _write_results(result, out)
    write_json(out / "summary.json", result.summary)
    return out


def _execute(parts: _Parts, out: Path, observers: tuple) -> Run:
    """Load ``parts`` with checkpoints into ``out``; write the run, or what there is."""
    o = parts.scene.output
    saver = Checkpointer(out / CHECKPOINT, parts.rng, parts.recorder, o.checkpoint_every,
                         o.checkpoint_seconds, parts.elapsed, parts.scene.to_dict())
    t0 = time.perf_counter()
    try:
        result = parts.crush((saver, *observers))
    except (DepthLimitError, CapacityError) as exc:
        _write_stopped(parts.result("error", t0), out, exc)
        raise
    write_run(result, out)
    (out / CHECKPOINT).unlink(missing_ok=True)
    (out / STOPPED).unlink(missing_ok=True)
    return result


def _write_stopped(result: Run, out: Path, exc: Exception) -> None:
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
        _write_results(result, out)
    except (MemoryError, OSError):
        info["files"] = "not written; see the last checkpoint"
    write_json(out / STOPPED, info)


def _start(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("summary.json", STOPPED, CHECKPOINT):
        # an old summary must not vouch for new, unfinished files, nor an
        # old checkpoint be resumed into a new run
        (out / stale).unlink(missing_ok=True)


def run_scene(scene: Scene, out: str | Path, observers: tuple = ()) -> Run:
    """Simulate ``scene`` and write its run directory ``out``.

    ``scene.toml`` is written first (so the run can be resumed), checkpoints
    as the scene asks, ``summary.json`` last. If the run stops on a
    :class:`~trisplit.errors.DepthLimitError` or
    :class:`~trisplit.errors.CapacityError`, the files written so far are
    kept, ``stopped.json`` says why, no ``summary.json`` is written, and the
    error is raised again.
    """
    out = Path(out)
    _start(out)
    _write_scene(scene, out)
    return _execute(_Parts.fresh(scene), out, observers)


def run_dir_file(out: str | Path, name: str, what: str = "a run directory",
                 hint: str = "") -> Path:
    """``out / name``, or a :class:`RunDirError` saying which of the two is missing."""
    out = Path(out)
    if not out.is_dir():
        raise RunDirError(f"{str(out)!r}: expected {what}, got "
                          f"{'a file' if out.exists() else 'no such directory'}")
    path = out / name
    if not path.is_file():
        raise RunDirError(f"{str(out)!r}: expected {what} with {name}, got none{hint}")
    return path


def read_run_scene(out: str | Path) -> Scene:
    """The scene of a run directory (its ``scene.toml``)."""
    try:
        return load_scene(run_dir_file(out, "scene.toml"))
    except RunDirError as exc:
        raise RunDirError(f"--resume {exc}") from None


def resume_run(out: str | Path, observers: tuple = ()) -> Run:
    """Continue the run in ``out`` from its last checkpoint and finish it.

    Without a checkpoint (the run stopped before its first) the run starts
    again from increment 1, which gives the same files as well.

    Raises
    ------
    RunDirError
        ``out`` is not a run directory, is already complete, or its
        checkpoint does not belong to its scene.
    """
    out = Path(out)
    scene = read_run_scene(out)
    if (out / "summary.json").exists():
        raise RunDirError(f"--resume {str(out)!r}: expected an unfinished run, got a complete "
                          f"one (summary.json exists)")
    for tmp in [*out.glob(".*.tmp"), *out.glob("snapshots/.*.tmp")]:
        tmp.unlink()  # a write the crash cut short; its final name was never given
    parts = _Parts.fresh(scene)
    cp_path = out / CHECKPOINT
    if cp_path.exists():
        cp = checkpoint.load(cp_path, parts.state.specimen, parts.recorder, parts.state.budget)
        if cp.scene is not None and cp.scene != scene.to_dict():
            raise RunDirError(f"--resume {str(out)!r}: expected checkpoint.npz of the scene in "
                              f"scene.toml, got one of a different scene")
        parts.state, parts.rng = cp.state, cp.rng
        parts.first_increment, parts.elapsed = cp.next_increment, cp.elapsed
    return _execute(parts, out, observers)
