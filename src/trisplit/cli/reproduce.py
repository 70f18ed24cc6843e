"""``trisplit reproduce [--seeds N] [--out DIR] [--quick]``: the paper's claims over seeds."""

from __future__ import annotations

import sys
from pathlib import Path

from trisplit.errors import TrisplitError

__all__ = ["add_parser"]


def _cmd_reproduce(args) -> int:
    from trisplit.studies.reproduce import reproduce

    if args.seeds < 2:
        raise TrisplitError(f"--seeds: expected an integer >= 2 (error bars need two), got {args.seeds}")
    show = not args.quiet and sys.stderr.isatty()
    done = [0]

    def progress(case, seed):
        done[0] += 1
        if show:
            print(f"\r{done[0]} runs ({case}, seed {seed})", end="", file=sys.stderr, flush=True)

    report = reproduce(args.out, args.seeds, args.quick, progress)
    if show:
        print(file=sys.stderr)
    if not args.quiet:
        agree = sum(r[-1].startswith("yes") for r in report["rows"])
        print(f"{agree}/{len(report['rows'])} claims agree; {done[0]} runs in "
              f"{report['wall_time_s']:.0f} s -> {Path(args.out) / 'reproduction.md'}")
    return 0


def add_parser(sub) -> None:
    """Add ``reproduce`` to an argparse subparsers object."""
    p = sub.add_parser("reproduce", help="run every case of the paper over seeds; figures and report")
    p.add_argument("--seeds", type=int, default=10, help="seeds per case (default 10)")
    p.add_argument("--out", default="trisplit-reproduction", help="output directory")
    p.add_argument("--quick", action="store_true", help="small stresses, few cases (smoke test)")
    p.add_argument("--quiet", action="store_true", help="no progress or summary line")
    p.set_defaults(func=_cmd_reproduce)
