"""``trisplit validate RUN_DIR|FILE.vtu|FILE.pvd``: one line per check.

Every frame gets the exact integer checks (O(N log N)) and shapely's second
opinion: on every grain up to 20 000 grains or with ``--full``, else on a
random sample of about ``--sample`` grains (5 000). Exit 0 when all hold, 1 when
any fails, 2 for a path or file that is not a run or an export.
"""

from __future__ import annotations

from trisplit.cli._common import ArgumentError, as_flags

__all__ = ["add_parser"]


def _cmd_validate(args) -> int:
    from trisplit.io.validate.files import validate_path

    if args.sample < 100:
        raise ArgumentError(f"--sample: expected at least 100 grains, got {args.sample}")
    with as_flags(at="--at", full="--full", sample="--sample"):
        reports = validate_path(args.path, args.at, full=args.full, sample=args.sample)
    failed = [name for name, rep in reports.items() if not rep.ok]
    names: dict[str, None] = {}
    for rep in reports.values():
        names.update(dict.fromkeys(rep.checks))
    print(f"checks ({len(names)}): " + "; ".join(names))
    for name, rep in reports.items():
        if rep.ok:
            print(f"{name}: ok ({len(rep.checks)} checks)")
        else:
            print(f"{name}: FAILED")
            for line in rep.lines():
                print(f"  {line}")
        for note in rep.notes:
            print(f"  note: {note}")
    print(f"{len(reports) - len(failed)} of {len(reports)} frame(s) valid"
          + (f"; failed: {', '.join(n.split(' ')[0] for n in failed)}" if failed else ""))
    return 1 if failed else 0


def add_parser(sub) -> None:
    """Add ``validate`` to an argparse subparsers object."""
    p = sub.add_parser("validate", help="check a run directory or an exported .vtu/.pvd")
    p.add_argument("path", help="run directory, .vtu or .pvd")
    p.add_argument("--at", default="all", metavar="SNAPSHOT|last|all",
                   help="run directories: which frames (default: all)")
    p.add_argument("--full", action="store_true",
                   help="shapely on every grain, not a random sample (minutes at 10^6 grains)")
    p.add_argument("--sample", type=int, default=5_000, metavar="GRAINS",
                   help="about this many grains for shapely's check of large frames")
    p.set_defaults(func=_cmd_validate)
