"""The section 1 rules on tetrahedra: D per rule over seeds, printed as a table (docs/3d.md).

    PYTHONPATH=src python scripts/rules_3d.py [--seeds 5] [--grains 20000] [--cubes 4]

For each rule, ``--seeds`` runs of a ``cubes**3`` specimen to ``--grains``
tetrahedra. ``D levels`` is the slope of the per-level counts against the 3D
sizes ``2**(-k/3)`` over the orders coarser than the most populous one (the
estimator of eq. 29 for Palmer-Sanderson); ``D tail`` fits eq. (25)'s
cumulative ``N(L >= d)`` over the six levels just coarser than the most
populous one, shown only if ``0 < D <= 3``. Theory: eq. (29) with ``w = 3`` for Palmer-Sanderson, Sammis
et al.'s 2.58 for their rule. The load average is printed with the timing.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from trisplit.engine3d.lattice3 import sizes3
from trisplit.model.run import simulate
from trisplit.model.scene import Scene


def level_D(counts) -> float:
    c = np.asarray(counts, float)
    finest = int(np.argmax(c))
    if finest < 3 or (c[:finest] == 0).any():
        return float("nan")  # no power law to fit (an empty coarse order)
    return float(-np.polyfit(np.log(sizes3(finest)), np.log(c[:finest]), 1)[0])


def tail_D(counts, window: int = 6) -> float:
    c = np.asarray(counts, float)
    top = int(np.argmax(c))
    lo = max(0, top - window)
    if top - lo < 3:
        return float("nan")
    cum = np.cumsum(c)[lo:top]
    if (cum == 0).any():
        return float("nan")
    D = float(-np.polyfit(np.log(sizes3(top)[lo:]), np.log(cum), 1)[0])
    return D if 0.0 < D <= 3.0 else float("nan")  # outside (0, 3]: no power law


CASES = [("paper", None), ("weibull", None), ("epstein", 0.5), ("palmer-sanderson", 0.6),
         ("palmer-sanderson", 0.75), ("palmer-sanderson", 0.9), ("sammis", 0.25),
         ("sammis", 0.5), ("sammis", 0.75)]


def fmt(values) -> str:
    """``mean ± sd`` over the seeds that have a fit; ``no fit`` if fewer than two do."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size < 2:
        return "no fit"
    return f"{v.mean():.3f} ± {v.std(ddof=1):.3f}" + ("" if v.size == len(values) else
                                                       f" ({v.size} seeds)")


def theory(rule, p) -> str:
    if rule == "palmer-sanderson":
        return f"{3 * (1 + np.log(p) / np.log(2)):.3f} (eq. 29, w = 3)"
    if rule == "sammis":
        return "2.58 (Sammis et al. 1987)"
    return "-"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--grains", type=int, default=20000)
    ap.add_argument("--cubes", type=int, default=4)
    args = ap.parse_args()
    n = args.cubes
    print(f"{n}x{n}x{n} cubes, {args.grains} grains, {args.seeds} seeds, "
          f"load average {os.getloadavg()[0]:.1f}")
    print("| rule | p | D levels | D tail | theory | s per run |")
    print("| --- | --- | --- | --- | --- | ---: |")
    for rule, p in CASES:
        lv, tl, t0 = [], [], time.perf_counter()
        for seed in range(args.seeds):
            scene = Scene.from_dict({"seed": seed, "specimen": {"dim": 3, "nx": n, "ny": n,
                                                                "nz": n},
                                     "breakage": {"rule": rule, **({"p": p} if p else {})},
                                     "loading": {"max_grains": args.grains, "sigma_max": 50.0},
                                     "output": {"geometry": False}})
            counts = simulate(scene).state.level_counts
            lv.append(level_D(counts))
            tl.append(tail_D(counts))
        dt = (time.perf_counter() - t0) / args.seeds
        print(f"| {rule} | {p if p else '-'} | {fmt(lv)} | {fmt(tl)} | {theory(rule, p)} | "
              f"{dt:.1f} |", flush=True)


if __name__ == "__main__":
    main()
