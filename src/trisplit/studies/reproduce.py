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

Cases (``m``, ``a``; stress to ``sigma_max = 4``; grain caps bound the
exploding ones, and the report says where a cap stopped a run):

1. Figs. 5 and 6: (5, 5) and (5, 4).
2. ``m`` at fixed ``a = 5``: ``m = 5, 8, 10``.
3. ``a`` from 2 to 8 at ``m = 5`` (section 5, eq. 49).
4. The quartz case of section 4: ``m = 8``, ``a = 8``, ``mu = 0.5``.
5. Uniformity: (5, 5) and (5, 4) continued to ``sigma_max = 8``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from trisplit.analysis import measures as analysis
from trisplit.analysis import theory
from trisplit.io.files import atomic_write
from trisplit.model.run import simulate
from trisplit.model.scene import Scene, load_scene

__all__ = ["Case", "CASES", "measure", "run_case", "reproduce", "EQUAL_DEPTH"]

#: Fixed fit levels 0..EQUAL_DEPTH for comparing D across m at equal depth.
EQUAL_DEPTH = 12
#: Stress from which the e-ln sigma line is fitted: curve C, sigma/sigma0 ~ 1.
LAMBDA_FROM = 1.0


@dataclass(frozen=True)
class Case:
    """One parameter set run over seeds."""

    name: str
    m: float
    a: float
    sigma_max: float = 4.0
    max_grains: int | None = None
    material: tuple = ()  # extra (key, value) material overrides

    def scene(self, base: Scene, seed: int) -> Scene:
        return base.replace(seed=seed, material={"m": self.m, "a": self.a, **dict(self.material)},
                            loading={"sigma_max": self.sigma_max, "max_grains": self.max_grains},
                            output={"geometry": False, "state": False, "figures": False})


A_VALUES = (2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 6.0, 7.0, 8.0)
CASES = {
    **{f"m5_a{a:g}": Case(f"m5_a{a:g}", 5.0, a, max_grains=400_000) for a in A_VALUES},
    "m8_a5": Case("m8_a5", 8.0, 5.0, max_grains=600_000),
    "m10_a5": Case("m10_a5", 10.0, 5.0, max_grains=600_000),
    # K0 = 0.625 makes mu = 2/9 (1 + 2 K0) = 0.5 exactly, the paper's quartz value
    "quartz": Case("quartz", 8.0, 8.0, max_grains=600_000, material=(("K0", 0.625),)),
    "m5_a5_long": Case("m5_a5_long", 5.0, 5.0, sigma_max=8.0, max_grains=1_500_000),
    "m5_a4_long": Case("m5_a4_long", 5.0, 4.0, sigma_max=8.0, max_grains=1_500_000),
}
QUICK = {"m5_a5": 1.6, "m5_a4": 1.6, "m5_a2": 1.6, "m5_a8": 1.6, "m8_a5": 1.3, "quartz": 1.3,
         "m5_a5_long": 2.0}


def _equal_depth_D(level_counts: np.ndarray, depth: int = EQUAL_DEPTH) -> float:
    """D over levels 0..depth at the first increment whose default fit range reaches ``depth``."""
    for row in level_counts:
        if int(np.argmax(row)) - 1 >= depth:
            return analysis.fractal_dimension(row, 0, depth, skip_empty=True).D
    return float("nan")


def _theory_slope(fit, mat, sig, vs) -> float:
    """Eq. (44) (``vs`` None) or eq. (41) with the true ``vs``, averaged like :func:`measure`'s fit."""
    if not (1.0 < fit.D < 2.0) or sig.size == 0 or sig[-1] <= LAMBDA_FROM:
        return float("nan")
    args = (mat.m, mat.gamma, mat.sigma0 * 1e6, mat.d0 * 1e-3, mat.mu)
    lam = (theory.lambda_normalised(fit.D, *args) if vs is None
           else theory.lambda_eq41(fit.A, fit.D, *args, vs))
    q = theory.compression_exponent(fit.D, mat.m)
    return lam * theory.mean_rate_factor(q, LAMBDA_FROM, float(sig[-1]))


def measure(result) -> dict:
    """The per-run numbers the report aggregates over seeds."""
    s = result.series
    sc = result.scene
    fit = analysis.fractal_dimension(result.state.level_counts, skip_empty=True)
    snaps = result.recorder.snapshots
    mat = sc.material
    sig, e, U = s["sigma"], s["voids_ratio"], s["uniformity"]
    every = sc.output.snapshot_every
    U_snap = [float(U[sn.increment - 1]) for sn in snaps]
    return {
        "seed": sc.seed, "grains": int(result.state.n_leaves), "sigma_end": float(sig[-1]),
        "stop": result.reason, "D": fit.D, "A": fit.A, "levels": list(fit.levels), "r2": fit.r2,
        "D_equal_depth": _equal_depth_D(s["level_counts"]),
        "spacing": analysis.spacing_slope(sig, s["level_counts"], LAMBDA_FROM),
        "Lambda": analysis.compression_index(sig, e, LAMBDA_FROM),
        "q": analysis.compression_exponent(sig, e, LAMBDA_FROM, every=every),
        "Lambda_eq44": _theory_slope(fit, mat, sig, None),
        "Lambda_eq41": _theory_slope(fit, mat, sig, sc.specimen.nx * sc.specimen.ny),
        "e_end": float(e[-1]), "U_end": float(U[-1]),
        "e_curve": [[float(x), float(y)] for x, y in zip(sig[::every // 7 or 1], e[::every // 7 or 1])],
        "snapshots": [{"label": sn.label, "sigma": sn.sigma, "A": f.A, "D": f.D, "U": u,
                       "levels": list(f.levels)}
                      for sn, f, u in zip(snaps, analysis.fractal_fits([x.level_counts for x in snaps], True),
                                          U_snap)],
    }


def run_case(case: Case, seeds, base: Scene | None = None, on_run=None) -> list[dict]:
    """Run ``case`` for each seed and :func:`measure` it."""
    base = base or load_scene()
    out = []
    for seed in seeds:
        r = simulate(case.scene(base, seed))
        out.append(measure(r))
        if on_run is not None:
            on_run(case, seed, r)
    return out


def _stats(runs: list[dict], key: str) -> analysis.SeedStats:
    return analysis.seed_stats([r[key] for r in runs])


def _agree(paper: float, st: analysis.SeedStats) -> str:
    if not np.isfinite(st.mean) or not np.isfinite(st.sd):
        return "n/a"
    off = st.mean - paper
    return "yes" if abs(off) <= 2 * st.sd else f"no ({off:+.3g}, {abs(off) / st.sd:.1f} sd)"


def _fmt(st: analysis.SeedStats, nd: int = 3) -> str:
    if st.n == 0:
        return "n/a"
    return f"{st.mean:.{nd}f} +- {st.sd:.{nd}f} (n={st.n})"


def _snapshot_stat(runs: list[dict], label: str, key: str) -> analysis.SeedStats:
    vals = [s[key] for r in runs for s in r["snapshots"] if s["label"] == label]
    return analysis.seed_stats(vals)


def _table(results: dict[str, list[dict]], quick: bool) -> tuple[list[list[str]], list[str]]:
    """Rows ``[claim, paper says, trisplit measures, agrees?]`` and notes."""
    rows, notes = [], []
    R = results
    # 1. D for Figs. 5 and 6
    for name, paper, fig in (("m5_a5", 1.36, "Fig. 5"), ("m5_a4", 1.45, "Fig. 6")):
        if name in R:
            st = _stats(R[name], "D")
            lv = R[name][0]["levels"]
            rows.append([f"1. D, m = 5, a = {CASES[name].a:g} ({fig})", f"{paper}",
                         f"{_fmt(st)}; levels {lv[0]}-{lv[1]}, 95 % CI +-{st.ci95:.3f}",
                         _agree(paper, st)])
    # A against loading
    for name in ("m5_a5", "m5_a4"):
        if name in R:
            labels = [s["label"] for s in R[name][0]["snapshots"] if np.isfinite(s["A"])]
            sts = [_snapshot_stat(R[name], lab, "A") for lab in labels]
            if len(sts) >= 2:
                means = [s.mean for s in sts]
                sd = max(s.sd for s in sts)
                txt = ", ".join(f"{lab} {s.mean:.1f}" for lab, s in zip(labels, sts))
                spread = max(means) - min(means)
                rows.append([f"1b. A of eq. (25) against loading, {name.replace('_', ', ')}",
                             "one A for every stress (Fig. 5(c) envelope)",
                             f"{txt} (sd per snapshot <= {sd:.1f}); spread {spread:.1f} = "
                             f"{100 * spread / np.mean(means):.0f} %",
                             "yes" if spread <= 2 * sd else f"no (spread {spread / sd:.1f} sd)"])
    # 2. D independent of m
    ms = [n for n in ("m5_a5", "m8_a5", "m10_a5") if n in R]
    if len(ms) >= 2:
        for key, what in (("D", "final state, default rule"),
                          ("D_equal_depth", f"levels 0-{EQUAL_DEPTH} at equal depth")):
            sts = [_stats(R[n], key) for n in ms]
            means = np.array([s.mean for s in sts])
            sd = max(s.sd for s in sts)
            txt = "; ".join(f"m = {CASES[n].m:g}: {s.mean:.3f} +- {s.sd:.3f}"
                            for n, s in zip(ms, sts))
            spread = float(np.max(means) - np.min(means)) if np.all(np.isfinite(means)) \
                else float("nan")
            rows.append([f"2. D independent of m at a = 5 ({what})", "m has no effect on D",
                         f"{txt} (n={sts[0].n}); spread {spread:.3f}",
                         "yes" if spread <= 2 * sd else f"no (spread {spread / sd:.1f} sd)"])
    # 3. curve spacing, eq. (33)
    for n in ms:
        m = CASES[n].m
        st = _stats(R[n], "spacing")
        rows.append([f"3. curve spacing d ln d50 / d ln sigma, m = {m:g}",
                     f"eq. (33): -m/2 = {-m / 2:g}", _fmt(st), _agree(-m / 2, st)])
    # 4. D against a
    a_names = [f"m5_a{a:g}" for a in A_VALUES if f"m5_a{a:g}" in R]
    if a_names:
        Ds = [_stats(R[n], "D") for n in a_names]
        r2 = [_stats(R[n], "r2") for n in a_names]
        txt = "; ".join(f"a = {n.split('_a')[1]}: {d.mean:.3f} +- {d.sd:.3f} (r2 {q.mean:.4f})"
                        for n, d, q in zip(a_names, Ds, r2))
        means = [d.mean for d in Ds]
        mono = all(x >= y for x, y in zip(means, means[1:]))
        rows.append(["4a. D rises as a falls (section 5)", "D increases as a decreases",
                     txt, "yes" if mono else "no (not monotonic)"])
        if "m5_a2" in R:
            st = _stats(R["m5_a2"], "D")
            rows.append(["4b. D at the watershed a = 2 (eq. 49)", "D close to 2.0; no unique D "
                         "below a ~ 2", f"{_fmt(st)}; r2 {r2[0].mean:.4f} against "
                         f"{r2[a_names.index('m5_a5')].mean:.4f} at a = 5" if "m5_a5" in a_names
                         else _fmt(st), _agree(2.0, st)])
    # 5. e-log sigma linearity, eq. (45)
    lin_cases = [n for n in ("m5_a4.5", "m5_a4", "m5_a5", "m5_a8", "m5_a3", "m10_a5", "quartz")
                 if n in R]
    if lin_cases:
        # the case whose measured D is nearest the linear line D = 2/m + 1 (eq. 45)
        gap = {n: abs(_stats(R[n], "D").mean - theory.linear_D_2d(CASES[n].m)) for n in lin_cases}
        n = min(gap, key=gap.get)
        st = _stats(R[n], "q")
        rows.append([f"5a. straight e-ln sigma line when D = 2/m + 1 (eq. 45): the case with D "
                     f"nearest 2/m + 1 is {n.replace('_', ', ')} (|D - 2/m - 1| = {gap[n]:.3f})",
                     "q = 0 (linear)", _fmt(st), _agree(0.0, st)])
    for n in lin_cases:
        D = _stats(R[n], "D")
        m = CASES[n].m
        qth = theory.compression_exponent(D.mean, m)
        st = _stats(R[n], "q")
        rows.append([f"5b. e-ln sigma curvature q (eq. 43), {n.replace('_', ', ')}: "
                     f"D = {D.mean:.3f}, 2/m + 1 = {2 / m + 1:.3f}",
                     f"q = m(D-1)/2 - 1 = {qth:+.3f} (0 = straight)",
                     _fmt(st), _agree(qth, st)])
    # 6. U tends to a constant
    for n in ("m5_a5_long", "m5_a4_long"):
        if n in R:
            labels = [s["label"] for s in R[n][0]["snapshots"]]
            us = [_snapshot_stat(R[n], lab, "U").mean for lab in labels]
            growth = [100 * (b / a_ - 1) for a_, b in zip(us, us[1:])]
            D = _stats(R[n], "D").mean
            lim = theory.uniformity_limit(D)
            falling = len(growth) >= 3 and all(x > y for x, y in zip(growth[-3:], growth[-2:]))
            rows.append([f"6. U tends to a constant (Fig. {5 if 'a5' in n else 6}(f)), "
                         f"{n[:5].replace('_', ', ')}",
                         "U approaches a constant",
                         "U at " + ", ".join(f"{lab} {u:.1f}" for lab, u in zip(labels, us))
                         + "; growth per snapshot " + ", ".join(f"{g:.0f} %" for g in growth)
                         + f"; eq. (36) limit 6**(1/(2-D)) = {lim:.1f}",
                         "yes (growth slowing)" if falling else "no (growth not slowing)"])
    # 7. Lambda for quartz
    lam = theory.quartz_lambda()
    rows.append(["7a. Lambda, eq. (44), quartz substitution", "~ 0.1",
                 f"{lam:.4f} (sigma0 50 MPa, Gamma 50 J/m2, mu 0.5, m 8, D 1.25, d0 0.5 mm)",
                 "yes" if 0.03 < lam < 0.3 else "no"])
    if "quartz" in R:
        st = _stats(R["quartz"], "Lambda")
        D = _stats(R["quartz"], "D")
        rows.append(["7b. Lambda simulated, quartz material, m = 8, a = 8, mu = 0.5 "
                     f"(D = {D.mean:.3f})", "~ 0.1",
                     f"{_fmt(st, 4)} over sigma/sigma0 >= {LAMBDA_FROM:g}",
                     "yes" if 0.03 < st.mean < 0.3 else "no"])
    for n in ("m5_a5", "m5_a4"):
        if n in R:
            st = _stats(R[n], "Lambda")
            for key, what in (("Lambda_eq44", "eq. (44) at the measured D"),
                              ("Lambda_eq41", "eq. (41) at the measured A, D and true Vs")):
                th = _stats(R[n], key)
                rows.append([f"7c. Lambda, {n.replace('_', ', ')} (quartz material defaults)",
                             f"{what}: {th.mean:.4f}",
                             f"{_fmt(st, 4)} over sigma/sigma0 >= {LAMBDA_FROM:g}",
                             _agree(th.mean, st) + f"; measured/theory {st.mean / th.mean:.2f}"])
    capped = sorted({n for n, runs in R.items() for r in runs if r["stop"] == "max_grains"})
    if capped:
        notes.append("Stopped by their grain cap before sigma_max (stress reached, mean): "
                     + ", ".join(f"{n} ({np.mean([r['sigma_end'] for r in R[n]]):.2f})"
                                 for n in capped) + ".")
    if quick:
        notes.append("QUICK run: small stresses and few seeds; numbers are not the paper's.")
    return rows, notes


def _disagreements(rows) -> list[str]:
    """One note per claim where trisplit and the paper (or its theory) part."""
    out = []
    for claim, paper, got, verdict in rows:
        if verdict.startswith("no"):
            out.append(f"**Disagrees**: {claim}. Paper: {paper}. trisplit: {got}. "
                       f"Verdict: {verdict}.")
    q_sd = [r[2] for r in rows if r[0].startswith("5b.")]
    if q_sd:
        out.append("The curvature q is noisy per run (its sd is in the 5b rows), so the 5b "
                   "verdicts test the sign and rough size of q, not its second digit.")
    return out


def _markdown(rows, notes, seeds: int, wall: float, figures: list[str]) -> str:
    lines = [
        "# trisplit reproduces *The fractal crushing of granular materials* (1996)",
        "",
        f"{seeds} seeds per case; total wall time {wall:.0f} s "
        f"(`python scripts/reproduce_paper.py`, or `trisplit reproduce`).",
        "",
        "**Agreement rule.** The paper reports one run per case, so a number agrees when the "
        "paper's value lies within two seed standard deviations (sd, the spread of single runs) "
        "of trisplit's mean; a theory prediction agrees when it lies within two sd of the "
        "measurement; 'of order 0.1' means between 0.03 and 0.3. Nothing is tuned to agree.",
        "",
        "**Rules used.** D: least squares of ln N(L >= d_k) on ln d_k over levels 0 to the "
        "level just coarser than the most populous one (the cut-off of eqs. 26-27), at the end "
        "of the run, leaving out coarse levels with no grain left (a = 2); "
        f"'equal depth' fixes levels 0-{EQUAL_DEPTH} at the first increment whose "
        "default range reaches them, so different m are compared over the same sizes. "
        "U = d60/d10 by mass, the grading joined linearly in log2 d and closed at 0 one level "
        "below the finest grain. Lambda = -de/d ln sigma by least squares over "
        f"sigma/sigma0 >= {LAMBDA_FROM:g} (curve C onwards, where the paper finds the "
        "distribution self-similar); q fits -de/d ln sigma ~ sigma^q to the mean slopes of "
        "successive 35-increment blocks over the same range. Curve spacing: the number-median "
        "size d50 (50 % by number larger) tracks the finest size d_s of eq. (31).",
        "",
        "| claim | paper says | trisplit measures (mean +- sd, n seeds) | agrees? |",
        "| --- | --- | --- | --- |",
    ]
    lines += [f"| {' | '.join(r)} |" for r in rows]
    lines += [""] + [f"* {n}" for n in notes]
    if figures:
        lines += ["", "## Figures", ""] + [f"![{f}](figures/{f})" for f in figures]
    return "\n".join(lines) + "\n"


def _figures(out: Path, base: Scene, results: dict, formats=("png",)) -> list[str]:
    from trisplit.plots import figures as fg

    written = []
    fd = out / "figures"
    mat = base.material
    fg.save(fg.figure1(base.specimen.nx, base.specimen.ny, base.specimen.pattern,
                       base.specimen.boundary, mat.d0), fd / "fig1", formats)
    written.append("fig1.png")
    for fig_no, a in ((5, 5.0), (6, 4.0)):
        sc = base.replace(seed=1, material={"m": 5.0, "a": a},
                          output={"geometry": False, "state": False, "figures": False})
        r = simulate(sc)
        snaps = [fg.SnapshotCounts(sn.label, sn.sigma, sn.level_counts) for sn in r.recorder.snapshots]
        f = fg.panels(snaps, r.series, mat.d0,
                      f"Fig. {fig_no}: particle size distributions and compression data, "
                      f"m = 5, a = {a:g} (seed 1)")
        fg.save(f, fd / f"fig{fig_no}", formats, dpi=100)
        written.append(f"fig{fig_no}.png")
        if a == 4.0:
            f = fg.fractured_array(r.state.vertices_float(mat.d0), r.state.levels(), mat.d0,
                                   f"Fig. 7: fractured array, m = 5, a = 4, σ/σ0 = "
                                   f"{r.series['sigma'][-1]:.3g}, {r.state.n_leaves} grains")
            fg.save(f, fd / "fig7", formats, dpi=110)
            written.append("fig7.png")
    a_names = [(a, f"m5_a{a:g}") for a in A_VALUES if f"m5_a{a:g}" in results]
    if a_names:
        st = [_stats(results[n], "D") for _, n in a_names]
        f = fg.dimension_against_a([a for a, _ in a_names], [s.mean for s in st],
                                   [s.sd for s in st], watershed=theory.watershed_a())
        fg.save(f, fd / "d_vs_a", formats, dpi=110)
        written.append("d_vs_a.png")
    lin = [n for n in ("m5_a3", "m5_a4.5", "m5_a8", "m10_a5") if n in results]
    if lin:
        curves = {}
        for n in lin:
            c = CASES[n]
            k = min(len(r["e_curve"]) for r in results[n])
            arr = np.array([r["e_curve"][:k] for r in results[n]])  # (seeds, k, 2)
            D = _stats(results[n], "D").mean
            curves[f"m = {c.m:g}, a = {c.a:g}: D = {D:.2f}, 2/m+1 = {2 / c.m + 1:.2f}, "
                   f"eq. 43 q = {theory.compression_exponent(D, c.m):+.2f}"] = (arr[0, :, 0],
                                                                         arr[:, :, 1].mean(axis=0))
        f = fg.compression_lines(curves, "e-log σ, mean over seeds (eq. 43: slope ~ σ^q, "
                                 "straight when D = 2/m + 1)")
        fg.save(f, fd / "compression", formats, dpi=110)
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
    rows, notes = _table(results, quick)
    notes += _disagreements(rows)
    notes.append("Wall time per case (all seeds): " + ", ".join(
        f"{n} {t:.0f} s" for n, t in times.items()) + ".")
    figs = _figures(out, base, results) if figures else []
    wall = time.perf_counter() - t0
    atomic_write(out / "reproduction.md", _markdown(rows, notes, seeds, wall, figs).encode())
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
