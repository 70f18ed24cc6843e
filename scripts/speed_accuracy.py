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
Markdown table and a plot of error against wall time (one column per knob;
``--replot`` redraws it from the saved table alone).

    python scripts/speed_accuracy.py                 # full study, ~10 min on 2 cores
    python scripts/speed_accuracy.py --seeds 3 --quick
    python scripts/speed_accuracy.py --replot        # only the figure, from OUT/speed_accuracy.md
"""

from __future__ import annotations

import argparse
import csv
import io
import re
import sys
import time
from pathlib import Path

import numpy as np

from trisplit.analysis import measures as analysis
from trisplit.io.files import atomic_write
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
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=list(raw[0]))
    w.writeheader()
    w.writerows(raw)
    atomic_write(out / "speed_accuracy.csv", buf.getvalue().encode())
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
    atomic_write(out / "speed_accuracy.md", ("\n".join(lines) + "\n").encode())
    plot(table, out / "figures" / "speed_accuracy.png")


_PM = r"([+-]?[0-9.]+) ± ([0-9.]+)"


def read_table(path: Path) -> list[dict]:
    """The rows of a ``speed_accuracy.md`` this script wrote (what :func:`plot` needs)."""
    rows = []
    for line in path.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 9 or not cells[1].startswith("`"):
            continue
        d_D, d_e = re.fullmatch(_PM, cells[7]), re.fullmatch(_PM, cells[8])
        rows.append({"knob": cells[0], "setting": cells[1].split("`")[1],
                     "reference": cells[1].endswith("*"), "wall": (float(cells[2]), float("nan")),
                     "d_D": (float(d_D[1]), float(d_D[2])), "d_e": (float(d_e[1]), float(d_e[2]))})
    if not rows:
        raise SystemExit(f"{path}: expected the table written by this script, found no rows")
    return rows


def _short(setting: str) -> str:
    """``loading.dlnsigma=0.01`` -> ``0.01``; ``...;specimen.boundary=walls`` -> ``walls``."""
    return setting.split(";")[-1].split("=")[-1]


def plot(table: list[dict], path: Path) -> None:
    """Error against wall time: one column per knob, signed Δ D (top) and max |Δ e| (bottom).

    Δ D keeps its sign (its ± standard error may straddle 0; the band is the
    ± 0.01 the docs aim for); max |Δ e| is a positive distance, so its axis
    starts at 0. Each point is labelled with the knob's value.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    knobs = list(dict.fromkeys(r["knob"] for r in table))
    fig, axes = plt.subplots(2, len(knobs), figsize=(2.7 * len(knobs), 5.6), sharey="row",
                             layout="constrained")
    for j, knob in enumerate(knobs):
        rows = [r for r in table if r["knob"] == knob and not r["reference"]]
        ref = next(r for r in table if r["knob"] == knob and r["reference"])
        t = np.array([r["wall"][0] for r in rows])
        color = f"C{j}"
        for row, (ax, key) in enumerate(zip(axes[:, j], ("d_D", "d_e"))):
            y = np.array([r[key][0] for r in rows])
            ax.errorbar(t, y, yerr=[r[key][1] for r in rows], marker="o", ms=4, capsize=2,
                        color=color, lw=1.2)
            for k, (r, x, v) in enumerate(zip(rows, t, y)):
                # labels alternate above / below (Δ D) or sit above (|Δ e|, near its 0 axis);
                # of two points at about the same time, the higher is labelled above
                near = [yy for i, (tt, yy) in enumerate(zip(t, y))
                        if i != k and abs(np.log(tt / x)) < 0.1]
                up = v >= max(near) if near else (k % 2 == 0 or row == 1)
                ax.annotate(_short(r["setting"]), (x, v), xytext=(4, 5 if up else -5),
                            textcoords="offset points", fontsize=7,
                            va="bottom" if up else "top")
            ax.set_xscale("log")
            ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.margins(x=0.35)
            ax.grid(alpha=0.3)
        axes[0, j].set_title(f"{knob}\n(reference {_short(ref['setting'])})", fontsize=9)
        axes[0, j].axhline(0.0, color="k", lw=0.6)
        axes[0, j].axhspan(-0.01, 0.01, color="0.85", zorder=0)
        axes[1, j].set_xlabel("wall time per run (s)", fontsize=8)
    axes[0, 0].set_ylabel("Δ D against reference\n(mean ± s.e.; band ± 0.01)")
    axes[1, 0].set_ylabel("max |Δ e| against reference\n(mean ± s.e.)")
    axes[1, 0].set_ylim(bottom=0.0)
    fig.suptitle("What each knob costs and changes (paper's scene, m = 5, a = 5)")
    from trisplit.plots.common import save_as

    save_as(fig, path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=6)
    p.add_argument("--out", default="assets")
    p.add_argument("--quick", action="store_true", help="smaller specimens only")
    p.add_argument("--replot", action="store_true",
                   help="only redraw OUT/figures/speed_accuracy.png from OUT/speed_accuracy.md")
    args = p.parse_args(argv)
    if args.replot:
        out = Path(args.out)
        plot(read_table(out / "speed_accuracy.md"), out / "figures" / "speed_accuracy.png")
        print(out / "figures" / "speed_accuracy.png")
        return 0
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
