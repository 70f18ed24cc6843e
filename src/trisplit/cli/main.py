"""Command line: ``trisplit run [SCENE.toml] [--out DIR] [--seed N] [--set k=v ...]``
``trisplit compare [SCENE.toml] [--out DIR] [--grains N] [--seeds N] [--rules a,b]``
and ``trisplit sweep`` (:mod:`trisplit.cli.sweep`),
``trisplit run --resume DIR``, ``trisplit figures RUN_DIR [--out DIR]`` and
``trisplit reproduce [--seeds N] [--out DIR] [--quick]``.

Errors a user can cause print one line on stderr and exit with status 2;
the library never prints or exits.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from trisplit.errors import TrisplitError

__all__ = ["main"]


class _ArgumentError(TrisplitError):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one clean line instead of usage + exit inside argparse
        raise _ArgumentError(message)


class _Progress:
    """A tqdm bar over the stress increments, shown only on a terminal."""

    def __init__(self, total: int, enabled: bool):
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="inc", desc="crushing", leave=True,
                            dynamic_ncols=True)

    def on_increment(self, state, row):
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(sigma=f"{row.sigma:.3g}", grains=row.grains, refresh=False)

    def on_end(self, state, reason):
        if self.bar is not None:
            self.bar.close()


def _cmd_run(args) -> int:
    from trisplit.model.run import n_increments, read_run_scene, resume_run, run_scene
    from trisplit.model.scene import load_scene

    if args.resume is not None:
        given = [name for name, v in (("SCENE", args.scene), ("--set", args.set),
                                      ("--seed", args.seed), ("--out", args.out))
                 if v is not None and v != []]
        if given:
            raise _ArgumentError(f"--resume: expected no other scene options (the run's own "
                                 f"scene.toml is used), got {', '.join(given)}")
        out = Path(args.resume)
        scene = read_run_scene(out)
        show = not args.quiet and sys.stderr.isatty()
        result = resume_run(out, (_Progress(n_increments(scene), show),))
        return _report(result, out, args.quiet)
    scene = load_scene(args.scene, args.set, args.seed)
    out = Path(args.out or "trisplit-out")
    if out.exists() and not out.is_dir():
        raise TrisplitError(f"--out {str(out)!r}: expected a directory, got a file")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".trisplit-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise TrisplitError(f"--out {str(out)!r}: expected a writable directory, got {exc.strerror}") from None
    show = not args.quiet and sys.stderr.isatty()
    result = run_scene(scene, out, (_Progress(n_increments(scene), show),))
    return _report(result, out, args.quiet)


def _report(result, out: Path, quiet: bool) -> int:
    s = result.summary()
    if not quiet:
        print(f"{s['grains']} grains after {s['increments']} increments "
              f"(sigma/sigma0 = {s['sigma']:.4g}, stop: {s['stop_reason']}); "
              f"D = {s['fractal_dimension']:.3f} over levels {s['fractal_levels'][0]}-"
              f"{s['fractal_levels'][1]}, e = {s['voids_ratio']:.4f}, U = {s['uniformity']:.3g}; "
              f"{result.wall_time:.2f} s -> {out}")
    return 0


def _cmd_compare(args) -> int:
    from trisplit.studies.compare import cli_compare

    return cli_compare(args)
def _cmd_sweep(args) -> int:
    from trisplit.cli.sweep import cmd_sweep

    return cmd_sweep(args)


def _cmd_figures(args) -> int:
    from trisplit.plots.figures import write_run_figures

    written = write_run_figures(args.run_dir, args.out)
    if not args.quiet:
        print(f"{len(written)} figure files -> {written[0].parent}")
    return 0


def _add_figures(sub) -> None:
    p = sub.add_parser("figures", help="draw Fig. 1, the Fig. 5/6 panels and Fig. 7 for a run")
    p.add_argument("run_dir", help="a run directory written by 'trisplit run'")
    p.add_argument("--out", default=None, help="where to write (default RUN_DIR/figures)")
    p.add_argument("--quiet", action="store_true", help="no summary line")
    p.set_defaults(func=_cmd_figures)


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


def _add_reproduce(sub) -> None:
    p = sub.add_parser("reproduce", help="run every case of the paper over seeds; figures and report")
    p.add_argument("--seeds", type=int, default=10, help="seeds per case (default 10)")
    p.add_argument("--out", default="trisplit-reproduction", help="output directory")
    p.add_argument("--quick", action="store_true", help="small stresses, few cases (smoke test)")
    p.add_argument("--quiet", action="store_true", help="no progress or summary line")
    p.set_defaults(func=_cmd_reproduce)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="trisplit", description="Fractal crushing of granular materials "
                     "(the GRANALOGY model, 1996).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="run a scene (default: the paper's Fig. 5 case)")
    run.add_argument("scene", nargs="?", default=None, help="scene TOML file")
    run.add_argument("--out", default=None, help="run directory (default ./trisplit-out)")
    run.add_argument("--seed", type=int, default=None, help="override the scene's seed")
    run.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                     help="override a scene key (repeatable)")
    run.add_argument("--resume", default=None, metavar="DIR",
                     help="continue the unfinished run in DIR from its last checkpoint")
    run.add_argument("--quiet", action="store_true", help="no progress bar or summary line")
    run.set_defaults(func=_cmd_run)
    cmp = sub.add_parser("compare", help="every breakage rule on one specimen: figure and table")
    cmp.add_argument("scene", nargs="?", default=None, help="base scene TOML file")
    cmp.add_argument("--out", default="trisplit-compare", help="output directory")
    cmp.add_argument("--grains", type=int, default=20000, help="matched grain count")
    cmp.add_argument("--seeds", type=int, default=3, help="seeds per rule (1..N)")
    cmp.add_argument("--rules", default=None, help="comma-separated rule names (default all)")
    cmp.add_argument("--p", action="append", default=[], metavar="RULE=P",
                     help="[breakage] p for one rule (repeatable; default: the rule's own)")
    cmp.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    cmp.add_argument("--quiet", action="store_true", help="do not print the table")
    cmp.set_defaults(func=_cmd_compare)
    from trisplit.cli.sweep import add_sweep_parser

    add_sweep_parser(sub, _cmd_sweep)
    from trisplit.cli import files as cli_files

    cli_files.add_export(sub)
    cli_files.add_validate(sub)
    _add_figures(sub)
    _add_reproduce(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        return args.func(args)
    except TrisplitError as exc:
        # one line, whatever a user's key or value held
        text = str(exc).replace("\r", "\\r").replace("\n", "\\n")
        print(f"trisplit: error: {text}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help prints and asks argparse to exit
        return exc.code if isinstance(exc.code, int) else 0
    except OSError as exc:  # a path the checks above could not foresee (disk full, ...)
        where = f" {str(exc.filename)!r}" if exc.filename else ""
        print(f"trisplit: error: file{where}: expected a readable and writable path, "
              f"got {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("trisplit: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
