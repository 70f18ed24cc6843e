"""Benchmark: how long the commands a user types first take, from a fresh process.

Not a test: a table a user runs. Each command runs ``--repeat`` times in a
fresh subprocess (warm cache: one untimed run first, which also writes the
bytecode an installed package has, and numba's cache) and is timed by wall
clock, imports included; the table gives the best and the median, and the
load average (``os.getloadavg()``, 1 min) before each command, since another
process on the machine slows every number. The issue-24 targets are printed
beside.

    python scripts/bench_startup.py                 # 7 runs of each
    python scripts/bench_startup.py --repeat 15 --src path/to/other/src
    python scripts/bench_startup.py --no-bytecode   # keep PYTHONDONTWRITEBYTECODE: compile every time

The trisplit measured is this script's tree (``../src`` first on
``PYTHONPATH``) unless ``--src`` names another source tree.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src"

# label -> (argv after the interpreter, target wall s or None)
COMMANDS = {
    "trisplit --version": (["-m", "trisplit", "--version"], 0.15),
    "trisplit run --help": (["-m", "trisplit", "run", "--help"], 0.3),
    "trisplit export --help": (["-m", "trisplit", "export", "--help"], None),
    "trisplit run --out TMP": (["-m", "trisplit", "run", "--quiet", "--out", "{tmp}"], 1.2),
    "import trisplit; load_scene(None)": (
        ["-c", "import trisplit; trisplit.load_scene(None)"], None),
}


def _time(argv: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *argv], env=env, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="timed runs of each command")
    ap.add_argument("--src", type=Path, default=SRC, help="the trisplit source tree to time")
    ap.add_argument("--no-bytecode", action="store_true",
                    help="keep the environment's PYTHONDONTWRITEBYTECODE (default: unset it, so "
                         "the untimed run writes __pycache__ as an install would)")
    args = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(args.src.resolve()), *filter(None, [os.environ.get("PYTHONPATH")])]))
    if not args.no_bytecode:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    bytecode = "no bytecode written" if env.get("PYTHONDONTWRITEBYTECODE") else "bytecode cached"
    print(f"trisplit from {args.src.resolve()}, {args.repeat} runs each, {os.cpu_count()} cores, "
          f"{bytecode}")
    print(f"{'command':36s} {'best s':>7s} {'median s':>9s} {'target s':>9s} {'load':>5s}")
    with tempfile.TemporaryDirectory() as tmp:
        for label, (argv, target) in COMMANDS.items():
            argv = [a.format(tmp=str(Path(tmp) / "run")) for a in argv]
            _time(argv, env)  # warm the cache (and numba's)
            load = os.getloadavg()[0]
            times = [_time(argv, env) for _ in range(args.repeat)]
            goal = f"{target:9.2f}" if target is not None else f"{'':9s}"
            print(f"{label:36s} {min(times):7.3f} {statistics.median(times):9.3f} {goal} "
                  f"{load:5.2f}")


if __name__ == "__main__":
    main()
