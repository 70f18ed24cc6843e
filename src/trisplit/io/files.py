"""Writing run directories: atomic, deterministic files.

Every file is written to a temporary name in the same directory and renamed
into place, so a crash never leaves a truncated file under a final name.
``summary.json`` is written last: a run directory without it is unfinished.
Files hold no clock times or host names, so the same scene and seed give the
same bytes (wall time goes to ``timing.json``).
"""

from __future__ import annotations

import csv
import io
import json
import os
import stat
import struct
import tempfile
import zipfile
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

import numpy as np

__all__ = ["atomic_stream", "atomic_write", "write_json", "write_csv", "write_npz", "read_npz", "read_text",
           "read_bytes", "open_checked", "guard_bytes", "check_regular", "read_table",
           "check_no_link", "make_dir"]



def _file_mode() -> int:
    """Permissions an ordinary ``open(..., "w")`` would give (mkstemp gives 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


# a run directory is known by its scene.toml (written first by every run)
_RUN_MARK = "scene.toml"


def check_no_link(directory: str | Path) -> None:
    """Refuse to write into ``directory`` through a symbolic link out of a run directory.

    Below a run directory (a folder holding ``scene.toml``, the path taken as
    written, not resolved) every folder down to ``directory`` (``export/``,
    ``figures/``, ``snapshots/``, ``figures/sections/``, ...) must be a real
    folder, not a link, so a run directory received from someone else cannot
    lead a write to a file of the user's. A file that is itself a link is
    replaced, not followed (:func:`atomic_write` renames over it). Outside a
    run directory nothing is checked: a path the user gives is theirs.

    Raises
    ------
    trisplit.errors.RunDirError
        Naming the link and where it leads.
    """
    d = Path(os.path.abspath(directory))
    chain = [d, *d.parents]
    links = [i for i, folder in enumerate(chain) if os.path.islink(folder)]
    if not links:
        return
    for i in range(links[0] + 1, len(chain)):
        if os.path.isfile(chain[i] / _RUN_MARK):  # a run directory above the first link
            below = chain[links[0]]
            from trisplit.errors import RunDirError

            raise RunDirError(f"{str(below)!r}: expected a folder of the run directory "
                              f"{str(chain[i])!r}, got a symbolic link (to "
                              f"{os.readlink(below)!r}); trisplit does not write through links "
                              f"out of a run directory: remove the link, or write elsewhere")


def make_dir(directory: str | Path) -> Path:
    """``mkdir -p directory`` after :func:`check_no_link`."""
    directory = Path(directory)
    check_no_link(directory)
    directory.mkdir(parents=True, exist_ok=True)
    return directory


@contextmanager
def atomic_stream(path: str | Path) -> Iterator[BinaryIO]:
    """Yield a binary file that replaces ``path`` when the block ends without error.

    Written to a temporary file beside ``path``, flushed, ``fsync``-ed and
    renamed over it (``os.replace``): ``path`` holds its old content or the
    complete new one, never a part; on an error the temporary file goes. The
    large writers (state files, VTU, SVG, msh at 10^7 grains) stream through it.
    A write into a run directory never follows a link out of it
    (:func:`check_no_link`).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.txt"
    >>> with atomic_stream(p) as fh:
    ...     _ = fh.write(b"a"); _ = fh.write(b"b")
    >>> p.read_bytes()
    b'ab'
    """
    path = Path(path)
    make_dir(path.parent)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        if hasattr(os, "fchmod"):  # POSIX; Windows has no modes to set
            os.fchmod(fd, _file_mode())
        with os.fdopen(fd, "wb", buffering=1 << 20) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_stream`)."""
    with atomic_stream(path) as fh:
        fh.write(data)
    return Path(path)


def _strict(obj):
    """NaN and infinities become ``null``: strict JSON readers reject them."""
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_strict(v) for v in obj]
    return obj


def write_json(path, obj) -> Path:
    """Strict JSON (``null`` for an undefined number, e.g. D with too few levels)."""
    text = json.dumps(_strict(obj), indent=2, sort_keys=True, allow_nan=False)
    return atomic_write(path, (text + "\n").encode())


def write_csv(path, header: list[str], rows) -> Path:
    """A CSV with ``header``; floats as ``repr`` (round-trip exact), atomically."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([repr(float(v)) if isinstance(v, (float, np.floating)) else v for v in row])
    return atomic_write(path, buf.getvalue().encode())


def write_npz(path, arrays: dict[str, np.ndarray], compress: bool = True) -> Path:
    """An ``.npz`` that :func:`numpy.load` reads, deflated on every core, streamed, atomically.

    :func:`trisplit.io.npz.write_members`: libdeflate level
    :data:`~trisplit.io.npz.LEVEL`, members on threads, fixed timestamps;
    ``compress=False`` stores the arrays.
    """
    from trisplit.io.npz import write_members

    with atomic_stream(path) as fh:
        write_members(fh, arrays, compress)
    return Path(path)


def _inside(path: Path) -> None:
    """Refuse a symbolic link that leads out of its own folder (a run directory's file)."""
    if os.path.islink(path):
        folder = os.path.realpath(path.parent)
        target = os.path.realpath(path)
        if os.path.commonpath([folder, target]) != folder:
            raise ValueError(f"expected a file of its folder, got a symbolic link out of it "
                             f"(to {os.readlink(path)!r})")


def open_checked(path, max_bytes: int | None = None, inside: bool = False):
    """``path`` opened for reading, checked before a byte is read: the one way files are opened.

    The file must be a regular file (not ``/dev/zero``, a FIFO, a socket or a
    directory: it is opened without blocking and checked on its descriptor,
    so a FIFO never hangs) and at most ``max_bytes`` long; with ``inside``
    (a file of a run directory) not a symbolic link out of its folder either.
    Returns ``(file, size)``; the caller closes it.

    Raises
    ------
    OSError
        Missing or unreadable (the caller names the file).
    ValueError
        Not a regular file, a link out of its folder, or larger than ``max_bytes``.
    """
    path = Path(path)
    if inside:
        _inside(path)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    fd = os.open(path, flags)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise ValueError("expected a regular file, got a device, FIFO, socket or directory")
        if max_bytes is not None and st.st_size > max_bytes:
            raise ValueError(f"expected at most {max_bytes} bytes, got {st.st_size}")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb"), st.st_size
    except BaseException:
        os.close(fd)
        raise


def check_regular(path, max_bytes: int | None = None, inside: bool = False) -> int:
    """The size of ``path``, which must be a regular file of at most ``max_bytes``.

    As :func:`open_checked`, without keeping the file open.
    """
    fh, size = open_checked(path, max_bytes, inside)
    fh.close()
    return size


def read_bytes(path, max_bytes: int = 64 << 20, inside: bool = False) -> bytes:
    """The bytes of a regular file of at most ``max_bytes`` (:func:`open_checked`)."""
    fh, _ = open_checked(path, max_bytes, inside)
    with fh:
        data = fh.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise ValueError(f"expected at most {max_bytes} bytes, got more")
    return data


def read_text(path, max_bytes: int = 64 << 20, inside: bool = False) -> str:
    """A regular UTF-8 text file of at most ``max_bytes`` (64 MiB by default)."""
    return read_bytes(path, max_bytes, inside).decode("utf-8")


# a reader's bound is never below this: files this small are no threat to memory, and a
# tiny cap (set to stop a run early) must not make a run's own small files unreadable
_GUARD_FLOOR = 64 << 20


def guard_bytes() -> int | None:
    """The bytes the memory guard allows now (:class:`trisplit.engine.memory.Budget`): a reader's bound.

    ``TRISPLIT_MAX_MEMORY_GB`` if set, else ``MemAvailable``; at least 64 MiB;
    ``None`` where neither is known.
    """
    from trisplit.engine.memory import Budget

    try:
        limit = Budget().limit()[0]
    except Exception:  # a bad TRISPLIT_MAX_MEMORY_GB: the command refuses it elsewhere
        return None
    return None if limit is None else max(int(limit), _GUARD_FLOOR)


def read_npz(path, max_bytes: int | None = None, keys=None,
             inside: bool = False) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` (only ``keys`` if given), read without pickles, checked first.

    The file must be a regular file (:func:`open_checked`); the arrays'
    declared sizes must agree with the stored sizes, fit together in
    ``max_bytes`` and in what the memory guard allows now
    (:func:`guard_bytes`), and no member may declare more than a deflate
    stream can hold (1032:1; any method), so neither a small crafted file nor
    a zip bomb can ask for a huge allocation. Members are inflated in
    parallel, by libdeflate where installed (:mod:`trisplit.io.npz`); the
    arrays are those :func:`numpy.load` gives, in the file's order.

    Raises
    ------
    OSError
        Missing or unreadable.
    ValueError
        Anything else: not a zip, a truncated or corrupt member, an array
        header that does not fit its data, an object array, too large.
    MemoryError
        The arrays would not fit in ``max_bytes`` or in the guard's bound.
    """
    from trisplit.io.npz import read_members

    guard = guard_bytes()
    bound = guard if max_bytes is None else max_bytes if guard is None else min(max_bytes, guard)
    fh, _ = open_checked(path, inside=inside)
    try:
        with fh:
            return read_members(fh, keys, bound)
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError,
            struct.error, UnicodeDecodeError, SyntaxError, TypeError, KeyError, OverflowError,
            IndexError, AttributeError) as exc:
        raise ValueError(f"{type(exc).__name__}: {exc}") from None
    except Exception as exc:  # lzma.LZMAError, libdeflate's own error class
        if type(exc).__module__ in ("_lzma", "lzma", "deflate") or "LZMA" in type(exc).__name__:
            raise ValueError(f"{type(exc).__name__}: {exc}") from None
        raise


def read_table(path: str | Path) -> list[dict[str, str]]:
    """Rows of a ``results.csv`` as dicts of strings (empty list if absent).

    Only whole rows are returned: a row with fewer or more fields than the
    header, or a last line cut short (no final newline), is left out, so a
    resumed sweep runs it again.

    Raises
    ------
    trisplit.errors.SweepError
        The file is not a readable CSV table (binary, too large, no header).
    """
    path = Path(path)
    if not path.exists():
        return []
    try:
        text = read_text(path, 1 << 30)
        if text and not text.endswith("\n"):
            text = text[: text.rfind("\n") + 1]  # the cut-short last row
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except (OSError, ValueError, csv.Error) as exc:
        from trisplit.errors import SweepError

        raise SweepError(f"{str(path)!r}: expected a results table (CSV), got "
                         f"{type(exc).__name__}: {str(exc)[:200]}") from None
    if not rows:
        return []
    head = rows[0]
    return [dict(zip(head, r)) for r in rows[1:] if len(r) == len(head)]
