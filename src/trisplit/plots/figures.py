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

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from trisplit.analysis import measures as analysis
from trisplit.engine.lattice import to_float, vertices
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
]

_RASTER_ABOVE = 5000  # polygons; beyond this an SVG embeds the collection as an image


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


def _figure(w: float, h: float):
    from matplotlib.figure import Figure

    return Figure(figsize=(w, h), layout="constrained")


def _log2_axis(ax, which: str = "x") -> None:
    getattr(ax, f"set_{which}scale")("log", base=2)


def _polys(ax, verts: np.ndarray, colors=None, values=None, cmap=None, norm=None,
           edge: str = "k", lw: float = 0.6):
    from matplotlib.collections import PolyCollection

    pc = PolyCollection(verts, closed=True, edgecolors=edge, linewidths=lw, cmap=cmap, norm=norm,
                        facecolors=colors if values is None else None)
    if values is not None:
        pc.set_array(values)
    if len(verts) > _RASTER_ABOVE:
        pc.set_rasterized(True)
    ax.add_collection(pc)
    ax.set_aspect("equal")
    lo, hi = verts.reshape(-1, 2).min(axis=0), verts.reshape(-1, 2).max(axis=0)
    pad = 0.01 * float((hi - lo).max())
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    return pc


def _initial_verts(nx: int, ny: int, pattern: str, boundary: str, d0: float) -> np.ndarray:
    from trisplit.engine.specimen import Specimen

    sp = Specimen(nx, ny, pattern, boundary)
    rx, ry, dirs = sp.roots()
    return to_float(vertices(rx, ry, dirs, np.zeros(rx.size, dtype=np.int64), sp.S), sp.S, d0)


def figure1(nx: int = 5, ny: int = 5, pattern: str = "alike", boundary: str = "walls",
            d0: float = 0.5):
    """Fig. 1: the initial array of ``2 nx ny`` right-isosceles triangles.

    Examples
    --------
    >>> fig = figure1()
    >>> len(fig.axes), len(fig.axes[0].collections[0].get_paths())
    (1, 50)
    """
    verts = _initial_verts(nx, ny, pattern, boundary, d0)
    fig = _figure(4.2, 4.2 * ny / nx + 0.4)
    ax = fig.add_subplot()
    _polys(ax, verts, colors="#e8d9b5", lw=1.0)
    ax.set_title(f"Fig. 1: initial array of {len(verts)} identical\n"
                 f"right-angled isosceles triangles (d0 = {d0:g} mm)", fontsize=9)
    return fig


def _curve_label(ax, x, y, text, color) -> None:
    ax.annotate(text, (x, y), xytext=(3, 0), textcoords="offset points", fontsize=7,
                color=color, va="center", fontweight="bold")


def panels(snapshots: list[SnapshotCounts], series: dict[str, np.ndarray], d0: float = 0.5,
           title: str = ""):
    """The six panels (a)-(f) of Figs. 5 and 6 (module docstring).

    Parameters
    ----------
    snapshots : snapshots in stress order
    series : per-increment ``sigma``, ``voids_ratio``, ``uniformity``
    d0 : initial grain size in mm (sets the size axis)
    title : figure title, e.g. ``"m = 5, a = 5"``

    Examples
    --------
    >>> snaps = [SnapshotCounts("A", 0.6, np.array([40, 20, 2])),
    ...          SnapshotCounts("B", 0.9, np.array([30, 30, 20, 10]))]
    >>> s = {"sigma": np.array([0.6, 0.9]), "voids_ratio": np.array([0.7, 0.69]),
    ...      "uniformity": np.array([1.2, 1.5])}
    >>> fig = panels(snaps, s)
    >>> len(fig.axes), len(fig.axes[0].lines)
    (6, 2)
    """
    from matplotlib import colormaps

    fig = _figure(10.5, 11.0)
    axs = fig.subplots(3, 2)
    ax_a, ax_b, ax_c, ax_d, ax_e, ax_f = axs.ravel()
    cmap = colormaps["viridis"]
    n = max(len(snapshots), 1)
    size_label = "particle size d (mm)"
    for i, sn in enumerate(snapshots):
        color = cmap(0.9 * i / max(n - 1, 1))
        counts = np.asarray(sn.counts)
        present = np.flatnonzero(counts)
        if present.size == 0:
            continue
        finest = int(present[-1])
        d = analysis.sizes(finest + 1, d0)
        pct = analysis.percent_larger(counts)[: finest + 1]
        nlarger = analysis.number_larger(counts)[: finest + 1]
        finer = analysis.percent_finer_by_mass(counts)[: finest + 1]
        lab = f"{sn.label}: σ/σ0 = {sn.sigma:.3g}"
        kw = dict(color=color, marker=".", ms=4, lw=1.2)
        ax_a.plot(d, pct, label=lab, **kw)
        j = int(np.argmin(np.abs(pct - 50.0)))
        _curve_label(ax_a, d[j], pct[j], sn.label, color)
        pos = nlarger > 0
        ax_b.plot(d[pos], pct[pos], **kw)
        _curve_label(ax_b, d[-1], pct[-1], sn.label, color)
        ax_c.plot(d[pos], nlarger[pos], **kw)
        _curve_label(ax_c, d[-1], nlarger[-1], sn.label, color)
        # the grading joins 0 one level below the finest grain (analysis docstring)
        dd = analysis.sizes(finest + 2, d0)
        ax_d.plot(dd, np.append(finer, 0.0), **kw)
        j = int(np.argmin(np.abs(np.append(finer, 0.0) - 50.0)))
        _curve_label(ax_d, dd[j], np.append(finer, 0.0)[j], sn.label, color)
    if snapshots:
        fit = analysis.fractal_dimension(snapshots[-1].counts)
        if np.isfinite(fit.D):
            k = np.arange(0, np.flatnonzero(snapshots[-1].counts)[-1] + 1)
            d = analysis.sizes(k.size, d0)
            ax_c.plot(d, fit.A * (d / d0) ** -fit.D, "k--", lw=0.9,
                      label=f"eq. (25) fit to {snapshots[-1].label}, levels "
                            f"{fit.levels[0]}-{fit.levels[1]}: D = {fit.D:.3f}, A = {fit.A:.1f}")
            ax_c.legend(fontsize=7, loc="upper left")
    for ax in (ax_a, ax_b, ax_c, ax_d):
        _log2_axis(ax, "x")
        ax.set_xlabel(size_label + ", log2 scale")
    _log2_axis(ax_b, "y")
    _log2_axis(ax_c, "y")
    ax_a.set_ylabel("% by number larger than d")
    ax_b.set_ylabel("% by number larger than d, log2 scale")
    ax_c.set_ylabel("N(L > d), number of grains, log2 scale")
    ax_d.set_ylabel("% finer than d by mass (plan area)")
    ax_d.legend(*ax_a.get_legend_handles_labels(), fontsize=7, loc="upper left")
    sig = np.asarray(series["sigma"])
    for ax, key, ylabel in ((ax_e, "voids_ratio", "voids ratio e"),
                            (ax_f, "uniformity", "uniformity coefficient U = d60/d10")):
        y = np.asarray(series[key])
        ax.plot(sig, y, color="k", lw=1.2)
        for i, sn in enumerate(snapshots):
            j = int(np.argmin(np.abs(sig - sn.sigma))) if sig.size else None
            if j is not None:
                color = cmap(0.9 * i / max(n - 1, 1))
                ax.plot(sig[j], y[j], "o", color=color, ms=4)
                _curve_label(ax, sig[j], y[j], sn.label, color)
        _log2_axis(ax, "x")
        ax.set_xlabel("normalised stress σ/σ0, log2 scale")
        ax.set_ylabel(ylabel)
    for ax, letter in zip(axs.ravel(), "abcdef"):
        ax.set_title(f"({letter})", loc="left", fontsize=10)
        ax.grid(True, which="major", lw=0.3, alpha=0.5)
    if title:
        fig.suptitle(title)
    return fig


def fractured_array(verts: np.ndarray, levels: np.ndarray, d0: float = 0.5, title: str = ""):
    """Fig. 7: the fractured array, one :class:`PolyCollection` coloured by log2 size.

    Parameters
    ----------
    verts : (n, 3, 2) float vertices in mm
    levels : (n,) grain levels; size ``d = d0 2**(-k/2)``

    Examples
    --------
    >>> v = _initial_verts(2, 1, "alike", "walls", 0.5)
    >>> fig = fractured_array(v, np.array([0, 0, 1, 2]))
    >>> len(fig.axes)  # the array and its colour bar
    2
    """
    from matplotlib import colormaps
    from matplotlib.colors import Normalize

    levels = np.asarray(levels)
    logd = np.log2(d0) - 0.5 * levels.astype(float)
    fig = _figure(7.0, 6.2)
    ax = fig.add_subplot()
    lw = 0.6 if len(verts) < 500 else max(0.05, 0.6 * (500 / len(verts)) ** 0.5)
    norm = Normalize(vmin=float(logd.min()), vmax=float(logd.max()) if logd.max() > logd.min()
                     else float(logd.min()) + 1)
    pc = _polys(ax, verts, values=logd, cmap=colormaps["viridis_r"], norm=norm, lw=lw)
    cb = fig.colorbar(pc, ax=ax, shrink=0.85)
    cb.set_label("grain size log2 d (d in mm)")
    ax.set_title(title or f"fractured array, {len(verts)} grains", fontsize=9)
    return fig


def dimension_against_a(a, mean, sd, paper=((5.0, 1.36), (4.0, 1.45)), watershed: float = 2.0,
                        m: float = 5.0):
    """D against the coordination exponent ``a`` with seed error bars (section 5, eq. 49).

    Examples
    --------
    >>> fig = dimension_against_a([2, 5], [2.2, 1.34], [0.07, 0.03])
    >>> len(fig.axes[0].containers)  # the error-bar container
    1
    """
    fig = _figure(5.5, 4.0)
    ax = fig.add_subplot()
    ax.errorbar(a, mean, yerr=sd, fmt="o-", color="k", capsize=3,
                label="trisplit, mean +- sd over seeds")
    if paper:
        ax.plot(*zip(*paper), "rs", label="paper (Figs. 5, 6)")
    ax.axvline(watershed, color="grey", ls="--", lw=0.8, label=f"eq. (49): a = {watershed:g}")
    ax.axhline(2.0, color="grey", ls=":", lw=0.8, label="D = 2 (2D limit, eq. 29)")
    ax.set_xlabel("coordination exponent a")
    ax.set_ylabel("fractal dimension D")
    ax.legend(fontsize=7)
    ax.set_title(f"D against a (m = {m:g})", fontsize=9)
    return fig


def compression_lines(curves: dict[str, tuple[np.ndarray, np.ndarray]], title: str = ""):
    """e against log2 stress for several cases (eq. 45 linearity), one line each.

    ``curves`` maps a legend label to ``(sigma, e)``.

    Examples
    --------
    >>> s = np.geomspace(0.5, 4, 20)
    >>> fig = compression_lines({"x": (s, 0.7 - 0.05 * np.log(s)), "y": (s, 0.7 - 0.1 * np.log(s))})
    >>> len(fig.axes[0].get_lines())
    2
    """
    from matplotlib import colormaps

    fig = _figure(5.8, 4.4)
    ax = fig.add_subplot()
    cmap = colormaps["tab10"]
    for i, (label, (sig, e)) in enumerate(curves.items()):
        ax.plot(sig, e, color=cmap(i % 10), lw=1.3, label=label)
    _log2_axis(ax, "x")
    ax.set_xlabel("normalised stress σ/σ0, log2 scale")
    ax.set_ylabel("voids ratio e")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(fontsize=7)
    if title:
        ax.set_title(title, fontsize=9)
    return fig


def save(fig, stem: str | Path, formats: tuple[str, ...] = ("png", "svg"), dpi: int = 150) -> list[Path]:
    """Write ``fig`` as ``stem.<fmt>`` for each format; return the paths.

    SVG files carry no creation date, so the same figure gives the same bytes.
    """
    import matplotlib

    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    out = []
    with matplotlib.rc_context({"svg.hashsalt": "trisplit"}):  # stable SVG ids
        for fmt in formats:
            path = stem.with_suffix(f".{fmt}")
            meta = {"Date": None} if fmt == "svg" else {"Software": None}
            fig.savefig(path, format=fmt, dpi=dpi, metadata=meta)
            out.append(path)
    return out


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
