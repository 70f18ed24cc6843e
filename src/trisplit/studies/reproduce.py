"""Reproduce the paper: every case over several seeds, figures and a report.

:func:`reproduce` runs the cases below (each over ``seeds`` seeds, in
memory), writes the paper's figures into ``<out>/figures/`` and a Markdown
report ``<out>/reproduction.md`` (plus the raw numbers in
``reproduction.json``) with one row per claim: what the paper says, what
trisplit measures (mean +- sd over n seeds) and whether they agree.

The agreement rule is stated once and used everywhere: the paper reports
one run per case, so a number agrees when the paper's value lies within
**two seed standard deviations** of trisplit's mean (the spread of single
runs); a theory prediction agrees when it lies within two sd of the
measurement. Nothing is fitted to the paper's numbers.

The cases and the per-run numbers are in :mod:`trisplit.studies.cases`, the
claims table and its Markdown in :mod:`trisplit.studies.report`.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from trisplit.analysis import measures as analysis
from trisplit.analysis import theory
from trisplit.io.files import atomic_write
from trisplit.model.run import simulate
from trisplit.model.scene import Scene, load_scene
from trisplit.studies.cases import A_VALUES, CASES, EQUAL_DEPTH, QUICK, Case, measure, run_case
from trisplit.studies.report import claims, disagreements, markdown

__all__ = ["Case", "CASES", "measure", "run_case", "reproduce", "EQUAL_DEPTH"]


def _stats(runs: list[dict], key: str) -> analysis.SeedStats:
    return analysis.seed_stats([r[key] for r in runs])


def _figures(out: Path, base: Scene, results: dict, formats=("png",)) -> list[str]:
    from trisplit.plots import paper
    from trisplit.plots.common import save
    from trisplit.plots.figures import SnapshotCounts

    written = []
    fd = out / "figures"
    mat = base.material
    save(paper.figure1(base.specimen.nx, base.specimen.ny, base.specimen.pattern,
                       base.specimen.boundary, mat.d0), fd / "fig1", formats)
    written.append("fig1.png")
    for fig_no, a in ((5, 5.0), (6, 4.0)):
        sc = base.replace(seed=1, material={"m": 5.0, "a": a},
                          output={"geometry": False, "state": False, "figures": False})
        r = simulate(sc)
        snaps = [SnapshotCounts(sn.label, sn.sigma, sn.level_counts) for sn in r.recorder.snapshots]
        f = paper.panels(snaps, r.series, mat.d0,
                      f"Fig. {fig_no}: particle size distributions and compression data, "
                      f"m = 5, a = {a:g} (seed 1)")
        save(f, fd / f"fig{fig_no}", formats, dpi=100)
        written.append(f"fig{fig_no}.png")
        if a == 4.0:
            f = paper.fractured_array(r.state.vertices_float(mat.d0), r.state.levels(), mat.d0,
                                   f"Fig. 7: fractured array, m = 5, a = 4, σ/σ0 = "
                                   f"{r.series['sigma'][-1]:.3g}, {r.state.n_leaves} grains")
            save(f, fd / "fig7", formats, dpi=110)
            written.append("fig7.png")
    a_names = [(a, f"m5_a{a:g}") for a in A_VALUES if f"m5_a{a:g}" in results]
    if a_names:
        st = [_stats(results[n], "D") for _, n in a_names]
        f = paper.dimension_against_a([a for a, _ in a_names], [s.mean for s in st],
                                   [s.sd for s in st], watershed=theory.watershed_a())
        save(f, fd / "d_vs_a", formats, dpi=110)
        written.append("d_vs_a.png")
    lin = [n for n in ("m5_a3", "m5_a4.5", "m5_a8", "m10_a5") if n in results]
    if lin:
        curves = {}
        for n in lin:
            c = CASES[n]
            k = min(len(r["e_curve"]) for r in results[n])
            arr = np.array([r["e_curve"][:k] for r in results[n]])  # (seeds, k, 2)
            D = _stats(results[n], "D").mean
            curves[f"m = {c.m:g}, a = {c.a:g}: D = {D:.2f}, 2/m+1 = {theory.linear_D_2d(c.m):.2f}, "
                   f"eq. 43 q = {theory.compression_exponent(D, c.m):+.2f}"] = (arr[0, :, 0],
                                                                         arr[:, :, 1].mean(axis=0))
        f = paper.compression_lines(curves, "e-log σ, mean over seeds (eq. 43: slope ~ σ^q, "
                                 "straight when D = 2/m + 1)")
        save(f, fd / "compression", formats, dpi=110)
        written.append("compression.png")
    return written


def reproduce(out: str | Path = "trisplit-reproduction", seeds: int = 10, quick: bool = False,
              progress=None, figures: bool = True) -> dict:
    """Run every case, write ``reproduction.md``, ``reproduction.json`` and the figures.

    Parameters
    ----------
    out : directory to write into
    seeds : seeds per case (``1 .. seeds``)
    quick : small stresses and a subset of cases (for tests and smoke runs)
    progress : optional callable ``progress(case_name, seed)`` after each run
    figures : also draw Figs. 1, 5, 6, 7 and D(a)

    Returns
    -------
    dict
        ``rows``, ``notes``, ``results`` (per case, per seed) and ``wall_time_s``.
    """
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    base = load_scene()
    cases = dict(CASES)
    if quick:
        cases = {n: Case(c.name, c.m, c.a, QUICK[n], min(c.max_grains or 50_000, 50_000),
                         c.material) for n, c in CASES.items() if n in QUICK}
    results, times = {}, {}
    for name, case in cases.items():
        cb = (lambda c, s, r: progress(c.name, s)) if progress else None
        t = time.perf_counter()
        results[name] = run_case(case, range(1, seeds + 1), base, cb)
        times[name] = time.perf_counter() - t
    rows, notes = claims(results, quick)
    notes += disagreements(rows)
    notes.append("Wall time per case (all seeds): " + ", ".join(
        f"{n} {t:.0f} s" for n, t in times.items()) + ".")
    figs = _figures(out, base, results) if figures else []
    wall = time.perf_counter() - t0
    atomic_write(out / "reproduction.md", markdown(rows, notes, seeds, wall, figs).encode())
    report = {"rows": rows, "notes": notes, "results": results, "wall_time_s": round(wall, 1),
              "case_time_s": {n: round(t, 1) for n, t in times.items()}, "seeds": seeds,
              "quick": quick}
    atomic_write(out / "reproduction.json",
                 (json.dumps(report, indent=1, default=_json_default) + "\n").encode())
    return report


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(type(x).__name__)
