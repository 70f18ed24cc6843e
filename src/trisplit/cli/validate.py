"""``trisplit validate RUN_DIR|FILE.vtu|FILE.pvd``: one line per check.

Exit 0 when all hold, 1 when any fails (2 for a bad path).
"""

from __future__ import annotations

from trisplit.cli._common import as_flags

__all__ = ["add_parser"]


def _cmd_validate(args) -> int:
    from trisplit.io.validate.files import validate_path

    with as_flags(at="--at"):
        reports = validate_path(args.path, args.at)
    failed = [name for name, rep in reports.items() if not rep.ok]
    first = next(iter(reports.values()))
    print("checks: " + "; ".join(first.checks))
    for name, rep in reports.items():
        if rep.ok:
            print(f"{name}: ok ({len(rep.checks)} checks)")
            continue
        print(f"{name}: FAILED")
        for line in rep.lines():
            print(f"  {line}")
    print(f"{len(reports) - len(failed)} of {len(reports)} frame(s) valid"
          + (f"; failed: {', '.join(n.split(' ')[0] for n in failed)}" if failed else ""))
    return 1 if failed else 0


def add_parser(sub) -> None:
    """Add ``validate`` to an argparse subparsers object."""
    p = sub.add_parser("validate", help="check a run directory or an exported .vtu/.pvd")
    p.add_argument("path", help="run directory, .vtu or .pvd")
    p.add_argument("--at", default="all", metavar="SNAPSHOT|last|all",
                   help="run directories: which frames (default: all)")
    p.set_defaults(func=_cmd_validate)
