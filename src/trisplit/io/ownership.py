"""One run per run directory: detecting another run's files, replacing them, a lock.

A run directory reused for a second run used to keep the first run's
``snapshots/``, ``grains.npz``, ``export/`` and ``figures/``, so readers
mixed two runs. The rules now are:

* a new run refuses a directory that holds files of a run
  (:func:`run_files`) unless asked to overwrite it; overwriting removes
  exactly what a run writes (:func:`clear_run`: the files named in
  :class:`~trisplit.io.rundir.RunDir`, ``snapshots/*.npz``, ``figures/`` and
  ``export/``) and leaves any other file alone;
* a run holds an exclusive lock (:func:`lock`, ``flock`` on
  ``.trisplit.lock``) while it writes, so two runs started at once into one
  directory cannot mix their files; the kernel drops the lock when the
  process dies, even by SIGKILL;
* files carry the run id (:func:`trisplit.model.run.run_id`, a digest of the
  scene) and readers check it against ``scene.toml``
  (:meth:`RunDir.check_run_id`).
"""

from __future__ import annotations

import fcntl
import os
import shutil
from contextlib import contextmanager
from pathlib import Path

from trisplit.errors import RunDirError

__all__ = ["LOCK", "RUN_FILES", "RUN_DIRS", "run_files", "clear_run", "lock"]

LOCK = ".trisplit.lock"
RUN_FILES = ("scene.toml", "summary.json", "series.csv", "levels.csv", "distributions.csv",
             "fits.csv", "grains.npz", "timing.json", "checkpoint.npz", "stopped.json",  # (trisplit <= 0.4)
             "initial_grading.csv", "breakage.csv", "species.csv")
RUN_DIRS = ("figures", "export", "checkpoint")  # checkpoint/: io.checkpoint_store


def run_files(path: Path) -> list[str]:
    """The names in ``path`` that a run wrote (empty: no run there)."""
    found = [n for n in RUN_FILES if os.path.lexists(path / n)]
    snaps = path / "snapshots"
    if snaps.is_dir() and not snaps.is_symlink() and any(snaps.glob("*.npz")):
        found.append("snapshots/")
    found += [f"{n}/" for n in RUN_DIRS if os.path.lexists(path / n)]
    return found


def clear_run(path: Path) -> None:
    """Remove what a run wrote into ``path`` (nothing else; symlinks unlinked, not followed)."""
    for name in RUN_FILES:
        (path / name).unlink(missing_ok=True)
    snaps = path / "snapshots"
    if snaps.is_symlink():
        snaps.unlink()
    elif snaps.is_dir():
        for p in [*snaps.glob("*.npz"), *snaps.glob(".*.tmp")]:
            p.unlink()
    for name in RUN_DIRS:
        p = path / name
        if p.is_symlink() or p.is_file():
            p.unlink()
        elif p.is_dir():
            shutil.rmtree(p)


@contextmanager
def lock(path: Path):
    """Hold the run directory's lock; refuse at once if another process holds it.

    A run directory whose ``snapshots/``, ``figures/`` or ``export/`` is a
    symbolic link is refused too (:func:`trisplit.io.files.check_no_link`):
    a run writes into them, and must not follow a link out of its directory.
    """
    from trisplit.io.files import check_no_link

    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    fd = os.open(path / LOCK, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunDirError(f"{str(path)!r}: expected a run directory no other run is "
                              f"writing into, got one locked by another trisplit process "
                              f"({LOCK})") from None
        for name in ("snapshots", *RUN_DIRS):
            check_no_link(path / name)
        yield
    finally:
        os.close(fd)
