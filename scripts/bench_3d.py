"""3D engine benchmark: wall time, tetrahedra per second and peak memory per run size.

The 3D scene (``[specimen] dim = 3``, 4 x 4 x 4 cubes = 384 Kuhn tetrahedra,
m = 5, a = 5, paper scheme) run to a grain count with statistics only (no
geometry snapshots, no state file), each size in a fresh subprocess so the
peak resident memory is that run's. Bytes per grain are
(peak RSS - RSS after imports) / grains, measured before the checkpoint
steps. Then the final state is saved as a checkpoint (``save s``) and read
back (``load s``: the tree and contact lists rebuilt, :mod:`trisplit.io.checkpoint_state`),
and, up to ``--validate-max`` grains, checked by the independent exact
validator (``validate s``, :mod:`trisplit.io.validate.tetrahedra`). The load
average is printed with the table: on a shared machine the times scale with it.

    python scripts/bench_3d.py                      # 1e4 1e5 1e6
    python scripts/bench_3d.py --sizes 1e6 --n 6
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, os, resource, sys, tempfile, time
import numpy
from trisplit.io import checkpoint, checkpoint_store
from trisplit.io.validate.tetrahedra import check_state3
from trisplit.model.scene import load_scene
from trisplit.model.run import run_id, simulate
def rss():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) * 1024
n, c, vmax = int(float(sys.argv[1])), int(sys.argv[2]), int(float(sys.argv[3]))
geo = [f"specimen.dim=3", f"specimen.nx={c}", f"specimen.ny={c}", f"specimen.nz={c}",
       "output.geometry=false", "output.state=false"]
simulate(load_scene(None, geo + ["loading.sigma_max=0.6"]))  # compiled kernels loaded
base = rss()
scene = load_scene(None, geo + [f"loading.max_grains={n}", "loading.sigma_max=1e9"], seed=1)
t = time.perf_counter()
r = simulate(scene)
wall = time.perf_counter() - t
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
path = os.path.join(tempfile.mkdtemp(), "checkpoint")
t = time.perf_counter()
checkpoint.save(path, r.state, numpy.random.default_rng(0), r.recorder,
                r.summary["increments"] + 1, scene=scene.to_dict(), run_id=run_id(scene.to_dict()))
save = time.perf_counter() - t
t = time.perf_counter()
cp = checkpoint.load(path, r.state.specimen)
load = time.perf_counter() - t
assert cp.state.n_leaves == r.state.n_leaves
checkpoint_store.remove(path)
check = None
if r.state.n_leaves <= vmax:
    t = time.perf_counter()
    assert check_state3(r.state).ok
    check = time.perf_counter() - t
print(json.dumps({"target": n, "grains": r.state.n_leaves, "wall": wall,
                  "bytes_per_grain": (peak - base) / r.state.n_leaves,
                  "increments": r.summary["increments"], "save": save, "load": load,
                  "validate": check}))
"""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", nargs="+", default=["1e4", "1e5", "1e6"])
    p.add_argument("--n", type=int, default=4, help="cubes per side of the specimen")
    p.add_argument("--validate-max", default="2e5",
                   help="validate the final state up to this many grains")
    args = p.parse_args(argv)
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env.setdefault("TRISPLIT_MAX_MEMORY_GB", "6")
    print(f"load average before: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} "
          f"{os.getloadavg()[2]:.2f}; specimen {args.n}^3 cubes = {6 * args.n ** 3} tetrahedra")
    print("| grains | increments | wall s | grains/s | bytes/grain | save s | load s | "
          "validate s | load (1 min) |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for size in args.sizes:
        out = subprocess.run([sys.executable, "-c", CHILD, size, str(args.n),
                              args.validate_max], env=env,
                             capture_output=True, text=True, check=True).stdout
        r = json.loads(out.strip().splitlines()[-1])
        print(f"| {r['grains']} | {r['increments']} | {r['wall']:.2f} | "
              f"{r['grains'] / r['wall']:.3g} | {r['bytes_per_grain']:.0f} | "
              f"{r['save']:.2f} | {r['load']:.2f} | "
              f"{'-' if r['validate'] is None else format(r['validate'], '.2f')} | "
              f"{os.getloadavg()[0]:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
