"""Engine benchmark: wall time, grains per second and peak memory per run size.

Runs the paper's scene (m = 5, a = 5, 5 x 5 squares) to a grain count with
nothing but statistics kept (no geometry snapshots, no state file), each
size and sampler in a fresh subprocess so the peak resident memory belongs
to that run alone. Bytes per grain are (peak RSS - RSS after imports) /
grains. Every row prints the 1-minute load average at its end: timings on
a shared machine mean little without it.

    python scripts/bench_engine.py                       # 1e4 .. 1e7, both samplers
    python scripts/bench_engine.py --sizes 1e8 --samplers per-class   # ~10 GB: set
        TRISPLIT_MAX_MEMORY_GB (the memory guard) first
    python scripts/bench_engine.py --sizes --rules 5e5   # every shipped rule, 20 x 20
    python scripts/bench_engine.py --sizes --profile 1e6 # time per grain by phase
    python scripts/bench_engine.py --sizes --strtree 1e3 1e4 1e5
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys

CHILD = r"""
import json, resource, sys, time
from trisplit.model.scene import load_scene
from trisplit.model.run import simulate
def rss():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) * 1024
n, sampler, rule, nx = int(float(sys.argv[1])), sys.argv[2], sys.argv[3], sys.argv[4]
common = ["output.geometry=false", "output.state=false", f"loading.sampler={sampler}",
          f"breakage.rule={rule}", f"specimen.nx={nx}", f"specimen.ny={nx}"]
simulate(load_scene(None, common + ["loading.max_grains=30000"]))  # load the compiled kernels
base = rss()
scene = load_scene(None, common + [f"loading.max_grains={n}", "loading.sigma_max=1e9"], seed=1)
t = time.perf_counter()
r = simulate(scene)
wall = time.perf_counter() - t
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps({"target": n, "grains": r.state.n_leaves, "wall": wall, "peak": peak,
                  "base": base, "state_bytes": r.state.nbytes,
                  "increments": len(r.recorder.sigma), "D": r.summary["fractal_dimension"]}))
"""

PROFILE = r"""
import json, sys, time
import numpy as np
from trisplit.engine import loading as L
from trisplit.engine import sampler as SM
from trisplit.engine.breakage import PaperRule
from trisplit.engine.grains import Grains
from trisplit.engine.specimen import Specimen
acc = {}
def timed(cls, name, phase):
    f = getattr(cls, name)
    def g(*a, **k):
        t = time.perf_counter()
        out = f(*a, **k)
        acc[phase] = acc.get(phase, 0.0) + time.perf_counter() - t
        return out
    setattr(cls, name, g)
for cls in (L._Fresh, SM.PerClassFresh):
    timed(cls, "select", "select")
    timed(cls, "split", "split")
    timed(cls, "at_stress", "table")
n, sampler = int(float(sys.argv[1])), sys.argv[2]
rule = PaperRule(5.0, 5.0)
for warm in (True, False):
    acc.clear()
    st = Grains(Specimen(5, 5), capacity=n)
    lo = L.Loading(sigma_max=1e9, max_grains=2000 if warm else n, sampler=sampler)
    t = time.perf_counter()
    L.crush(st, rule, lo, np.random.default_rng(1), rule.start_stress(0.98))
    wall = time.perf_counter() - t
acc["other"] = wall - sum(acc.values())
print(json.dumps({"grains": st.n_leaves, "wall": wall, **acc}))
"""

STRTREE = r"""
import json, sys, time
import numpy as np
from trisplit.model.scene import load_scene
from trisplit.model.run import simulate
from trisplit.engine.contacts import contact_pairs
from trisplit.io.validate.geometry import shapely_contacts
n = int(float(sys.argv[1]))
scene = load_scene(None, [f"loading.max_grains={n}", "loading.sigma_max=1e9",
                          "output.geometry=false", "output.state=false"], seed=1)
r = simulate(scene)
s = r.state
contact_pairs(s)
t = time.perf_counter(); pairs = contact_pairs(s); t_walk = time.perf_counter() - t
v = s.vertices_float()
t = time.perf_counter(); ref = shapely_contacts(v, 5, 5); t_tree = time.perf_counter() - t
index = np.full(s.n_nodes, -1); index[s.leaf_ids()] = np.arange(s.n_leaves)
body = pairs[:, 2]
other = np.where(body >= 0, index[np.maximum(body, 0)], body)
mine = np.unique(np.stack([index[pairs[:, 0]], other], 1), axis=0)
agree = mine.shape == ref.shape and bool((mine == ref).all())
print(json.dumps({"grains": s.n_leaves, "walk": t_walk, "strtree": t_tree,
                  "pairs": int(mine.shape[0]), "agree": agree}))
"""

RULES = ("paper", "weibull", "epstein", "palmer-sanderson", "sammis")


def _child(code: str, *args: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                         check=True)
    row = json.loads(out.stdout.strip().splitlines()[-1])
    row["load"] = os.getloadavg()[0]
    return row


def _slope(rows) -> float:
    x = [math.log(r["grains"]) for r in rows]
    y = [math.log(r["wall"]) for r in rows]
    xm, ym = sum(x) / len(x), sum(y) / len(y)
    return sum((a - xm) * (b - ym) for a, b in zip(x, y)) / sum((a - xm) ** 2 for a in x)


def sizes_table(sizes, samplers) -> None:
    print(f"{'sampler':>9} {'grains':>11} {'wall s':>8} {'grains/s':>9} {'peak MB':>8} "
          f"{'B/grain':>8} {'state B/gr':>10} {'incs':>5} {'D':>6} {'load':>5}")
    for sampler in samplers:
        rows = []
        for s in sizes:
            r = _child(CHILD, s, sampler, "paper", "5")
            rows.append(r)
            per = (r["peak"] - r["base"]) / r["grains"]
            print(f"{sampler:>9} {r['grains']:>11} {r['wall']:>8.2f} "
                  f"{r['grains'] / r['wall']:>9.3g} {r['peak'] / 2**20:>8.0f} {per:>8.1f} "
                  f"{r['state_bytes'] / r['grains']:>10.1f} {r['increments']:>5} "
                  f"{r['D']:>6.3f} {r['load']:>5.2f}", flush=True)
        sizes_seen = [r["grains"] for r in rows]
        if max(sizes_seen) >= 10 * min(sizes_seen):  # a slope needs sizes apart
            print(f"{sampler:>9}: cost grows as grains^{_slope(rows):.2f} "
                  f"(least squares over the sizes above)")


def rules_table(n: str, samplers, repeats: int = 3) -> None:
    print(f"every shipped rule, 20 x 20 squares to {n} grains (statistics only), "
          f"best of {repeats} runs")
    print(f"{'rule':>17} {'sampler':>9} {'grains':>9} {'wall s':>8} {'grains/s':>9} "
          f"{'/ paper':>7} {'load':>5}")
    for sampler in samplers:
        paper = None
        for rule in RULES:
            # runs of a second or two vary by a third on a shared machine: keep the fastest
            r = min((_child(CHILD, n, sampler, rule, "20") for _ in range(repeats)),
                    key=lambda r: r["wall"])
            rate = r["grains"] / r["wall"]
            paper = rate if rule == "paper" else paper
            print(f"{rule:>17} {sampler:>9} {r['grains']:>9} {r['wall']:>8.2f} {rate:>9.3g} "
                  f"{rate / paper:>7.2f} {r['load']:>5.2f}", flush=True)


def profile_table(n: str, samplers) -> None:
    print(f"time per grain by phase (ns), paper's scene to {n} grains")
    print(f"{'sampler':>9} {'grains':>9} {'select':>7} {'split':>7} {'table':>7} {'other':>7} "
          f"{'total':>7} {'load':>5}")
    for sampler in samplers:
        r = _child(PROFILE, n, sampler)
        ns = {k: 1e9 * r[k] / r["grains"] for k in ("select", "split", "table", "other", "wall")}
        print(f"{sampler:>9} {r['grains']:>9} {ns['select']:>7.0f} {ns['split']:>7.0f} "
              f"{ns['table']:>7.0f} {ns['other']:>7.0f} {ns['wall']:>7.0f} {r['load']:>5.2f}")


def strtree_table(sizes) -> None:
    print("full contact recompute: the run's split-tree walk vs shapely STRtree")
    print(f"{'grains':>10} {'walk s':>8} {'STRtree s':>10} {'ratio':>7} {'contacts':>9} {'agree':>6}")
    for s in sizes:
        r = _child(STRTREE, s)
        print(f"{r['grains']:>10} {r['walk']:>8.3f} {r['strtree']:>10.3f} "
              f"{r['strtree'] / r['walk']:>7.0f} {r['pairs']:>9} {str(r['agree']):>6}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", nargs="*", default=["1e4", "1e5", "1e6", "1e7"],
                   help="grain counts (1e8 needs ~10 GB: only when named)")
    p.add_argument("--samplers", nargs="*", default=["per-class", "per-grain"])
    p.add_argument("--rules", default=None, metavar="N",
                   help="also time every shipped rule on 20 x 20 squares to N grains")
    p.add_argument("--profile", default=None, metavar="N", help="time per grain by phase")
    p.add_argument("--strtree", nargs="*", default=[])
    args = p.parse_args(argv)
    print(f"load average at start: {os.getloadavg()[0]:.2f} (2-core machine shared)")
    if args.sizes:
        sizes_table(args.sizes, args.samplers)
    if args.rules:
        print()
        rules_table(args.rules, args.samplers)
    if args.profile:
        print()
        profile_table(args.profile, args.samplers)
    if args.strtree:
        print()
        strtree_table(args.strtree)
    return 0


if __name__ == "__main__":
    sys.exit(main())
