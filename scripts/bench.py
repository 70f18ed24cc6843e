"""The benchmark a user runs: the whole pipeline through the CLI, beside the library engine.

Not a test: a table. Every row is one command in a fresh subprocess, timed from
spawn to exit (start-up included, as a user waits for it), with the peak resident
memory of that process (``os.wait4``) and bytes per grain = peak RSS / grains
(start-up included: what the machine must have). Each row prints the 1-minute
load average at its end: on a shared machine the times scale with it. The
targets are issue 25's; ``-`` where it sets none.

Rows:

* ``startup``: ``trisplit --version``, the median of five;
* ``library``: the engine alone, in one process (``ts.simulate`` of the paper's
  scene, per-class sampler, statistics only), time and memory from after the
  imports (as ``scripts/bench_engine.py``);
* ``run stats``: ``trisplit run`` as shipped (checkpoints every 60 s), per-class,
  statistics only (``output.geometry=false``), ``loading.sigma_max=1000``;
  ``run stats, no ckpt``: the same with ``output.checkpoint_seconds=0``;
* ``pipeline``: with geometry and state kept (the scene's defaults, sigma_max
  1e9): ``trisplit run``, ``export vtu``, ``export png``, ``validate``, and
  their total; ``export msh`` beside it (Gmsh, conforming);
* ``3d run stats``: ``trisplit run`` of the 3D scene (4 x 4 x 4 cubes,
  ``specimen.dim=3``), per-class sampler, statistics only, as shipped.

    python scripts/bench.py                 # 10^6 and 10^7 (about 5 minutes here)
    python scripts/bench.py --sizes 1e6     # a quick look
    python scripts/bench.py --sizes 1e8 --rows library,run   # ~10-15 GB: set
        TRISPLIT_MAX_MEMORY_GB (the memory guard) first

Linux and macOS (``os.wait4``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

# row -> (label, target s at 1e6, 1e7, 1e8; target B/grain or None)
TARGETS = {
    "startup": ("trisplit --version", None, None, None, None),
    "library": ("library engine (per-class)", None, None, None, None),
    "run": ("trisplit run stats (shipped)", None, None, 75, 105),
    "run-nockpt": ("trisplit run stats, no ckpt", None, None, None, None),
    "run-geo": ("pipeline: trisplit run", None, None, None, None),
    "vtu": ("pipeline: export vtu", None, None, None, None),
    "png": ("pipeline: export png", None, None, None, None),
    "validate": ("pipeline: validate", None, None, None, None),
    "pipeline": ("pipeline: total", 8, 40, None, None),
    "msh": ("export msh", None, None, None, 400),
    "3d": ("3d trisplit run stats (per-class)", None, 30, 300, 150),
}
ROWS = {"startup": ["startup"], "library": ["library"], "run": ["run", "run-nockpt"],
        "pipeline": ["run-geo", "vtu", "png", "validate", "pipeline"], "msh": ["msh"], "3d": ["3d"]}
STATS = ["--set", "loading.sampler=per-class", "--set", "loading.sigma_max=1000",
         "--set", "output.geometry=false"]
LIBRARY = r"""
import json, resource, sys, time
import trisplit as ts
from trisplit.model.scene import load_scene
n = int(float(sys.argv[1]))
keys = ["output.geometry=false", "output.state=false", "loading.sampler=per-class",
        "loading.sigma_max=1000"]
ts.simulate(load_scene(None, keys + ["loading.max_grains=300000"]))  # every kernel (some load above 3e4)
def rss():
    with open("/proc/self/status") as fh:
        return next(int(l.split()[1]) * 1024 for l in fh if l.startswith("VmRSS"))
base = rss()
t = time.perf_counter()
run = ts.simulate(load_scene(None, keys + [f"loading.max_grains={n}"]))
wall = time.perf_counter() - t
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps({"wall": wall, "peak": peak - base, "grains": run.summary["grains"]}))
"""


def _cli() -> list[str]:
    exe = shutil.which("trisplit")
    return [exe] if exe else [sys.executable, "-m", "trisplit"]


WRAP = r"""
import json, os, sys, time
t = time.perf_counter()
pid = os.spawnvp(os.P_NOWAIT, sys.argv[1], sys.argv[1:])
_, status, ru = os.wait4(pid, 0)
wall = time.perf_counter() - t
peak = ru.ru_maxrss * (1 if sys.platform == "darwin" else 1024)
print(json.dumps({"wall": wall, "peak": peak, "rc": os.waitstatus_to_exitcode(status)}))
"""


def _measure(cmd: list[str]) -> dict:
    """Run ``cmd`` under a small wrapper that waits for it with ``os.wait4``: its own peak RSS."""
    proc = subprocess.run([sys.executable, "-c", WRAP, *cmd], capture_output=True, text=True)
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    if r["rc"] != 0:
        r["error"] = f"exit {r['rc']}"
    return r


def _grains(run: Path) -> int:
    return json.loads((run / "summary.json").read_text())["grains"]


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _disk(path: Path) -> int | None:
    """Bytes of the files under ``path`` (what a step leaves on disk)."""
    if not path.exists():
        return None
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


class Table:
    """The rows as they come (text), and again as Markdown at the end with ``--markdown``."""

    HEAD = ["row", "grains", "wall s", "target", "peak MB", "B/grain", "target", "disk MB", "load"]

    def __init__(self, markdown: bool = False):
        self.markdown, self.rows = markdown, []
        print(f"{'row':<32}{'grains':>11}{'wall s':>9}{'target':>8}{'peak MB':>9}{'B/grain':>9}"
              f"{'target':>8}{'disk MB':>9}  load", flush=True)

    def row(self, key: str, n: int, grains: int, r: dict, disk: int | None = None):
        label, t6, t7, t8, bt = TARGETS[key]
        target = {6: t6, 7: t7, 8: t8}.get(round(math.log10(n)))
        if "error" in r:
            print(f"{label:<32}{grains:>11}  error: {r['error']}", flush=True)
            self.rows.append([label, f"{grains}", f"error: {r['error']}", *[""] * 6])
            return
        peak = r.get("peak")
        per = f"{peak / grains:.0f}" if peak and grains > 1 else "-"
        mb = f"{peak / 2**20:.0f}" if peak else "-"
        dmb = f"{disk / 1e6:.0f}" if disk else "-"
        cells = [label, f"{grains}", f"{r['wall']:.2f}", f"{target or '-'}", mb, per, f"{bt or '-'}",
                 dmb, _load()]
        self.rows.append(cells)
        print(f"{label:<32}{grains:>11}{cells[2]:>9}{cells[3]:>8}{mb:>9}{per:>9}{cells[6]:>8}"
              f"{dmb:>9}  {cells[8]}", flush=True)

    def close(self):
        if self.markdown:
            print("\n| " + " | ".join(self.HEAD) + " |")
            print("| --- |" + " ---: |" * (len(self.HEAD) - 2) + " --- |")
            for cells in self.rows:
                print("| " + " | ".join(cells) + " |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", nargs="+", default=["1e6", "1e7"])
    p.add_argument("--rows", default=",".join(ROWS), help=f"comma-separated, of {list(ROWS)}")
    p.add_argument("--workdir", default=None, help="where the runs go (default: a temporary folder, removed)")
    p.add_argument("--markdown", action="store_true", help="print the table again as Markdown at the end")
    args = p.parse_args(argv)
    rows = [r for r in args.rows.split(",") if r]
    unknown = [r for r in rows if r not in ROWS]
    if unknown:
        p.error(f"--rows: unknown {unknown}; pick from {list(ROWS)}")
    work = Path(args.workdir) if args.workdir else Path(tempfile.mkdtemp(prefix="trisplit-bench-"))
    cli = _cli()
    table = Table(args.markdown)
    if "startup" in rows:
        runs = [_measure([*cli, "--version"]) for _ in range(5)]
        wall = statistics.median(r["wall"] for r in runs)
        table.row("startup", 1, 1, {"wall": wall, "peak": max(r["peak"] for r in runs)})
    for size in args.sizes:
        n = int(float(size))
        if "library" in rows:
            proc = subprocess.run([sys.executable, "-c", LIBRARY, str(n)], capture_output=True, text=True)
            if proc.returncode:
                table.row("library", n, n, {"error": (proc.stderr.strip().splitlines() or ["?"])[-1]})
            else:
                r = json.loads(proc.stdout.strip().splitlines()[-1])
                table.row("library", n, r["grains"], r)
        if "run" in rows:
            for key, extra in (("run", []), ("run-nockpt", ["--set", "output.checkpoint_seconds=0"])):
                out = work / f"{key}_{n}"
                r = _measure([*cli, "run", "--quiet", "--overwrite", "--out", str(out), *STATS,
                              "--set", f"loading.max_grains={n}", *extra])
                table.row(key, n, _grains(out) if "error" not in r else n, r, _disk(out))
                shutil.rmtree(out, ignore_errors=True)
        if "pipeline" in rows or "msh" in rows:
            out = work / f"geo_{n}"
            steps = {"run-geo": [*cli, "run", "--quiet", "--overwrite", "--out", str(out),
                                 "--set", f"loading.max_grains={n}", "--set", "loading.sigma_max=1e9"],
                     "vtu": [*cli, "export", str(out), "--format", "vtu"],
                     "png": [*cli, "export", str(out), "--format", "png"],
                     "validate": [*cli, "validate", str(out)],
                     "msh": [*cli, "export", str(out), "--format", "msh"]}
            total = {"wall": 0.0, "peak": 0}
            before = 0
            for key, cmd in steps.items():
                if key == "msh" and "msh" not in rows or key != "msh" and key != "run-geo" \
                        and "pipeline" not in rows:
                    continue
                r = _measure(cmd)
                grains = _grains(out) if (out / "summary.json").exists() else n
                after = _disk(out) or 0
                table.row(key, n, grains, r, after - before)  # what this step wrote
                before = after
                if key != "msh" and "error" not in r:
                    total["wall"] += r["wall"]
                    total["peak"] = max(total["peak"], r["peak"])
            if "pipeline" in rows:
                table.row("pipeline", n, grains, total, before)
            shutil.rmtree(out, ignore_errors=True)
        if "3d" in rows:
            out = work / f"3d_{n}"
            r = _measure([*cli, "run", "--quiet", "--overwrite", "--out", str(out),
                          "--set", "specimen.dim=3", "--set", "specimen.nx=4", "--set", "specimen.ny=4",
                          "--set", "specimen.nz=4", "--set", "loading.sigma_max=1000",
                          "--set", "loading.sampler=per-class",
                          "--set", "output.geometry=false", "--set", f"loading.max_grains={n}"])
            table.row("3d", n, _grains(out) if "error" not in r else n, r, _disk(out))
            shutil.rmtree(out, ignore_errors=True)
    table.close()
    if not args.workdir:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
