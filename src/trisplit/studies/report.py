"""The reproduction report: one row per claim of the paper, and its Markdown.

The agreement rule is stated once and used everywhere: the paper reports
one run per case, so a number agrees when the paper's value lies within
**two seed standard deviations** of trisplit's mean (the spread of single
runs); a theory prediction agrees when it lies within two sd of the
measurement. Nothing is fitted to the paper's numbers.

Examples
--------
>>> agree(1.36, analysis.seed_stats([1.30, 1.35, 1.40]))
'yes'
"""

from __future__ import annotations

import numpy as np

from trisplit.analysis import measures as analysis
from trisplit.analysis import theory
from trisplit.studies.cases import A_VALUES, CASES, EQUAL_DEPTH, LAMBDA_FROM

__all__ = ["agree", "claims", "disagreements", "markdown"]


def _stats(runs: list[dict], key: str) -> analysis.SeedStats:
    return analysis.seed_stats([r[key] for r in runs])


def agree(paper: float, st: analysis.SeedStats) -> str:
    """``"yes"`` when ``paper`` lies within two sd of the mean, else ``"no (...)"`` (or ``"n/a"``)."""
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


def claims(results: dict[str, list[dict]], quick: bool) -> tuple[list[list[str]], list[str]]:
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
                         agree(paper, st)])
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
                     f"eq. (33): -m/2 = {-m / 2:g}", _fmt(st), agree(-m / 2, st)])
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
                         else _fmt(st), agree(2.0, st)])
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
                     "q = 0 (linear)", _fmt(st), agree(0.0, st)])
    for n in lin_cases:
        D = _stats(R[n], "D")
        m = CASES[n].m
        qth = theory.compression_exponent(D.mean, m)
        st = _stats(R[n], "q")
        rows.append([f"5b. e-ln sigma curvature q (eq. 43), {n.replace('_', ', ')}: "
                     f"D = {D.mean:.3f}, 2/m + 1 = {theory.linear_D_2d(m):.3f}",
                     f"q = m(D-1)/2 - 1 = {qth:+.3f} (0 = straight)",
                     _fmt(st), agree(qth, st)])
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
                             agree(th.mean, st) + f"; measured/theory {st.mean / th.mean:.2f}"])
    capped = sorted({n for n, runs in R.items() for r in runs if r["stop"] == "max_grains"})
    if capped:
        notes.append("Stopped by their grain cap before sigma_max (stress reached, mean): "
                     + ", ".join(f"{n} ({np.mean([r['sigma_end'] for r in R[n]]):.2f})"
                                 for n in capped) + ".")
    if quick:
        notes.append("QUICK run: small stresses and few seeds; numbers are not the paper's.")
    return rows, notes


def disagreements(rows) -> list[str]:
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


def markdown(rows, notes, seeds: int, wall: float, figures: list[str]) -> str:
    """The text of ``reproduction.md``: the rules, the claims table, notes and figures."""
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
