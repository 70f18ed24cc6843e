"""Statistical equivalence of the two samplers of the paper's scheme.

``[loading] sampler = "per-class"`` (Binomial per (level, C) class, then a
uniform sample) and ``"per-grain"`` (one ``u`` per live grain) should give
the same law of the whole run. This script runs both over many seeds to a
fixed stress and prints, per case:

* per level: mean grains under each sampler and the p-values of a
  two-sample Mann-Whitney U test and a two-sample Kolmogorov-Smirnov test
  on the counts (levels where both samplers have a mean under 0.5 are
  skipped);
* the total N and the fractal dimension D (eq. 25): mean, sd, standard
  error per sampler and Welch's t-test p-value.

With 4 cases and ~15 levels each, about 60 per-level tests are made: a few
p-values under 0.05 are expected by chance; the smallest p-value against
the Bonferroni line (0.05 / tests) is printed at the end.

    python scripts/sampler_equivalence.py --seeds 200 --markdown
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
from scipy import stats

from trisplit.analysis.fractal import fractal_dimension
from trisplit.engine.breakage import PaperRule
from trisplit.engine.grains import Grains
from trisplit.engine.loading import Loading, crush
from trisplit.engine.specimen import Specimen

# (name, m, a, sigma_max): the paper's scene and three variations, at small stresses
CASES = (("paper m=5 a=5", 5.0, 5.0, 1.6), ("a=2", 5.0, 2.0, 1.2),
         ("a=8", 5.0, 8.0, 1.8), ("m=10", 10.0, 5.0, 1.25))


def run(m, a, sigma_max, sampler, seed):
    rule = PaperRule(m, a)
    state = Grains(Specimen(5, 5))
    crush(state, rule, Loading(sigma_max=sigma_max, sampler=sampler),
          np.random.default_rng(seed), rule.start_stress(0.98))
    return state.level_counts.copy()


def case_rows(name, m, a, sigma_max, seeds):
    counts = {s: np.array([run(m, a, sigma_max, s, seed) for seed in range(seeds)])
              for s in ("per-class", "per-grain")}
    c, g = counts["per-class"], counts["per-grain"]
    levels = []
    for k in range(c.shape[1]):
        if max(c[:, k].mean(), g[:, k].mean()) < 0.5:
            continue
        same = np.array_equal(np.unique(c[:, k]), np.unique(g[:, k])) and np.unique(c[:, k]).size == 1
        p_mw = 1.0 if same else stats.mannwhitneyu(c[:, k], g[:, k]).pvalue
        p_ks = 1.0 if same else stats.ks_2samp(c[:, k], g[:, k]).pvalue
        levels.append((k, c[:, k].mean(), g[:, k].mean(), p_mw, p_ks))
    whole = {}
    for s, arr in counts.items():
        n = arr.sum(axis=1).astype(float)
        d = np.array([fractal_dimension(row).D for row in arr])
        whole[s] = (n, d)
    return levels, whole


def _msd(x):
    x = x[np.isfinite(x)]
    return x.mean(), x.std(ddof=1), x.std(ddof=1) / np.sqrt(x.size)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=200)
    p.add_argument("--markdown", action="store_true", help="print markdown tables")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    all_p = []
    for name, m, a, smax in CASES:
        levels, whole = case_rows(name, m, a, smax, args.seeds)
        print(f"\n### {name}, sigma/sigma0 = {smax}, {args.seeds} seeds per sampler\n")
        print("| level | mean N per-class | mean N per-grain | Mann-Whitney p | KS p |")
        print("| ---: | ---: | ---: | ---: | ---: |")
        for k, mc, mg, pmw, pks in levels:
            all_p.append(pmw)
            print(f"| {k} | {mc:.2f} | {mg:.2f} | {pmw:.3f} | {pks:.3f} |")
        print()
        print("| quantity | per-class mean (sd) ± se | per-grain mean (sd) ± se | Welch p |")
        print("| --- | ---: | ---: | ---: |")
        for i, q in enumerate(("N", "D")):
            xc, xg = whole["per-class"][i], whole["per-grain"][i]
            mc, sc, ec = _msd(xc)
            mg, sg, eg = _msd(xg)
            pw = stats.ttest_ind(xc[np.isfinite(xc)], xg[np.isfinite(xg)], equal_var=False).pvalue
            all_p.append(pw)
            fmt = ".1f" if q == "N" else ".4f"
            print(f"| {q} | {mc:{fmt}} ({sc:{fmt}}) ± {ec:{fmt}} | "
                  f"{mg:{fmt}} ({sg:{fmt}}) ± {eg:{fmt}} | {pw:.3f} |")
        sys.stdout.flush()
    all_p = np.array(all_p)
    print(f"\n{all_p.size} tests: smallest p = {all_p.min():.4f} (Bonferroni line "
          f"{0.05 / all_p.size:.5f}); {int((all_p < 0.05).sum())} under 0.05 "
          f"(expected by chance ~{0.05 * all_p.size:.1f})")
    print(f"wall {time.perf_counter() - t0:.0f} s, load average {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
