"""Engine benchmark: wall time, grains per second and peak memory per run size.

Runs the paper's scene (m = 5, a = 5, 5 x 5 squares) to a grain count with
nothing but statistics kept (no geometry snapshots, no state file), each size
in a fresh subprocess so the peak resident memory belongs to that run alone.
Bytes per grain are (peak RSS - RSS after imports) / grains.

    python scripts/bench_engine.py                 # 1e4 .. 1e7
    python scripts/bench_engine.py --sizes 1e4 1e6 --strtree 1e3 1e4 1e5
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys

CHILD = r"""
import json, resource, sys, time
import numpy as np
from trisplit.model.scene import load_scene
from trisplit.model.run import simulate
def rss():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) * 1024
n = int(float(sys.argv[1]))
warm = load_scene(None, ["loading.sigma_max=0.6", "output.geometry=false", "output.state=false"])
simulate(warm)  # load the compiled kernels before measuring
base = rss()
scene = load_scene(None, [f"loading.max_grains={n}", "loading.sigma_max=1e9",
                          "output.geometry=false", "output.state=false"], seed=1)
t = time.perf_counter()
r = simulate(scene)
wall = time.perf_counter() - t
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps({"target": n, "grains": r.state.n_leaves, "wall": wall, "peak": peak,
                  "base": base, "state_bytes": r.state.nbytes,
                  "increments": len(r.recorder.sigma), "D": r.summary["fractal_dimension"]}))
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


def _child(code: str, arg: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code, arg], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", nargs="*", default=["1e4", "1e5", "1e6", "1e7"])
    p.add_argument("--strtree", nargs="*", default=["1e3", "1e4", "1e5"])
    args = p.parse_args(argv)

    rows = [_child(CHILD, s) for s in args.sizes]
    print(f"{'grains':>10} {'wall s':>8} {'grains/s':>10} {'peak MB':>8} {'B/grain':>8} "
          f"{'state B/grain':>13} {'incs':>5} {'D':>6}")
    for r in rows:
        per = (r["peak"] - r["base"]) / r["grains"]
        print(f"{r['grains']:>10} {r['wall']:>8.2f} {r['grains'] / r['wall']:>10.3g} "
              f"{r['peak'] / 2**20:>8.0f} {per:>8.1f} {r['state_bytes'] / r['grains']:>13.1f} "
              f"{r['increments']:>5} {r['D']:>6.3f}")
    if len(rows) >= 2:
        x = [math.log(r["grains"]) for r in rows]
        y = [math.log(r["wall"]) for r in rows]
        xm, ym = sum(x) / len(x), sum(y) / len(y)
        slope = sum((a - xm) * (b - ym) for a, b in zip(x, y)) / sum((a - xm) ** 2 for a in x)
        print(f"cost grows as grains^{slope:.2f} (least squares over the sizes above)")

    if args.strtree:
        print()
        print("full contact recompute: the run's split-tree walk vs shapely STRtree")
        print(f"{'grains':>10} {'walk s':>8} {'STRtree s':>10} {'ratio':>7} {'contacts':>9} {'agree':>6}")
        for s in args.strtree:
            r = _child(STRTREE, s)
            print(f"{r['grains']:>10} {r['walk']:>8.3f} {r['strtree']:>10.3f} "
                  f"{r['strtree'] / r['walk']:>7.0f} {r['pairs']:>9} {str(r['agree']):>6}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
