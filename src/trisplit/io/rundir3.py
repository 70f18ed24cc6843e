"""The files of a 3D run: the 2D run directory's names, with 3D sizes and geometry.

``scene.toml``, ``series.csv`` (same columns; ``new_surface`` is an area in
``d0**2``), ``levels.csv``, ``distributions.csv`` (``d_mm`` = ``d0 2**(-k/3)``,
``percent_finer_by_mass`` = by volume), ``fits.csv`` (3D ``D``),
``snapshots/<label>.npz`` (``vertices`` ``(n, 4, 3)`` exact lattice integers,
``level``, ``coordination``, ``parent``, ``birth``, ``node``), ``grains.npz``
(the same columns of the final grains, plus ``specimen = [nx, ny, nz, S]``
and ``dim = 3``) and ``summary.json`` last. Resuming a 3D run from a
checkpoint is not supported.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trisplit.analysis import measures as analysis
from trisplit.analysis import measures3 as m3
from trisplit.io.files import write_csv, write_npz
from trisplit.io.rundir import SERIES_COLUMNS, RunDir

__all__ = ["write_results3", "write_run3", "read_grains3"]


def write_results3(d: RunDir, run) -> None:
    """Every file of the 3D ``run`` but ``scene.toml`` and ``summary.json``."""
    s = run.series
    write_csv(d.series, SERIES_COLUMNS, zip(*(s[c] for c in SERIES_COLUMNS)))
    snaps = run.snapshots
    deepest = max([int(np.flatnonzero(sn.level_counts)[-1]) for sn in snaps] + [0])
    header = ["snapshot", "increment", "sigma", "grains"] + [f"level_{k}" for k in range(deepest + 1)]
    write_csv(d.levels, header, ([sn.label, sn.increment, sn.sigma, int(sn.level_counts.sum()),
                                  *sn.level_counts[: deepest + 1]] for sn in snaps))
    d0 = run.scene.material.d0
    rows = []
    for sn in snaps:
        c = sn.level_counts[: deepest + 1]
        cols = (m3.sizes3(deepest + 1, d0), c, analysis.number_larger(c),
                analysis.percent_larger(c), m3.percent_finer_by_volume(c))
        rows += [[sn.label, sn.sigma, k, *(col[k] for col in cols)] for k in range(deepest + 1)]
    write_csv(d.path / d.DISTRIBUTIONS, ["snapshot", "sigma", "level", "d_mm", "count",
                                         "number_larger", "percent_larger",
                                         "percent_finer_by_mass"], rows)
    fits = m3.fractal_fits3([sn.level_counts for sn in snaps])
    write_csv(d.path / d.FITS, ["snapshot", "sigma", "D", "A", "first_level", "last_level", "r2"],
              ([sn.label, sn.sigma, f.D, f.A, *f.levels, f.r2] for sn, f in zip(snaps, fits)))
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
