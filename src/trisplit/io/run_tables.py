"""The four tables of a run directory, for either dimension.

``series.csv`` (one row per increment), ``levels.csv`` (counts per level at
each snapshot), ``distributions.csv`` (per snapshot and level: size, count,
N(L >= d), % larger by number, % finer by mass or volume) and ``fits.csv``
(eq. 25 per snapshot). The 2D and 3D runs differ only in the sizes of a
level, the mass (area or volume) of a grain and the fit, which the caller
passes in; the file names come from :class:`~trisplit.io.rundir.RunDir`.
"""

from __future__ import annotations

import numpy as np

from trisplit.analysis import measures as analysis
from trisplit.io.files import write_csv

__all__ = ["SERIES_COLUMNS", "write_tables"]

SERIES_COLUMNS = ["increment", "sigma", "grains", "splits", "rounds",
                  "new_surface", "voids_ratio", "uniformity"]

_DISTRIBUTION_COLUMNS = ["snapshot", "sigma", "level", "d_mm", "count", "number_larger",
                         "percent_larger", "percent_finer_by_mass"]
_FIT_COLUMNS = ["snapshot", "sigma", "D", "A", "first_level", "last_level", "r2"]


def write_tables(d, run) -> None:
    """Write ``run``'s four tables into the run directory ``d``.

    The sizes of a level, the % finer by mass (area or volume) and the fit
    of eq. (25) are those of the run's geometry
    (:class:`~trisplit.engine.geometry.Geometry`).

    Parameters
    ----------
    d : trisplit.io.rundir.RunDir
    run : trisplit.model.run.Run
    """
    geo = run.geometry
    sizes, percent_finer, fractal_fits = geo.sizes, geo.percent_finer, geo.fractal_fits
    s = run.series
    write_csv(d.series, SERIES_COLUMNS, zip(*(s[c] for c in SERIES_COLUMNS)))
    snaps = run.snapshots
    deepest = max([int(np.flatnonzero(sn.level_counts)[-1]) for sn in snaps] + [0])
    header = (["snapshot", "increment", "sigma", "grains"]
              + [f"level_{k}" for k in range(deepest + 1)])
    write_csv(d.levels, header, (
        [sn.label, sn.increment, sn.sigma, int(sn.level_counts.sum()),
         *sn.level_counts[: deepest + 1]] for sn in snaps))
    size = sizes(deepest + 1, run.scene.material.d0)
    rows = []
    for sn in snaps:
        c = sn.level_counts[: deepest + 1]
        cols = (size, c, analysis.number_larger(c), analysis.percent_larger(c), percent_finer(c))
        rows += [[sn.label, sn.sigma, k, *(col[k] for col in cols)] for k in range(deepest + 1)]
    write_csv(d.path / d.DISTRIBUTIONS, _DISTRIBUTION_COLUMNS, rows)
    fits = fractal_fits([sn.level_counts for sn in snaps]) if snaps else []
    write_csv(d.path / d.FITS, _FIT_COLUMNS,
              ([sn.label, sn.sigma, f.D, f.A, *f.levels, f.r2] for sn, f in zip(snaps, fits)))
