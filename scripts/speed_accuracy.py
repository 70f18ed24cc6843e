"""What each knob costs and what it changes (issue: speed against accuracy).

Starting from the paper's settings (m = 5, a = 5, 5 x 5 squares, d ln sigma =
0.01, 2 % rule, walls, sigma_max = 4), one knob at a time is varied and each
setting is run over several seeds. For every setting it reports wall time
and, against the knob's highest-effort setting, the change in

* grains per initial grain at a fixed stress (sigma/sigma0 = 2),
* the uniformity coefficient U at that stress,
* the fractal dimension D at the end (sigma/sigma0 = 4),
* the voids-ratio curve: max |e - e_ref| over ln sigma in [ln 0.5, ln 4],

each as mean +- standard error over seeds. It writes a CSV of every run, a
Markdown table and a plot of error against wall time (one curve per knob).

    python scripts/speed_accuracy.py                 # full study, ~10 min on 2 cores
    python scripts/speed_accuracy.py --seeds 3 --quick
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np

from trisplit.analysis import measures as analysis
from trisplit.model.run import simulate
from trisplit.model.scene import load_scene

SIGMA_FIX = 2.0
E_GRID = np.linspace(np.log(0.5), np.log(4.0), 200)

KNOBS = {
    # knob: (list of --set overrides per setting, label, index of the reference setting)
    "dlnsigma": ([f"loading.dlnsigma={v}" for v in (0.04, 0.02, 0.01, 0.005, 0.0025)], -1),
    "stop_fraction": ([f"loading.stop_fraction={v}" for v in (0.1, 0.05, 0.02, 0.01, 0.005, 0.002)], -1),
    "specimen": ([f"specimen.nx={n};specimen.ny={n}" for n in (5, 10, 20, 40)], -1),
    "boundary": (["specimen.nx=10;specimen.ny=10;specimen.boundary=walls",
                  "specimen.nx=10;specimen.ny=10;specimen.boundary=periodic"], -1),
    "quenched dlnsigma": ([f"loading.scheme=quenched;loading.dlnsigma={v}"
                           for v in (0.04, 0.02, 0.01, 0.005, 0.0025)], -1),
}
QUICK = {"specimen": ([f"specimen.nx={n};specimen.ny={n}" for n in (5, 10, 20)], -1)}


def measure(overrides: list[str], seed: int) -> dict:
    scene = load_scene(None, ["output.geometry=false", "output.state=false", *overrides], seed=seed)
    t = time.perf_counter()
    r = simulate(scene)
    wall = time.perf_counter() - t
    s = r.series
    n0 = 2 * scene.specimen.nx * scene.specimen.ny
    i = int(np.searchsorted(s["sigma"], SIGMA_FIX, side="right")) - 1
    e = np.interp(E_GRID, np.log(s["sigma"]), s["voids_ratio"])
    return {
        "wall": wall,
        "grains_fix": s["grains"][i] / n0,
        "U_fix": float(analysis.uniformity(s["level_counts"][i])),
        "D": r.summary["fractal_dimension"],
        "e_curve": e,
        "grains": r.state.n_leaves,
    }


def mean_sem(values) -> tuple[float, float]:
    v = np.asarray(values, dtype=float)
    return float(v.mean()), float(v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else float("nan")


def study(seeds: int, knobs: dict) -> tuple[list[dict], list[dict]]:
    raw, table = [], []
    for knob, (settings, ref_index) in knobs.items():
        runs = {}
        for setting in settings:
            overrides = setting.split(";")
            runs[setting] = [measure(overrides, seed) for seed in range(1, seeds + 1)]
            for seed, m in enumerate(runs[setting], 1):
                raw.append({"knob": knob, "setting": setting, "seed": seed,
                            **{k: v for k, v in m.items() if k != "e_curve"}})
            print(f"  {knob:18s} {setting:60s} {np.mean([m['wall'] for m in runs[setting]]):7.2f} s",
                  file=sys.stderr, flush=True)
        ref = runs[settings[ref_index]]
        ref_e = np.mean([m["e_curve"] for m in ref], axis=0)
        for setting in settings:
            rs = runs[setting]
            row = {"knob": knob, "setting": setting, "reference": setting == settings[ref_index],
                   "wall": mean_sem([m["wall"] for m in rs])}
            for q in ("grains_fix", "U_fix", "D"):
                mine = mean_sem([m[q] for m in rs])
                base = mean_sem([m[q] for m in ref])
                row[q] = mine
                row["d_" + q] = (mine[0] - base[0], float(np.hypot(mine[1], base[1])))
            de = [np.max(np.abs(m["e_curve"] - ref_e)) for m in rs]
            row["d_e"] = mean_sem(de)
            table.append(row)
    return raw, table


def seeds_table(n_max: int) -> list[dict]:
    """How the standard error of D and of the e curve shrink with seeds."""
    pool = [measure([], seed) for seed in range(1, n_max + 1)]
    out = []
    for n in (1, 2, 4, 8, 16):
        if n > n_max:
            break
        d = [m["D"] for m in pool]
        out.append({"seeds": n, "wall": n * np.mean([m["wall"] for m in pool]),
                    "sem_D": float(np.std(d, ddof=1) / np.sqrt(n)),
                    "sem_e": float(np.std([m["e_curve"][-1] for m in pool], ddof=1) / np.sqrt(n))})
    return out


def fmt(ms, digits=3) -> str:
    return f"{ms[0]:+.{digits}f} ± {ms[1]:.{digits}f}"


def write_outputs(raw, table, seed_rows, out: Path, seeds: int) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "speed_accuracy.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(raw[0]))
        w.writeheader()
        w.writerows(raw)
    lines = [
        "# Speed against accuracy",
        "",
        f"Paper's scene (m = 5, a = 5), one knob at a time, {seeds} seeds per setting; "
        f"differences against the knob's reference (highest effort, marked *), mean ± standard "
        f"error. Grains per initial grain and U at sigma/sigma0 = {SIGMA_FIX}; D at sigma/sigma0 = 4; "
        "Δe = max |e - e_ref| over sigma/sigma0 in [0.5, 4].",
        "",
        "| knob | setting | wall s | grains/N0 | Δ grains/N0 | Δ U | D | Δ D | Δe |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in table:
        star = " *" if r["reference"] else ""
        lines.append(
            f"| {r['knob']} | `{r['setting']}`{star} | {r['wall'][0]:.2f} | {r['grains_fix'][0]:.1f} | "
            f"{fmt(r['d_grains_fix'], 1)} | {fmt(r['d_U_fix'], 2)} | {r['D'][0]:.3f} | "
            f"{fmt(r['d_D'])} | {r['d_e'][0]:.4f} ± {r['d_e'][1]:.4f} |")
    lines += ["", "Seeds: standard error of the mean shrinks as 1/sqrt(n)", "",
              "| seeds | wall s | sem D | sem e(sigma=4) |", "| ---: | ---: | ---: | ---: |"]
    for r in seed_rows:
        lines.append(f"| {r['seeds']} | {r['wall']:.2f} | {r['sem_D']:.4f} | {r['sem_e']:.4f} |")
    (out / "speed_accuracy.md").write_text("\n".join(lines) + "\n")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for knob in dict.fromkeys(r["knob"] for r in table):
        rows = [r for r in table if r["knob"] == knob and not r["reference"]]
        t = [r["wall"][0] for r in rows]
        axes[0].errorbar(t, [abs(r["d_D"][0]) for r in rows], yerr=[r["d_D"][1] for r in rows],
                         marker="o", capsize=2, label=knob)
        axes[1].errorbar(t, [r["d_e"][0] for r in rows], yerr=[r["d_e"][1] for r in rows],
                         marker="o", capsize=2, label=knob)
        for r, x in zip(rows, t):
            short = r["setting"].split(";")[-1].split("=")[-1]
            axes[0].annotate(short, (x, abs(r["d_D"][0])), fontsize=6, xytext=(3, 3),
                             textcoords="offset points")
            axes[1].annotate(short, (x, r["d_e"][0]), fontsize=6, xytext=(3, 3),
                             textcoords="offset points")
    from matplotlib.ticker import NullFormatter

    for ax, name in zip(axes, ["|Δ D| against reference", "max |Δ e| against reference"]):
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("wall time per run (s)")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("What each knob costs and changes (paper's scene, m = 5, a = 5)")
    fig.tight_layout()
    (out / "figures").mkdir(exist_ok=True)
    fig.savefig(out / "figures" / "speed_accuracy.png", dpi=110)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=6)
    p.add_argument("--out", default="assets")
    p.add_argument("--quick", action="store_true", help="smaller specimens only")
    args = p.parse_args(argv)
    knobs = {**KNOBS, **(QUICK if args.quick else {})}
    measure(["loading.sigma_max=0.6"], 1)  # load the compiled kernels before timing anything
    t0 = time.perf_counter()
    raw, table = study(args.seeds, knobs)
    seed_rows = seeds_table(16 if not args.quick else 4)
    write_outputs(raw, table, seed_rows, Path(args.out), args.seeds)
    print((Path(args.out) / "speed_accuracy.md").read_text())
    print(f"study took {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
