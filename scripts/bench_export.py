"""Benchmark: export and validation times and file sizes at 10^4, 10^5, 10^6 grains.

Not a test. Runs ``trisplit run`` with a grain cap (no snapshot geometry),
then times ``trisplit.io.export.export`` for each format on the final state and
``trisplit.io.validate.files.validate_path`` on the run directory and on the VTU.

    python scripts/bench_export.py [--sizes 1e4,1e5,1e6] [--formats vtu,png,...]
                                   [--validate-max 2e5] [--workdir DIR]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from trisplit.cli.main import main as trisplit
from trisplit.io.export import export, formats
from trisplit.io.validate.files import validate_path


def _run(workdir: Path, n: int) -> Path:
    out = workdir / f"run_{n}"
    if not (out / "summary.json").exists():
        assert trisplit(["run", "--out", str(out), "--quiet", "--set", f"loading.max_grains={n}",
                         "--set", "loading.sigma_max=100", "--set", "output.geometry=false"]) == 0
    return out


def _mb(paths) -> float:
    return sum(Path(p).stat().st_size for p in paths) / 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1e4,1e5,1e6")
    ap.add_argument("--formats", default=",".join(formats()))
    ap.add_argument("--validate-max", type=float, default=2e5,
                    help="skip validation above this many grains (shapely is the slow part)")
    ap.add_argument("--workdir", default=None)
    args = ap.parse_args()
    workdir = Path(args.workdir or tempfile.mkdtemp(prefix="trisplit-bench-"))
    rows = []
    print(f"{'what':<16}{'grains':>10}{'seconds':>10}{'MB':>10}", flush=True)
    for n in (int(float(s)) for s in args.sizes.split(",")):
        run = _run(workdir, n)
        grains = json.loads((run / "summary.json").read_text())["grains"]
        for fmt in args.formats.split(","):
            t0 = time.perf_counter()
            target = workdir / f"out_{n}" / f"g.{formats()[fmt].extensions[0][1:]}"
            paths = export(run, fmt, at="last", out=target)
            dt = time.perf_counter() - t0
            rows.append((fmt, grains, dt, _mb(paths)))
            print(f"{fmt:<16}{grains:>10}{dt:>10.2f}{rows[-1][3]:>10.2f}", flush=True)
        if grains <= args.validate_max:
            for what, target in (("validate run", run), ("validate vtu", workdir / f"out_{n}" / "g.vtu")):
                if what == "validate vtu" and not Path(target).exists():
                    continue
                t0 = time.perf_counter()
                reports = validate_path(target, "last")
                dt = time.perf_counter() - t0
                ok = all(r.ok for r in reports.values())
                rows.append((what, grains, dt, 0.0))
                print(f"{what:<16}{grains:>10}{dt:>10.2f}{'ok' if ok else 'FAIL':>10}", flush=True)
    print(f"\nworkdir: {workdir}")


if __name__ == "__main__":
    main()
