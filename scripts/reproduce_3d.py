"""The third dimension: ``python scripts/reproduce_3d.py [--seeds N] [--workers W] [--quick]``.

Runs the 3D model (``[specimen] dim = 3``: cubes of six Kuhn tetrahedra,
eq. 13 with ``w = 3``) over a grid of ``(m, a)`` with ``N`` seeds each and
writes ``assets/reproduction_3d.json`` (every run's numbers) and
``assets/reproduction_3d.md`` (the answers, mean +- sd over seeds) with the
figures ``assets/figures/3d_*.png``. ``--report`` redraws from the JSON.

Every run loads to the same finest size: ``sigma_max**m = 4**5`` (eq. 31 with
``w = 3``: ``d_s**3 sigma**m`` is constant), so all ``m`` reach the same depth;
``max_grains`` bounds the time of the small-``a`` runs (they stop earlier;
the report says which).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from trisplit.analysis import measures3 as m3  # noqa: E402
from trisplit.analysis.compression import compression_exponent, compression_index  # noqa: E402
from trisplit.analysis.stats import seed_stats  # noqa: E402
from trisplit.io.files import atomic_write  # noqa: E402

SIZE = (3, 3, 3)
MAX_GRAINS = 300_000
GRID = {5.0: [2.0, 2.25, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0, 8.0], 8.0: [2.0, 3.0, 4.0, 5.0, 8.0],
        10.0: [2.0, 3.0, 5.0]}
QUICK = {5.0: [2.0, 5.0], 8.0: [3.0]}


def one(args) -> dict:
    """One run's numbers (in a worker process)."""
    m, a, seed = args
    from trisplit.model.run import simulate
    from trisplit.model.scene import load_scene

    nx, ny, nz = SIZE
    scene = load_scene("paper_fig5", set={
        "specimen.dim": 3, "specimen.nx": nx, "specimen.ny": ny, "specimen.nz": nz,
        "material.m": m, "material.a": a, "loading.sigma_max": 4.0 ** (5.0 / m),
        "loading.max_grains": MAX_GRAINS, "output.geometry": False}, seed=seed)
    t0 = time.perf_counter()
    run = simulate(scene)
    s, sm = run.series, run.summary
    snaps = run.snapshots
    fits = m3.fractal_fits3([sn.level_counts for sn in snaps], skip_empty=True)
    every = scene.output.snapshot_every
    return {
        "m": m, "a": a, "seed": seed, "wall_s": time.perf_counter() - t0,
        "grains": sm["grains"], "stop": sm["stop_reason"], "sigma_end": sm["sigma"],
        "D": sm["fractal_dimension"],
        "D_pop": m3.fractal_dimension3(run.state.level_counts, skip_empty=True).D,
        "levels": sm["fractal_levels"], "r2": sm["fractal_r2"],
        "q": compression_exponent(s["sigma"], s["voids_ratio"], every=every),
        "Lambda": compression_index(s["sigma"], s["voids_ratio"]),
        "spacing": sm["spacing_slope"], "U": sm["uniformity"], "e": sm["voids_ratio"],
        "snap_sigma": [sn.sigma for sn in snaps], "snap_D": [f.D for f in fits],
        "snap_U": [float(s["uniformity"][sn.increment - 1]) for sn in snaps],
        "snap_e": [float(s["voids_ratio"][sn.increment - 1]) for sn in snaps],
        "sigma": s["sigma"][::5].tolist(), "e_series": s["voids_ratio"][::5].tolist(),
    }


def run_all(seeds: int, workers: int, grid: dict, cache: Path) -> list[dict]:
    """Every run of the grid; finished runs are kept in ``cache`` (JSON lines) and reused."""
    done = {}
    if cache.exists():
        for line in cache.read_text().splitlines():
            r = json.loads(line)
            done[(r["m"], r["a"], r["seed"])] = r
    jobs = [(m, a, seed) for m, alist in grid.items() for a in alist for seed in range(1, seeds + 1)]
    todo = sorted((j for j in jobs if j not in done), key=lambda j: j[1])  # slow small a first
    with ProcessPoolExecutor(workers) as pool, cache.open("a") as log:
        for n, r in enumerate(pool.map(one, todo), 1):
            done[(r["m"], r["a"], r["seed"])] = r
            log.write(json.dumps(r) + "\n")
            log.flush()
            print(f"{n}/{len(todo)} m={r['m']:g} a={r['a']:g} seed={r['seed']} "
                  f"{r['grains']} grains {r['wall_s']:.1f} s", flush=True)
    return [done[j] for j in jobs]


def _stat(rows, key):
    return seed_stats([r[key] for r in rows])


def _fmt(st, nd=3):
    return f"{st.mean:.{nd}f} +- {st.sd:.{nd}f}" if np.isfinite(st.sd) else f"{st.mean:.{nd}f}"


def points(rows):
    out = {}
    for r in rows:
        out.setdefault((r["m"], r["a"]), []).append(r)
    return dict(sorted(out.items()))


def figures(rows, figdir: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from trisplit.plots.common import new_figure, save

    pts = points(rows)
    fig = new_figure(6, 4)
    ax = fig.subplots()
    for m in sorted({k[0] for k in pts}):
        ks = [k for k in pts if k[0] == m]
        st = [_stat(pts[k], "D_pop") for k in ks]
        ax.errorbar([k[1] for k in ks], [s.mean for s in st], [s.sd for s in st], marker="o",
                    capsize=3, label=f"m = {m:g}")
        ax.axhline(3 / m + 2, ls=":", lw=0.8, color=ax.lines[-1].get_color())
    ax.axhspan(2.5, 2.6, color="0.85", label="soils, Sammis et al. (2.5-2.6)")
    ax.set(xlabel="a (coordination exponent)", ylabel="D (3D)", title="3D fractal dimension "
           "against a (dotted: eq. 46, D = 3/m + 2)")
    ax.legend(fontsize=8)
    save(fig, figdir / "3d_D_vs_a", formats=("png",))

    fig = new_figure(6, 4)
    ax = fig.subplots()
    for m in sorted({k[0] for k in pts}):
        ks = [k for k in pts if k[0] == m]
        D = [_stat(pts[k], "D_pop").mean for k in ks]
        q = [_stat(pts[k], "q") for k in ks]
        ax.errorbar(D, [s.mean for s in q], [s.sd for s in q], marker="o", ls="none", capsize=3,
                    label=f"m = {m:g} (simulated)")
        dd = np.linspace(min(D) - 0.05, max(D) + 0.05, 20)
        ax.plot(dd, m3.compression_exponent3_theory(dd, m), lw=0.8,
                color=ax.lines[-1].get_color() if ax.lines else None)
    ax.axhline(0, color="k", lw=0.5)
    ax.set(xlabel="D (3D)", ylabel="q of eq. (43), 3D", title="curvature of e-ln sigma: "
           "simulated (points) and q = m(D-2)/3 - 1 (lines)")
    ax.legend(fontsize=8)
    save(fig, figdir / "3d_q_vs_D", formats=("png",))

    fig = new_figure(10, 4)
    ax1, ax2 = fig.subplots(1, 2)
    for k in [k for k in pts if k[0] == 5.0 and k[1] in (2.0, 3.0, 4.0, 5.0, 8.0)]:
        r = pts[k][0]
        ax1.plot(np.log(r["sigma"]), r["e_series"], label=f"a = {k[1]:g}")
    ax1.set(xlabel="ln(sigma/sigma0)", ylabel="e", title="m = 5, seed 1 (quartz units)")
    ax1.legend(fontsize=8)
    for k in [k for k in pts if k[0] == 8.0]:
        r = pts[k]
        n = min(len(x["snap_U"]) for x in r)
        U = np.array([x["snap_U"][:n] for x in r])
        ax2.errorbar(r[0]["snap_sigma"][:n], U.mean(0), U.std(0, ddof=1), marker="o", capsize=2,
                     label=f"a = {k[1]:g}")
    ax2.set(xscale="log", xlabel="sigma/sigma0", ylabel="U = d60/d10",
            title="m = 8 (quartz): U at the snapshots")
    ax2.legend(fontsize=8)
    save(fig, figdir / "3d_compression", formats=("png",))


def report(rows, seeds_used: int) -> str:
    pts = points(rows)
    L = ["# The third dimension: eq. (46) tested", "",
         f"Specimen {SIZE[0]} x {SIZE[1]} x {SIZE[2]} cubes = {6 * np.prod(SIZE)} Kuhn "
         f"tetrahedra, walls on six sides; paper scheme (fresh draws, 2 % rule), "
         f"dlnsigma = 0.01 from eq. (21); sigma_max = 4**(5/m) (equal finest size for every "
         f"m), max_grains = {MAX_GRAINS}. {seeds_used} seeds per point, mean +- sd. "
         "D is eq. (25) with d = d0 2**(-k/3), fitted over levels from the coarsest populated "
         "one to the one before the most populous (as in 2D, `skip_empty`). q is eq. (43)'s "
         "exponent fitted to the e-ln sigma slopes over blocks of 35 increments from "
         "sigma/sigma0 = 1; its 3D theory is q = m(D - 2)/3 - 1 (so q = 0 at D = 3/m + 2, "
         "eq. 46). Lambda = -de/dln sigma over sigma/sigma0 >= 1, quartz units "
         "(Gamma = 50 J/m^2, sigma0 = 50 MPa, d0 = 0.5 mm, mu = 0.489).", "",
         "| m | a | grains (end) | stops | D | q simulated | q theory at D | Lambda | U end | "
         "spacing (theory -m/3) |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (m, a), r in pts.items():
        D = _stat(r, "D_pop")
        stops = ", ".join(sorted({x["stop"] for x in r}))
        L.append(f"| {m:g} | {a:g} | {_stat(r, 'grains').mean:.0f} | {stops} | {_fmt(D)} | "
                 f"{_fmt(_stat(r, 'q'), 2)} | {m3.compression_exponent3_theory(D.mean, m):.2f} | "
                 f"{_fmt(_stat(r, 'Lambda'), 4)} | {_fmt(_stat(r, 'U'), 2)} | "
                 f"{_fmt(_stat(r, 'spacing'), 2)} ({-m / 3:.2f}) |")
    L += ["", "D per snapshot (m = 5; does D settle as the loading goes on?):", "",
          "| a | " + " | ".join(f"snap {i + 1}" for i in range(6)) + " |",
          "| --- |" + " --- |" * 6]
    for (m, a), r in pts.items():
        if m != 5.0:
            continue
        n = min(len(x["snap_D"]) for x in r)
        cells = []
        for i in range(min(n, 6)):
            st = seed_stats([x["snap_D"][i] for x in r])
            cells.append(f"{_fmt(st, 2)} (s={r[0]['snap_sigma'][i]:.2f})")
        L.append(f"| {a:g} | " + " | ".join(cells + [""] * (6 - len(cells))) + " |")
    L += ["", "![D against a](figures/3d_D_vs_a.png)", "",
          "![q against D](figures/3d_q_vs_D.png)", "",
          "![e-ln sigma and U](figures/3d_compression.png)", ""]
    wall = sum(r["wall_s"] for r in rows)
    L += [f"Total simulated wall time {wall:.0f} s over {len(rows)} runs."]
    return "\n".join(L) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--quick", action="store_true", help="two points, 3 seeds")
    p.add_argument("--report", action="store_true", help="redraw from the JSON only")
    p.add_argument("--out", default=str(ROOT / "assets"))
    args = p.parse_args(argv)
    out = Path(args.out)
    data = out / "reproduction_3d.json"
    if args.report:
        rows = json.loads(data.read_text())["runs"]
    else:
        seeds = 3 if args.quick else args.seeds
        rows = run_all(seeds, args.workers, QUICK if args.quick else GRID,
                       out / "reproduction_3d.cache.jsonl")
        atomic_write(data, json.dumps({"size": SIZE, "max_grains": MAX_GRAINS, "runs": rows},
                                      indent=1).encode())
    seeds_used = max(r["seed"] for r in rows)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    figures(rows, out / "figures")
    atomic_write(out / "reproduction_3d.md", report(rows, seeds_used).encode())
    print(f"{len(rows)} runs -> {out / 'reproduction_3d.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
