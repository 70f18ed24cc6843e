"""The few functions a user of the Python API needs, over a run or a path.

:func:`export` and :func:`validate` take what :func:`trisplit.simulate`,
:func:`trisplit.open_run` or ``trisplit run`` give: a :class:`~trisplit.model.run.Run`
that has a directory (read with ``open_run``, or written with
``run.write(path)``), or the path of a run directory.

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

from trisplit.errors import RunDirError
from trisplit.model.run import Run

__all__ = ["export", "validate"]


def _directory(run: Run | str | Path, what: str) -> Path:
    if isinstance(run, Run):
        if run.path is None:
            raise RunDirError(f"{what}: expected a run with a directory, got one in memory only; "
                              f"write it first (run.write(path)) or open one (open_run(path))")
        return Path(run.path)
    return Path(run)


def export(run: Run | str | Path, out: str | Path | None = None, format: str | None = None, *,
           at: str | None = None, roi=None, color: str = "size", flat: bool = False,
           width: int = 1600, conforming: bool = False) -> list[Path]:
    """Write a run's grains as VTU/PVD, GLB, PLY, STL, SVG, DXF or PNG; return the files.

    Parameters
    ----------
    run : trisplit.model.run.Run or path
        A run with a directory, or a run directory.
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

    return _export(_directory(run, "export"), format, at, roi, color, out, flat=flat, width=width,
                   conforming=conforming)


def validate(run: Run | str | Path, at: str = "all") -> dict:
    """Independent geometry checks of a run (or a ``.vtu``/``.pvd``); one report per frame.

    Each :class:`~trisplit.io.validate.geometry.Report` has ``ok`` and ``lines()``.
    """
    from trisplit.io.validate.files import validate_path

    return validate_path(_directory(run, "validate"), at)
