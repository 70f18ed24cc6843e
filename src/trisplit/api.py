"""The few functions a user of the Python API needs, over a run or a path.

:func:`export` and :func:`validate` take what :func:`trisplit.simulate`,
:func:`trisplit.open_run` or ``trisplit run`` give: a :class:`~trisplit.model.run.Run`,
in memory or read back, or the path of a run directory. A run in memory
and the same run read back give the same files and reports.

Examples
--------
>>> import tempfile, trisplit as ts
>>> scene = ts.load_scene("paper_fig5", set={"loading.sigma_max": 1.2, "output.figures": False})
>>> run = ts.simulate(scene)
>>> out = run.write(tempfile.mkdtemp())
>>> again = ts.open_run(out)
>>> again.summary["grains"] == run.summary["grains"]
True
>>> [p.suffix for p in ts.export(again, out / "crushing.pvd")][-1]
'.pvd'
>>> all(report.ok for report in ts.validate(again).values())
True
"""

from __future__ import annotations

from pathlib import Path

from trisplit.model.run import Run

__all__ = ["export", "validate", "fit"]


def export(run: Run | str | Path, out: str | Path | None = None, format: str | None = None, *,
           at: str | None = None, roi=None, color: str = "size", flat: bool = False,
           width: int = 1600, conforming: bool = False) -> list[Path]:
    """Write a run's grains as VTU/PVD, GLB, PLY, STL, SVG, DXF or PNG; return the files.

    Parameters
    ----------
    run : trisplit.model.run.Run or path
        A run (in memory, read back, or written) or a run directory.
    out : path, optional
        Output file; its extension picks the format unless ``format`` is given
        (default ``RUN_DIR/export/crushing.<ext>``).
    format : str, optional
        A name from :func:`trisplit.io.export.formats`.
    at, roi, color, flat, width, conforming
        As in :func:`trisplit.io.export.export`: an option the format, or the
        run's dimension, does not take is refused by name
        (:class:`~trisplit.errors.ExportError`, ``exc.argument``).
    """
    from trisplit.io.export import export as _export

    return _export(run, format, at, roi, color, out, flat=flat, width=width,
                   conforming=conforming)


def validate(run: Run | str | Path, at: str = "all") -> dict:
    """Independent geometry checks of a run, a run directory, or a ``.vtu``/``.pvd``; one report per frame.

    Each :class:`~trisplit.io.validate.geometry.Report` has ``ok`` and ``lines()``.
    """
    from trisplit.io.validate.files import validate_path, validate_run

    return validate_run(run, at) if isinstance(run, Run) else validate_path(run, at)


def fit(data, out: str | Path = "trisplit-fit", compression=None, **options):
    """``m``, ``a`` and ``sigma0`` of a measured sand, with a 95 % region (``trisplit fit``).

    Parameters
    ----------
    data : path or trisplit.studies.fit_data.FitData
        A grading CSV (``sigma_MPa, d_mm, percent_finer``; docs/fit.md), or
        data already read with :func:`trisplit.studies.fit_data.read_data`.
    out : path
        The fit directory (``setup.json``, ``candidates.csv``, ``fit.json``,
        ``best_curves.csv``); a rerun skips the candidates already there.
    compression : path, optional
        A compression CSV (``sigma_MPa, e``).
    **options
        As :func:`trisplit.studies.fit.run_fit`: ``fit``, ``fix``, ``seeds``,
        ``size``, ``max_grains``, ``refinements``, ``n_boot``, ``workers``, ...

    Returns
    -------
    trisplit.studies.fit.FitResult
    """
    from trisplit.studies.fit import run_fit
    from trisplit.studies.fit_data import FitData, read_data

    if not isinstance(data, FitData):
        data = read_data(data, compression)
    return run_fit(data, out, **options)
