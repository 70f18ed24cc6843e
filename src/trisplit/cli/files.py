"""Command line for files made from a run: ``trisplit export`` and ``trisplit validate``.

``export RUN_DIR --format vtu|glb|ply|stl|svg|dxf|png|image-svg [--at SNAPSHOT|last|all]
[--roi x0,y0,x1,y1] [--color size|coordination|birth] [--out PATH]`` prints the
files written. ``validate RUN_DIR|FILE.vtu|FILE.pvd`` prints one line per
check and exits 0 when all hold, 1 when any fails (2 for a bad path).
"""

from __future__ import annotations

import time

__all__ = ["add_export", "add_validate"]


def _cmd_export(args) -> int:
    from trisplit.io.export import export

    t0 = time.perf_counter()
    paths = export(args.run_dir, args.format, args.at, args.roi, args.color, args.out,
                   flat=args.flat, width=args.width)
    if not args.quiet:
        for p in paths:
            print(p)
        print(f"{len(paths)} file(s), {sum(p.stat().st_size for p in paths) / 1e6:.3g} MB, "
              f"{time.perf_counter() - t0:.2f} s")
    return 0


def _cmd_validate(args) -> int:
    from trisplit.io.validate.files import validate_path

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


def add_export(sub) -> None:
    """Add the ``export`` subcommand to an argparse subparsers object."""
    from trisplit.io.export import COLORS, formats

    p = sub.add_parser("export", help="write meshes or images of a run (VTU/PVD, GLB, PNG, ...)")
    p.add_argument("run_dir", help="run directory written by `trisplit run`")
    p.add_argument("--format", default=None, choices=list(formats()),
                   help="output format (default: from --out's extension)")
    p.add_argument("--at", default=None, metavar="SNAPSHOT|last|all",
                   help="snapshot label, last (final state) or all; default: all for vtu, else last")
    p.add_argument("--roi", default=None, metavar="x0,y0,x1,y1",
                   help="only grains meeting this rectangle (mm)")
    p.add_argument("--color", default="size", choices=list(COLORS), help="colour images and meshes by")
    p.add_argument("--out", default=None, help="output path (default RUN_DIR/export/crushing.<ext>)")
    p.add_argument("--flat", action="store_true", help="meshes: flat triangles, not prisms")
    p.add_argument("--width", type=int, default=1600, help="image width in pixels (default 1600)")
    p.add_argument("--quiet", action="store_true", help="print nothing")
    p.set_defaults(func=_cmd_export)


def add_validate(sub) -> None:
    """Add the ``validate`` subcommand to an argparse subparsers object."""
    p = sub.add_parser("validate", help="check a run directory or an exported .vtu/.pvd")
    p.add_argument("path", help="run directory, .vtu or .pvd")
    p.add_argument("--at", default="all", metavar="SNAPSHOT|last|all",
                   help="run directories: which frames (default all)")
    p.set_defaults(func=_cmd_validate)
