"""``trisplit sweep``: run a sweep file on Dask, or plot a sweep's table.

.. code-block:: text

    trisplit sweep SWEEP.toml [--scheduler tcp://host:8786] [--workers N] [--out DIR]
    trisplit sweep --plot DIR

With no ``--scheduler`` (and no dask ``scheduler-address`` config or
``DASK_SCHEDULER_ADDRESS``) a local cluster of one worker process per core
is started inside the process. dask is imported only when a sweep runs.

``--scheduler`` is trusted: Dask unpickles what the scheduler and workers
send (docs/guarantees.md), so connect only to a cluster you control.
"""

from __future__ import annotations

import sys
from pathlib import Path

from trisplit.cli._common import ArgumentError, as_flags

__all__ = ["add_parser", "FLAGS"]

# run_sweep()'s and plot_sweep()'s argument names -> this command's flags
FLAGS = {"address": "--scheduler", "n_workers": "--workers", "out": "--out", "directory": "--plot"}


def add_parser(sub) -> None:
    """Add ``sweep`` to an argparse subparsers object."""
    p = sub.add_parser("sweep", help="run a parameter sweep on Dask, or plot one")
    p.add_argument("sweep", nargs="?", default=None,
                   help="sweep TOML file (default: none, with --plot only plot)")
    p.add_argument("--out", default=None,
                   help="sweep directory (default ./trisplit-sweep-<sweep file name>)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler, e.g. tcp://host:8786 (default: dask config "
                        "scheduler-address, else a local cluster); trusted: Dask unpickles "
                        "what it sends, so connect only to a cluster you control")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of the local cluster (default: one per core)")
    p.add_argument("--plot", default=None, metavar="DIR",
                   help="draw the standard pictures of the sweep in DIR (default: no pictures)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary line")
    p.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args) -> int:
    """Run and/or plot; user errors raise :class:`~trisplit.errors.TrisplitError`."""
    if args.sweep is None and args.plot is None:
        raise ArgumentError("sweep: expected a sweep file or --plot DIR, got neither")
    if args.workers is not None and args.workers < 1:
        raise ArgumentError(f"--workers: expected an integer >= 1, got {args.workers}")
    if args.sweep is not None:
        from trisplit.studies.sweep import load_sweep, run_sweep

        sweep = load_sweep(args.sweep)
        out = Path(args.out) if args.out else Path(f"trisplit-sweep-{sweep.name}")
        # the bar only on a terminal; dask's own logging is left as dask configures it
        show = not args.quiet and sys.stderr.isatty()
        with as_flags(**FLAGS):
            result = run_sweep(sweep, out, address=args.scheduler, n_workers=args.workers,
                               progress=show)
        if not args.quiet:
            print(f"{result.ran} runs on {result.workers} workers in {result.wall_time:.1f} s "
                  f"({result.skipped} already in the table, {result.total} in the sweep) "
                  f"-> {result.table}")
    if args.plot is not None:
        from trisplit.plots.sweep import plot_sweep

        with as_flags(**FLAGS):
            done = plot_sweep(args.plot)
        for name, what in done.items():
            if not args.quiet:
                print(f"{name}: {what}")
    return 0
