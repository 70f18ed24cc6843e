"""Benchmark: what users do with a run afterwards, at 10^6 and 10^7 grains.

Not a test: a table a user runs. Makes the final state of the paper's scene
(m = 5, a = 5, 5 x 5 squares) at each grain count with ``trisplit run --set
loading.max_grains=N --set loading.sigma_max=1e9 --set output.geometry=false``
(as ``scripts/bench_engine.py`` does), then times each step in a fresh
subprocess, so its peak resident memory is its own. Bytes per grain are
(peak RSS - RSS after imports) / grains; cpu s is the step's user + system
time, reading the run included, imports not (a fairer number than wall
time on a loaded machine; threads can make it exceed wall time). The issue-12
targets and the times measured before it (issue 4's benchmark, 10^6 grains)
are printed beside.

    python scripts/bench_export.py                          # 1e6 and 1e7
    python scripts/bench_export.py --sizes 1e6 --steps validate,vtu,png --profile

``--profile`` adds the three functions with the most own time per step.
Set TRISPLIT_MAX_MEMORY_GB to guard the runs' memory.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

# step -> (what it runs, largest size it is timed at, target s at 1e6, at 1e7, before s at 1e6)
STEPS = {
    "validate": ("trisplit validate RUN (default checks)", 1e7, 5, 60, 300),
    "validate-vtu": ("trisplit validate FILE.vtu", 1e7, 5, 60, None),
    "vtu": ("export vtu (+ pvd)", 1e7, 3, 30, 7.4),
    "png": ("export png, 1600 px, size", 1e7, 2, 10, None),
    "svg": ("export svg outlines", 1e6, 10, None, 240),
    "dxf": ("export dxf outlines", 1e6, 10, None, 240),
    "glb": ("export glb prisms", 1e6, 10, None, 12),
    "ply": ("export ply prisms", 1e6, 10, None, None),
    "stl": ("export stl prisms", 1e6, 10, None, 21),
    "conforming": ("export vtu --conforming", 1e7, None, None, None),
    "msh": ("export msh (Gmsh, conforming)", 1e6, None, None, None),
}

CHILD = r"""
import cProfile, io, json, pstats, resource, sys, time
from pathlib import Path
import trisplit.io.export, trisplit.io.validate.files, trisplit.io.export.raster  # imports first
from trisplit.io.export import export
from trisplit.io.validate.files import validate_path
def rss():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) * 1024
step, run, work, profile = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3]), sys.argv[4] == "1"
if step == "png":  # load the compiled rasteriser first (numba caches it on disk)
    import numpy as np
    from trisplit.io.export.raster import rasterize
    rasterize(np.zeros((1, 3, 2), np.int64), np.zeros((1, 3)), (0, 0, 1, 1), 4, 4, (1, 1),
              index=np.zeros(1, np.int32), S=0)
base = rss()
ru0 = resource.getrusage(resource.RUSAGE_SELF)
def go():
    if step == "validate":
        return validate_path(run, "last"), []
    if step == "validate-vtu":
        return validate_path(work / "g.vtu"), []
    if step == "conforming":
        return None, export(run, "vtu", at="last", out=work / "c.vtu", conforming=True)
    ext = {"vtu": "vtu"}.get(step, step)
    return None, export(run, step, at="last", out=work / f"g.{ext}")
prof = cProfile.Profile() if profile else None
t = time.perf_counter()
if prof: prof.enable()
reports, paths = go()
if prof: prof.disable()
wall = time.perf_counter() - t
ru = resource.getrusage(resource.RUSAGE_SELF)
peak, cpu = ru.ru_maxrss * 1024, ru.ru_utime + ru.ru_stime - ru0.ru_utime - ru0.ru_stime
top = []
if prof:
    st = pstats.Stats(prof, stream=io.StringIO()).sort_stats("tottime")
    for (fn, line, name), (cc, nc, tt, ct, callers) in sorted(st.stats.items(), key=lambda kv: -kv[1][2])[:3]:
        top.append(f"{Path(fn).name}:{name} {tt:.2f}s")
ok = None if reports is None else all(r.ok for r in reports.values())
print(json.dumps({"wall": wall, "cpu": cpu, "peak": peak, "base": base, "ok": ok,
                  "bytes": sum(Path(p).stat().st_size for p in paths), "top": top}))
"""


def _make_run(workdir: Path, n: int) -> Path:
    out = workdir / f"run_{n}"
    if not (out / "summary.json").exists():
        subprocess.run([sys.executable, "-m", "trisplit.cli.main", "run", "--out", str(out), "--quiet",
                        "--set", f"loading.max_grains={n}", "--set", "loading.sigma_max=1e9",
                        "--set", "output.geometry=false"], check=True)
    return out


def _child(step: str, run: Path, work: Path, profile: bool) -> dict:
    proc = subprocess.run([sys.executable, "-c", CHILD, step, str(run), str(work), "1" if profile else "0"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        return {"error": (proc.stderr.strip().splitlines() or ["?"])[-1]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", nargs="*", default=["1e6", "1e7"])
    p.add_argument("--steps", default=",".join(STEPS), help=f"comma-separated, of {list(STEPS)}")
    p.add_argument("--workdir", default=None, help="keeps the runs between calls")
    p.add_argument("--profile", action="store_true", help="top three functions by own time per step")
    args = p.parse_args(argv)
    workdir = Path(args.workdir or tempfile.mkdtemp(prefix="trisplit-bench-export-"))
    steps = [s for s in args.steps.split(",") if s]
    unknown = [s for s in steps if s not in STEPS]
    if unknown:
        p.error(f"--steps: unknown {unknown}; pick from {list(STEPS)}")
    print(f"{'step':<34}{'grains':>10}{'wall s':>8}{'cpu s':>8}{'target':>8}{'before':>8}{'MB out':>9}"
          f"{'peak MB':>9}{'B/grain':>9}  ok    load", flush=True)
    for size in args.sizes:
        n = int(float(size))
        run = _make_run(workdir, n)
        grains = json.loads((run / "summary.json").read_text())["grains"]
        work = workdir / f"out_{n}"
        work.mkdir(exist_ok=True)
        if "validate-vtu" in steps:  # it reads the vtu step's file
            steps = [s for s in steps if s not in ("vtu", "validate-vtu")] + ["vtu", "validate-vtu"]
        for step in steps:
            what, largest, t6, t7, before = STEPS[step]
            if n > largest * 1.5:
                continue
            r = _child(step, run, work, args.profile)
            target = t6 if n < 5e6 else t7
            if "error" in r:
                print(f"{what:<34}{grains:>10}  error: {r['error']}", flush=True)
                continue
            per = (r["peak"] - r["base"]) / grains
            print(f"{what:<34}{grains:>10}{r['wall']:>8.2f}{r['cpu']:>8.2f}{target or '-':>8}"
                  f"{(before if n < 5e6 and before else '-'):>8}{r['bytes'] / 1e6:>9.1f}"
                  f"{r['peak'] / 2**20:>9.0f}{per:>9.0f}  "
                  f"{'-' if r['ok'] is None else r['ok']!s:<5} {_load()}",
                  flush=True)
            if r["top"]:
                print(f"{'':<4}profile: " + "; ".join(r["top"]), flush=True)
    print(f"\nworkdir: {workdir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
