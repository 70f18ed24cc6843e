"""The paper's figures from a run: Fig. 1, the six panels of Figs. 5/6, Fig. 7.

Every function builds a :class:`matplotlib.figure.Figure` directly (no
``pyplot`` state, so it works headless and in threads) and returns it;
:func:`save` writes PNG and SVG. Logarithmic axes are base 2 as in the
paper (section 4: "to match the concepts of binary splitting"). Sizes are
in mm (``d0`` of the scene), stresses normalised by ``sigma0``. Snapshot
curves are labelled ``A, B, C, ...`` in stress order.

Panels of Figs. 5 and 6:

(a) % by number larger than ``d`` against ``d``;
(b) the same on a log2 % axis;
(c) ``N(L > d)`` (absolute) with the eq. (25) envelope fitted to the last snapshot;
(d) % finer by mass (plan area);
(e) voids ratio ``e`` against stress (eqs. 20, 24);
(f) uniformity coefficient ``U = d60/d10`` against stress.

:func:`write_run_figures` reads a run directory (``scene.toml``,
``series.csv``, ``levels.csv`` and ``grains.npz`` or the last snapshot)
and writes ``fig1``, ``panels`` and ``array`` into ``<run>/figures/``.
"""

from __future__ import annotations

import csv
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from trisplit.engine.lattice import scale_exponent, to_float, vertices
from trisplit.errors import RunDirError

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
]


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


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise RunDirError(f"{path}: expected a CSV with a header, got an empty file")
    return rows[0], rows[1:]


def read_run(run_dir: str | Path, geometry: bool = True) -> RunRecords:
    """Read what the figures need from a run directory.

    Raises
    ------
    RunDirError
        If the directory or one of ``scene.toml``, ``series.csv``, ``levels.csv`` is missing.
    """
    run = Path(run_dir)
    if not run.is_dir():
        raise RunDirError(f"run directory {str(run)!r}: expected a directory written by "
                          f"'trisplit run', got {'a file' if run.exists() else 'nothing'}")
    for name in ("scene.toml", "series.csv", "levels.csv"):
        if not (run / name).is_file():
            raise RunDirError(f"run directory {str(run)!r}: expected {name}, got no such file")
    try:
        scene = tomllib.loads((run / "scene.toml").read_text())
        head, rows = _read_csv(run / "series.csv")
        series = {h: np.array([float(r[i]) for r in rows]) for i, h in enumerate(head)}
        head, rows = _read_csv(run / "levels.csv")
        lev = [i for i, h in enumerate(head) if h.startswith("level_")]
        snaps = [SnapshotCounts(r[0], float(r[2]), np.array([int(r[i]) for i in lev]))
                 for r in rows]
    except (ValueError, IndexError, tomllib.TOMLDecodeError) as exc:
        raise RunDirError(f"run directory {str(run)!r}: unreadable records ({exc})") from None
    rec = RunRecords(scene, series, snaps)
    if geometry:
        rec.verts, rec.levels = _read_geometry(run, scene)
    return rec


def _read_geometry(run: Path, scene: dict):
    d0 = float(scene.get("material", {}).get("d0", 0.5))
    sp = scene.get("specimen", {})
    if (run / "grains.npz").is_file():
        with np.load(run / "grains.npz") as z:
            ids = z["leaves"]
            S = int(z["specimen"][2])
            cols = [z[k][ids] for k in ("rx", "ry", "dirs", "level")]
    else:
        snaps = sorted((run / "snapshots").glob("*.npz"), key=lambda p: (len(p.stem), p.stem))
        if not snaps:
            return None, None
        with np.load(snaps[-1]) as z:
            cols = [z[k] for k in ("rx", "ry", "dirs", "level")]
        S = scale_exponent(int(sp.get("nx", 5)), int(sp.get("ny", 5)))
    rx, ry, dirs, level = cols
    return to_float(vertices(rx, ry, dirs, level, S), S, d0), level


def _case_title(scene: dict) -> str:
    mat = scene.get("material", {})
    return f"m = {mat.get('m', 5):g}, a = {mat.get('a', 5):g}"


def write_run_figures(run_dir: str | Path, out: str | Path | None = None,
                      formats: tuple[str, ...] = ("png", "svg")) -> list[Path]:
    """Write ``fig1``, ``panels`` (Fig. 5/6 style) and ``array`` (Fig. 7 style) for a run.

    ``out`` defaults to ``<run_dir>/figures``. ``array`` is skipped when the
    run kept no geometry. Returns the files written.
    """
    rec = read_run(run_dir)
    out = Path(out) if out is not None else Path(run_dir) / "figures"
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
