"""``trisplit run [SCENE] [--out DIR] [--seed N] [--set k=v ...] [--resume DIR [--max-memory-gb GB]]``."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from trisplit.cli._common import ArgumentError, Progress, as_flags
from trisplit.errors import RunDirError, SceneError, TrisplitError
from trisplit.model.scene_files import BUILTIN_SCENES

__all__ = ["add_parser"]

_KEYS = "(the scene keys, rendered when --help is shown)"


class _KeysHelp(argparse.RawDescriptionHelpFormatter):
    """Render the scene key list into the epilog only when help is printed.

    Importing the scene schema costs the numba import.
    """

    def add_text(self, text):
        if text is _KEYS:
            from trisplit.model.scene_doc import keys_listing

            text = keys_listing()
        super().add_text(text)


def _overrides(items: list[str]) -> dict:
    """``--set`` items as scene overrides; the library's ``set '...'`` becomes ``--set '...'``."""
    from trisplit.model.scene import parse_set

    try:
        return parse_set(items)
    except SceneError as exc:
        raise ArgumentError(f"--{exc}") from None


def _cmd_run(args) -> int:
    """``trisplit run``; a signal on the way is one line, exit 128 + signal (:mod:`trisplit.io.interrupt`)."""
    import signal
    import threading

    from trisplit.io.interrupt import RunInterrupted

    def term(signum, frame):  # SIGTERM outside the increments: as Ctrl-C there
        raise RunInterrupted(signum, "")

    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGTERM, term) if main else None
    signum = signal.SIGINT
    try:
        return _run(args)
    except RunInterrupted as exc:
        if exc.message:
            print(exc.message, file=sys.stderr)
            return exc.exit_code
        signum = exc.signum
    except KeyboardInterrupt:
        pass
    finally:
        if main:
            signal.signal(signal.SIGTERM, old)
    out = Path(args.resume or args.out or "trisplit-out")
    if _has_checkpoint(out):
        print(f"trisplit: interrupted: no new checkpoint written; the last one is kept: continue with: "
              f"trisplit run --resume {str(out)!r}", file=sys.stderr)
    else:
        print(f"trisplit: interrupted: no checkpoint could be written (none yet); trisplit run "
              f"--resume {str(out)!r} starts over", file=sys.stderr)
    return 128 + int(signum)


def _has_checkpoint(out: Path) -> bool:
    from trisplit.io.rundir import RunDir

    return RunDir(out).has_checkpoint()


def _run(args) -> int:
    # the summary line says it once (VoidsRatioWarning); not twice
    warnings.filterwarnings("ignore", message="voids ratio below 0")
    from trisplit.engine.memory import Budget
    from trisplit.io.runner import read_run_scene, resume_run, run_scene
    from trisplit.model.scene import load_scene

    if args.resume is not None:
        given = [name for name, v in (("SCENE", args.scene), ("--set", args.set),
                                      ("--seed", args.seed), ("--out", args.out),
                                      ("--overwrite", args.overwrite or None))
                 if v is not None and v != []]
        if given:
            raise ArgumentError(f"--resume: expected no other scene options (the run's own "
                                 f"scene.toml is used), got {', '.join(given)}")
        out = Path(args.resume)
        if args.max_memory_gb is not None:
            Budget(args.max_memory_gb, source="--max-memory-gb")  # a bad value, before anything
        with as_flags(resume="--resume"):
            scene = read_run_scene(out)
            show = not args.quiet and sys.stderr.isatty()
            if show and _has_checkpoint(out):
                print(f"resuming {out}: checking the checkpoint first (its exact geometry and "
                      f"every contact; a while for big runs)", file=sys.stderr)
            elif not _has_checkpoint(out) and not (out / "summary.json").is_file() \
                    and not (out / "checkpoint.npz").exists():
                print(f"trisplit: resume {str(out)!r}: no checkpoint, so the run starts over from "
                      f"increment 1 (the same files as a run from the start)", file=sys.stderr)
            result = resume_run(out, (_progress(scene, show),), args.max_memory_gb)
        return _report(result, out, args.quiet)
    if args.max_memory_gb is not None:
        raise ArgumentError("--max-memory-gb: expected --resume DIR with it (a new run's cap is "
                            "the scene's: --set output.max_memory_gb=GB)")
    if args.out is not None and not args.out.strip():
        raise ArgumentError("--out: expected a directory, got an empty name")
    scene = load_scene(args.scene, _overrides(args.set), args.seed)
    Budget(scene.output.max_memory_gb)  # TRISPLIT_MAX_MEMORY_GB read before --out is made
    out = Path(args.out or "trisplit-out")
    if out.exists() and not out.is_dir():
        raise TrisplitError(f"--out {str(out)!r}: expected a directory, got a file")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".trisplit-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise TrisplitError(f"--out {str(out)!r}: expected a writable directory, "
                            f"got {exc.strerror}") from None
    overwrite = _may_replace(out, args.overwrite, args.quiet)
    show = not args.quiet and sys.stderr.isatty()
    with as_flags(out="--out"):
        result = run_scene(scene, out, (_progress(scene, show),), overwrite)
    return _report(result, out, args.quiet)


def _progress(scene, show: bool) -> Progress:
    """The bar of a run: by grains when ``max_grains`` stops it, else by increments."""
    from trisplit.model.run import n_increments

    return Progress(n_increments(scene), show, scene.loading.max_grains)


def _may_replace(out: Path, overwrite: bool, quiet: bool) -> bool:
    """Whether ``trisplit run`` may replace the run already in ``out``.

    As in 0.1, running again into a directory replaces the run there (its
    files are removed first, so none of them can pass for the new run's;
    a note says so). Only an unfinished run, one ``--resume`` could still
    continue (a checkpoint and no summary), is kept unless ``--overwrite``.
    """
    from trisplit.io.ownership import run_files
    from trisplit.io.rundir import RunDir

    held = run_files(out)
    if not held or overwrite:
        return overwrite
    d = RunDir(out)
    if (d.has_checkpoint() or (out / "checkpoint.npz").is_file()) and not d.summary.is_file():
        raise RunDirError(f"--out {str(out)!r}: expected a new or finished run directory, got an "
                          f"unfinished run that --resume can continue (a checkpoint); "
                          f"--overwrite replaces it")
    if not quiet:
        def what(name: str) -> str:  # a folder with the number of files it holds
            if not name.endswith("/"):
                return name
            n = sum(1 for p in (out / name).rglob("*") if p.is_file())
            return f"{name} ({n} file{'s' * (n != 1)})"

        print(f"trisplit: replacing the run in {str(out)!r}: removing {', '.join(map(what, held))} "
              f"first (--out another directory to keep them)", file=sys.stderr)
    return True


def _report(result, out: Path, quiet: bool) -> int:
    s = result.summary
    if s.get("voids_ratio_negative_from") is not None:
        print(f"trisplit: warning: voids ratio e < 0 from increment "
              f"{s['voids_ratio_negative_from']} (eq. 24 has no floor; summary.json "
              f"voids_ratio_negative_from)", file=sys.stderr)
    if not quiet:
        print(f"{s['grains']} grains after {s['increments']} increments "
              f"(sigma/sigma0 = {s['sigma']:.4g}, stop: {s['stop_reason']}); "
              f"D = {s['fractal_dimension']:.3f} over levels {s['fractal_levels'][0]}-"
              f"{s['fractal_levels'][1]}, e = {s['voids_ratio']:.4f}, U = {s['uniformity']:.3g}; "
              f"{result.wall_time:.2f} s loading + {result.write_time:.2f} s writing -> {out}")
    return 0


def add_parser(sub) -> None:
    """Add ``run`` to an argparse subparsers object."""
    p = sub.add_parser("run", help="run a scene (default: the paper's Fig. 5 case)",
                       epilog=_KEYS, formatter_class=_KeysHelp)
    p.add_argument("scene", nargs="?", default=None,
                   help=f"scene TOML file, or a built-in scene: {', '.join(BUILTIN_SCENES)} "
                        f"(default {BUILTIN_SCENES[0]}); a file wins over a built-in name")
    p.add_argument("--out", default=None, help="run directory (default ./trisplit-out)")
    p.add_argument("--seed", type=int, default=None, help="override the scene's seed")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                     help="override a scene key (repeatable)")
    p.add_argument("--resume", default=None, metavar="DIR",
                     help="continue the unfinished run in DIR from its last checkpoint")
    p.add_argument("--max-memory-gb", type=float, default=None, metavar="GB",
                     help="with --resume: cap the resumed run's memory at GB instead of the "
                          "scene's [output] max_memory_gb (to go on past a memory stop; the "
                          "scene and its files are unchanged)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace even an unfinished run in --out (one --resume could continue); "
                        "a finished run there is always replaced, its files removed first")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary line")
    p.set_defaults(func=_cmd_run)
