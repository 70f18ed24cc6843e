"""``trisplit figures RUN_DIR [--out DIR]``: the paper's figures for a run."""

from __future__ import annotations

from trisplit.cli._common import as_flags

__all__ = ["add_parser"]


def _cmd_figures(args) -> int:
    from trisplit.plots.figures import FIGURES, skipped_figures, write_run_figures

    with as_flags(out="--out"):
        written = write_run_figures(args.run_dir, args.out)
    if not args.quiet:
        stems = list(dict.fromkeys(p.stem for p in written))
        print(f"{len(written)} figure files ({', '.join(stems)}) -> {written[0].parent}")
        for stem, why in skipped_figures(args.run_dir).items():
            print(f"skipped {stem} ({FIGURES[stem]}): {why}")
    return 0


def add_parser(sub) -> None:
    """Add ``figures`` to an argparse subparsers object."""
    p = sub.add_parser("figures", help="draw Fig. 1, the Fig. 5/6 panels and Fig. 7 for a run")
    p.add_argument("run_dir", help="a run directory written by 'trisplit run'")
    p.add_argument("--out", default=None, help="where to write (default: RUN_DIR/figures)")
    p.add_argument("--quiet", action="store_true", help="no summary line")
    p.set_defaults(func=_cmd_figures)
