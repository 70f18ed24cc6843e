"""The paper's figures from a run: Fig. 1, the six panels of Figs. 5/6, Fig. 7.

Every function builds a :class:`matplotlib.figure.Figure` directly (no
``pyplot`` state, so it works headless and in threads) and returns it;
:func:`save` writes PNG and SVG. Logarithmic axes are base 2 as in the
paper (section 4: "to match the concepts of binary splitting"), but for
the percent axis of panel (b), base 10 and read in percent. Sizes are
in mm (``d0`` of the scene), stresses normalised by ``sigma0``. Snapshot
curves are labelled ``A, B, C, ...`` in stress order.

Panels of Figs. 5 and 6:

(a) % by number larger than ``d`` against ``d``;
(b) the same on a logarithmic percent axis (ticks 0.01 %, 0.1 %, 1 %, 10 %, 100 %);
(c) ``N(L > d)`` (absolute) with the eq. (25) envelope fitted to the last snapshot;
(d) % finer by mass (plan area);
(e) voids ratio ``e`` against stress (eqs. 20, 24);
(f) uniformity coefficient ``U = d60/d10`` against stress.

:func:`write_run_figures` reads a run directory (``scene.toml``,
``series.csv``, ``levels.csv`` and ``grains.npz`` or the last snapshot)
and writes ``fig1``, ``panels`` and ``array`` into ``<run>/figures/``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from trisplit.engine.lattice import to_float
from trisplit.io.rundir import RunDir

__all__ = [
    "SnapshotCounts",
    "RunRecords",
    "figure1",
    "panels",
    "fractured_array",
    "dimension_against_a",
    "compression_lines",
    "save",
    "read_run",
    "write_run_figures",
    "skipped_figures",
    "FIGURES",
]

# the figures of a run, by file stem, and what each shows
FIGURES = {"fig1": "Fig. 1, the initial array", "panels": "Figs. 5/6 (a)-(f)",
           "array": "Fig. 7, the fractured array"}


@dataclass(frozen=True)
class SnapshotCounts:
    """One size-distribution snapshot: label, stress, grains per level."""

    label: str
    sigma: float
    counts: np.ndarray


@dataclass
class RunRecords:
    """What the figures need from a run (in memory or read from a run directory)."""

    scene: dict
    series: dict[str, np.ndarray]
    snapshots: list[SnapshotCounts]
    verts: np.ndarray | None = None   # (n, 3, 2) float, mm
    levels: np.ndarray | None = None  # (n,)


# The drawing functions live in trisplit.plots.paper (the figures) and
# trisplit.plots.common (axes helpers, the atomic save); re-exported here so
# that ``figures.panels(...)`` and ``figures.save(...)`` keep working.
from trisplit.plots.common import save  # noqa: E402
from trisplit.plots.paper import (  # noqa: E402
    compression_lines,
    dimension_against_a,
    figure1,
    fractured_array,
    panels,
)


def read_run(run_dir: str | Path, geometry: bool = True) -> RunRecords:
    """Read what the figures need from a run directory (:class:`~trisplit.io.rundir.RunDir`).

    Raises
    ------
    RunDirError
        If the directory or one of ``scene.toml``, ``series.csv``, ``levels.csv`` is missing.
    """
    d = RunDir(run_dir)
    what = "a run directory (written by trisplit run)"
    for name in (d.SCENE, d.SERIES, d.LEVELS):
        d.require(name, what)
    scene = d.read_scene_dict()
    series = {k: v.astype(np.float64) for k, v in d.read_series().items()}
    snaps = [SnapshotCounts(sn.label, sn.sigma, sn.level_counts) for sn in d.read_levels()]
    rec = RunRecords(scene, series, snaps)
    if geometry:
        rec.verts, rec.levels = _read_geometry(d, scene)
    return rec


def _read_geometry(d: RunDir, scene: dict):
    """Vertices (mm) and levels of the final grains: ``grains.npz``, else the last snapshot."""
    d0 = float(scene.get("material", {}).get("d0", 0.5))
    if d.grains.is_file():
        cols = d.final_grains()
    else:
        labels = d.snapshot_labels()
        if not labels:
            return None, None
        cols = d.read_snapshot(labels[-1])[2]
    S = d.specimen(scene)[2]
    return to_float(d.lattice(cols, S), S, d0), cols["level"]


def _case_title(scene: dict) -> str:
    mat = scene.get("material", {})
    return f"m = {mat.get('m', 5):g}, a = {mat.get('a', 5):g}"


def skipped_figures(run_dir: str | Path) -> dict[str, str]:
    """The figures :func:`write_run_figures` leaves out for a run, with the reason.

    Only ``array`` can be left out: it needs the grains' geometry, kept in
    ``grains.npz`` (``[output] state``) or in snapshots (``[output] geometry``).

    Examples
    --------
    >>> skipped_figures("trisplit-out")  # doctest: +SKIP
    {'array': 'the run kept no grain geometry (output.geometry = false and ...'}
    """
    d = RunDir(run_dir)
    if d.grains.is_file() or d.snapshot_labels():
        return {}
    return {"array": "the run kept no grain geometry (output.geometry = false and "
                     "output.state = false); run again with --set output.geometry=true"}


def write_run_figures(run_dir: str | Path, out: str | Path | None = None,
                      formats: tuple[str, ...] = ("png", "svg")) -> list[Path]:
    """Write ``fig1``, ``panels`` (Fig. 5/6 style) and ``array`` (Fig. 7 style) for a run.

    ``out`` defaults to ``<run_dir>/figures``. ``array`` is skipped when the
    run kept no geometry (:func:`skipped_figures` says so). Returns the files
    written.
    """
    out = Path(out) if out is not None else Path(run_dir) / "figures"
    from trisplit.io.rundir import RunDir

    if RunDir(run_dir).geometry.dim == 3:  # tetrahedra: outside view and plane cuts
        from trisplit.io.export._load import load_frames
        from trisplit.plots.sections import write_section_figures

        return write_section_figures(load_frames(run_dir, "all"), out / "sections", formats)
    rec = read_run(run_dir)
    sp, mat = rec.scene.get("specimen", {}), rec.scene.get("material", {})
    d0 = float(mat.get("d0", 0.5))
    written = []
    fig = figure1(int(sp.get("nx", 5)), int(sp.get("ny", 5)), sp.get("pattern", "alike"),
                  sp.get("boundary", "walls"), d0)
    written += save(fig, out / "fig1", formats)
    fig = panels(rec.snapshots, rec.series, d0, f"Particle size distributions and compression "
                 f"data, {_case_title(rec.scene)}")
    written += save(fig, out / "panels", formats)
    if rec.verts is not None:
        fig = fractured_array(rec.verts, rec.levels, d0,
                              f"Fractured array, {_case_title(rec.scene)}, "
                              f"σ/σ0 = {rec.series['sigma'][-1]:.3g}, {len(rec.verts)} grains")
        written += save(fig, out / "array", formats)
    return written
