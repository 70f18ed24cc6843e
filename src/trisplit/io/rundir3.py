"""The files of a 3D run: the 2D run directory's names, with 3D sizes and geometry.

``scene.toml``, ``series.csv`` (same columns; ``new_surface`` is an area in
``d0**2``), ``levels.csv``, ``distributions.csv`` (``d_mm`` = ``d0 2**(-k/3)``,
``percent_finer_by_mass`` = by volume), ``fits.csv`` (3D ``D``),
``snapshots/<label>.npz`` (``vertices`` ``(n, 4, 3)`` exact lattice integers,
``level``, ``coordination``, ``parent``, ``birth``, ``node``), ``grains.npz``
(the same columns of the final grains, plus ``specimen = [nx, ny, nz, S]``
and ``dim = 3``) and ``summary.json`` last. Checkpoints of a 3D run hold its
split history (:mod:`trisplit.io.checkpoint3`); ``--resume`` works as in 2D.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trisplit.analysis import measures3 as m3
from trisplit.io.files import write_npz
from trisplit.io.run_tables import write_tables
from trisplit.io.rundir import RunDir

__all__ = ["write_results3", "write_run3", "read_grains3"]


def write_results3(d: RunDir, run) -> None:
    """Every file of the 3D ``run`` but ``scene.toml`` and ``summary.json``."""
    write_tables(d, run, m3.sizes3, m3.percent_finer_by_volume, m3.fractal_fits3)
    snaps = run.snapshots
    for sn in snaps:
        if sn.geometry is not None:
            write_npz(d.snapshot(sn.label), {**sn.geometry, "increment": np.int64(sn.increment),
                                             "sigma": np.float64(sn.sigma), "dim": np.int64(3)})
    if run.scene.output.state and run.state is not None:
        sp = run.state.specimen
        write_npz(d.grains, {**run.state.columns(), "dim": np.int64(3),
                             "specimen": np.array([sp.nx, sp.ny, sp.nz, run.state.S], np.int64)})
    if run.scene.output.figures:
        from trisplit.plots.figures import write_run_figures  # matplotlib only when asked for

        write_run_figures(d.path)


def write_run3(run, out: str | Path) -> Path:
    """Write a finished 3D run's files into ``out`` (summary.json last)."""
    d = RunDir(out)
    d.write_scene(run.scene)
    write_results3(d, run)
    d.write_summary(run.summary)
    return d.path


def read_grains3(path) -> dict[str, np.ndarray]:
    """The arrays of a 3D ``grains.npz`` or snapshot ``.npz`` (``vertices``, ``level``, ...)."""
    from trisplit.io.files import read_npz

    return dict(read_npz(path))
