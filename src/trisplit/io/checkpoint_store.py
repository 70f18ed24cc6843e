"""The files of a checkpoint: append-only segments, arrays written whole, a manifest written last.

A checkpoint is a folder (``checkpoint/`` of a run directory) holding

* ``seg-<seq>.bin``: what checkpoint number ``seq`` added to the
  *append-only* arrays (rows that never change once written: the split
  tree's node columns, a split history, the records): for each array, its
  new rows back to back, raw (little-endian, C order). Each checkpoint
  writes one such file with the rows made since the one before, so it costs
  what changed, not what is there;
* ``whole-<seq>.bin``: the arrays written whole at every checkpoint (small
  or mutable ones), replacing the last one's;
* ``manifest.json``, written last and atomically (temporary file, fsync,
  rename): the checkpoint's ``meta`` and, for every array, its dtype, shape
  and *segments* (rows, file, offset and SHA-256 digest of the rows one
  checkpoint added, hashed as they are written), under a digest of it all.

Crash safety: a checkpoint writes and fsyncs its two data files first and its
manifest last (three fsyncs, whatever the number of arrays), so a process
killed at any moment leaves the last complete checkpoint: a file the
manifest does not name (a later ``seq``, rows a killed checkpoint wrote) is
never read, and the next checkpoint of the resumed run replaces it. Every
file is written in bounded chunks (:data:`CHUNK_BYTES`) straight to disk,
never assembled in memory; :meth:`Store.buffer_bytes` says how much a write
needs, for the memory guard. Once a checkpoint would span more than
:data:`MAX_FILES` segment files, it writes every row into its own file
instead (then the older files go): the files, and the manifest, stay few
and small, at the cost of one whole write every :data:`MAX_FILES` checkpoints.

Reading checks before it trusts: the manifest's size, keys, names, dtypes,
shapes and segments; each file a regular file inside the folder
(:func:`trisplit.io.files.open_checked`) holding the rows named; each
segment's digest and the manifest's. Errors are ``ValueError`` or
``OSError`` with a reason, which :mod:`trisplit.io.checkpoint` turns into one
:class:`~trisplit.errors.RunDirError`.

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> path = pathlib.Path(tempfile.mkdtemp()) / "checkpoint"
>>> store, col = Store(path), np.arange(5, dtype=np.int32)
>>> _ = store.write({"a": Rows.of(col[:3])}, {"w": Rows.of(np.ones(2))}, {"x": 1})
>>> _ = store.write({"a": Rows.of(col)}, {"w": Rows.of(np.zeros(2))}, {"x": 2})
>>> m = read_manifest(path)
>>> z = read_arrays(path, m)
>>> m["meta"]["x"], z["a"].tolist(), z["w"].tolist(), len(m["arrays"]["a"]["segments"])
(2, [0, 1, 2, 3, 4], [0.0, 0.0], 2)
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from trisplit.io.files import atomic_write, make_dir, open_checked

__all__ = ["CHUNK_BYTES", "MANIFEST", "DigestError", "Rows", "Store", "digest", "read_manifest",
           "read_arrays", "remove"]

MANIFEST = "manifest.json"
FORMAT = 3
#: Bytes written (and hashed) at a time: the buffer a checkpoint needs.
CHUNK_BYTES = 32 << 20
#: Segment files a checkpoint may span; the one that would make more writes every row again.
MAX_FILES = 16
_MAX_MANIFEST = 1 << 26
_DTYPES = ("<i8", "<i4", "<i2", "|i1", "<u8", "<u4", "<u2", "|u1", "<f8", "<f4", "|b1")
_NAME = re.compile(r"[a-z][a-z0-9_]{0,63}\Z")
_HEX = re.compile(r"[0-9a-f]{64}\Z")
_hasher = None  # one thread hashes a chunk while this one writes it (both let go of the GIL)


class Rows:
    """An array written by rows: ``n`` rows of ``dtype`` and ``shape``, rows ``lo:hi`` from ``get``.

    ``cost`` is the bytes per row ``get`` allocates (a copy, a gather and
    its index; 0 for a view of contiguous rows), counted in
    :meth:`Store.buffer_bytes`.
    """

    def __init__(self, n: int, dtype, shape: tuple = (), get=None, cost: int | None = None):
        self.n, self.dtype, self.shape = int(n), np.dtype(dtype), tuple(shape)
        self.get = get
        self.row_bytes = self.dtype.itemsize * int(np.prod(self.shape, dtype=np.int64))
        self.cost = self.row_bytes if cost is None else int(cost)

    @classmethod
    def of(cls, a: np.ndarray) -> Rows:
        """The rows of ``a``, written from it (copied a chunk at a time only if not contiguous)."""
        return cls(a.shape[0], a.dtype, a.shape[1:], lambda lo, hi: a[lo:hi],
                   0 if a.flags.c_contiguous else None)

    @classmethod
    def at(cls, column: np.ndarray, ids: np.ndarray) -> Rows:
        """``column[ids]``, gathered a chunk at a time on all cores (e.g. a column at each split's grain)."""
        from trisplit.engine.gather import gather  # numba: only when a checkpoint is written

        return cls(ids.shape[0], column.dtype, column.shape[1:],
                   lambda lo, hi: gather(column, ids[lo:hi]))

    def chunk_rows(self) -> int:
        """Rows written at a time (:data:`CHUNK_BYTES` of them, or of what ``get`` allocates)."""
        return max(1, CHUNK_BYTES // max(1, self.row_bytes, self.cost))


def digest(meta: dict, arrays: dict) -> str:
    """SHA-256 of a manifest's ``meta`` (without its digest) and array entries."""
    body = {"meta": {k: v for k, v in meta.items() if k != "digest"}, "arrays": arrays}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _entry(rows: Rows, kind: str) -> dict:
    return {"kind": kind, "dtype": rows.dtype.str, "shape": [rows.n, *rows.shape], "segments": []}


def _put(fd: int, rows: Rows, lo: int, hi: int) -> str:
    """Write rows ``lo:hi`` at the file's position, chunk by chunk; their SHA-256."""
    global _hasher
    if _hasher is None:
        _hasher = ThreadPoolExecutor(1, thread_name_prefix="trisplit-hash")
    h, step = hashlib.sha256(), rows.chunk_rows()
    for a in range(lo, hi, step):
        buf = np.ascontiguousarray(rows.get(a, min(a + step, hi)), dtype=rows.dtype)
        view = memoryview(buf.reshape(-1).view(np.uint8))
        done = _hasher.submit(h.update, view)
        while view.nbytes:
            view = view[os.write(fd, view):]
        done.result()
    return h.hexdigest()


def _file(kind: str, seq: int) -> str:
    return f"{'seg' if kind == 'append' else 'whole'}-{seq}.bin"


def _open_new(path: Path) -> int:
    return os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0)
                   | getattr(os, "O_BINARY", 0), 0o644)


class Store:
    """A checkpoint folder and what of it is on disk (module docstring).

    ``manifest`` is the one a run was resumed from (its append-only rows are
    kept and appended to); without it the first :meth:`write` starts the
    folder afresh.
    """

    def __init__(self, path, manifest: dict | None = None):
        self.path = Path(path)
        self.fresh = manifest is None
        self.seq = 0 if manifest is None else int(manifest["seq"])
        self.arrays = {} if manifest is None else {
            k: v for k, v in manifest["arrays"].items() if v["kind"] == "append"}
        self._compact()

    def _compact(self) -> None:
        """Write every row again at the next checkpoint if it would span too many files."""
        files = {s[1] for e in self.arrays.values() for s in e["segments"]}
        if len(files) >= MAX_FILES:
            self.arrays = {}  # nothing on disk to append to: the old files go once it is written

    def _on_disk(self, name: str, rows: Rows) -> int:
        """Rows of ``name`` the last checkpoint holds (0 if it holds another array by that name)."""
        e = self.arrays.get(name)
        if e is None or e["dtype"] != rows.dtype.str or tuple(e["shape"][1:]) != rows.shape \
                or e["shape"][0] > rows.n:
            return 0
        return int(e["shape"][0])

    def buffer_bytes(self, append: dict, whole: dict) -> int:
        """Bytes :meth:`write` allocates at most at once (one chunk of the array needing most)."""
        need = [min(r.n - self._on_disk(k, r), r.chunk_rows()) * r.cost for k, r in append.items()]
        need += [min(r.n, r.chunk_rows()) * r.cost for r in whole.values()]
        return max(need, default=0)

    def _start(self) -> None:
        make_dir(self.path)
        (self.path / MANIFEST).unlink(missing_ok=True)  # from here on: no checkpoint, until the next
        for p in self.path.iterdir():
            if p.suffix in (".bin", ".tmp") and p.is_file():
                p.unlink()
        self.fresh = False

    def _data(self, kind: str, seq: int, parts: dict[str, Rows], arrays: dict) -> None:
        """Write the new rows of ``parts`` into ``<kind>-<seq>.bin`` (fsync'd); their segments."""
        fd = _open_new(self.path / _file(kind, seq))
        try:
            offset = 0
            for name, rows in parts.items():  # (in the order given: a reader gets them so)
                on = self._on_disk(name, rows) if kind == "append" else 0
                e = _entry(rows, kind)
                e["segments"] = list(self.arrays[name]["segments"]) if on else []
                if rows.n > on:
                    e["segments"].append([rows.n, seq, offset, _put(fd, rows, on, rows.n)])
                    offset += (rows.n - on) * rows.row_bytes
                arrays[name] = e
            os.fsync(fd)
        finally:
            os.close(fd)

    def write(self, append: dict[str, Rows], whole: dict[str, Rows], meta: dict,
              redigest: bool = True) -> dict:
        """Write a checkpoint: new rows of ``append``, ``whole``, then the manifest; returns it.

        Without ``redigest``, ``meta["digest"]`` is kept as given (a test's edited checkpoint).
        """
        if self.fresh:
            self._start()
        for name in (*append, *whole):
            if not _NAME.match(name):
                raise ValueError(f"checkpoint array name {name!r}")
        arrays, seq = {}, self.seq + 1
        self._data("append", seq, append, arrays)
        self._data("whole", seq, whole, arrays)
        meta = {"format": FORMAT, **meta}
        if redigest or "digest" not in meta:
            meta["digest"] = digest(meta, arrays)
        manifest = {"format": FORMAT, "seq": seq, "meta": meta, "arrays": arrays}
        atomic_write(self.path / MANIFEST, json.dumps(manifest).encode())
        used = {_file(e["kind"], s[1]) for e in arrays.values() for s in e["segments"]}
        used.add(_file("whole", seq))
        for p in self.path.glob("*.bin"):  # replaced, or written by a checkpoint killed part way
            if p.name not in used:
                p.unlink()
        self.seq, self.arrays = seq, {k: v for k, v in arrays.items() if v["kind"] == "append"}
        self._compact()
        return manifest


def remove(path) -> None:
    """Remove the checkpoint folder ``path``: its manifest first, so it is never half a checkpoint."""
    path = Path(path)
    if path.is_symlink() or path.is_file():
        path.unlink()
        return
    if not path.is_dir():
        return
    (path / MANIFEST).unlink(missing_ok=True)
    for p in path.iterdir():
        if p.is_file() or p.is_symlink():
            p.unlink()
    path.rmdir()


class DigestError(ValueError):
    """A segment or the manifest does not match its digest (a damaged or edited checkpoint)."""


def _bad(what: str) -> ValueError:
    return ValueError(what)


def _check_entry(name, e, seq: int) -> None:
    if not (isinstance(name, str) and _NAME.match(name) and isinstance(e, dict)):
        raise _bad(f"array {str(name)[:40]!r}: expected a name and an entry")
    shape, segs = e.get("shape"), e.get("segments")
    if e.get("kind") not in ("append", "whole") or e.get("dtype") not in _DTYPES:
        raise _bad(f"array {name!r}: expected a kind and one of the dtypes {list(_DTYPES)}")
    if not (isinstance(shape, list) and 1 <= len(shape) <= 3
            and all(type(v) is int and 0 <= v < 2**40 for v in shape)):
        raise _bad(f"array {name!r}: expected a shape of 1 to 3 sizes")
    if not (isinstance(segs, list) and all(
            isinstance(s, list) and len(s) == 4 and all(type(v) is int for v in s[:3])
            and 1 <= s[1] <= seq and 0 <= s[2] < 2**50
            and isinstance(s[3], str) and _HEX.match(s[3]) for s in segs)):
        raise _bad(f"array {name!r}: expected segments [rows, file, offset, sha256]")
    ends = [0] + [s[0] for s in segs]
    if any(b <= a for a, b in zip(ends, ends[1:])) or ends[-1] != shape[0]:
        raise _bad(f"array {name!r}: expected segments ending at increasing rows, the last at "
                   f"{shape[0]}")
    if e["kind"] == "whole" and any(s[1] != seq for s in segs):
        raise _bad(f"array {name!r}: expected an array written whole in this checkpoint's file")


def read_manifest(path) -> dict:
    """The manifest of the checkpoint folder ``path``, its structure and digest checked."""
    fh, _ = open_checked(Path(path) / MANIFEST, _MAX_MANIFEST, inside=True)
    with fh:
        m = json.loads(fh.read())
    if not isinstance(m, dict) or not isinstance(m.get("meta"), dict):
        raise _bad("manifest: expected a JSON object with meta")
    if m.get("format") != FORMAT or type(m.get("seq")) is not int or m["seq"] < 1 or \
            not isinstance(m.get("arrays"), dict):
        raise _bad(f"manifest: expected format {FORMAT}, a sequence number and arrays, got "
                   f"format {str(m.get('format'))[:20]!r}")
    for name, e in m["arrays"].items():
        _check_entry(name, e, m["seq"])
    if m["meta"].get("digest") != digest(m["meta"], m["arrays"]):
        raise DigestError("manifest")
    return m


def read_arrays(path, manifest: dict, limit: int | None = None) -> dict[str, np.ndarray]:
    """Every array of ``manifest``, read from its segments and checked against their digests.

    ``limit`` bounds the bytes read (the memory guard's); data beyond what
    the manifest names (a checkpoint killed while writing) is never read.
    """
    path, out, files = Path(path), {}, {}
    entries = list(manifest["arrays"].items())
    sizes = [np.dtype(e["dtype"]).itemsize * int(np.prod(e["shape"], dtype=np.int64))
             for _, e in entries]
    if limit is not None and sum(sizes) > limit:
        raise MemoryError(f"arrays of {sum(sizes)} bytes")
    try:
        for (name, e), size in zip(entries, sizes):
            a = np.empty(e["shape"], np.dtype(e["dtype"]))
            flat = memoryview(a.reshape(-1).view(np.uint8))
            row = size // e["shape"][0] if e["shape"][0] else 0
            start = 0
            for end, seq, offset, want in e["segments"]:
                file = _file(e["kind"], seq)
                if file not in files:
                    files[file] = open_checked(path / file, inside=True)
                fh, have = files[file]
                seg = flat[start * row:end * row]
                if have < offset + seg.nbytes:
                    raise _bad(f"{file}: expected {offset + seg.nbytes} bytes, got {have}")
                fh.seek(offset)
                h = hashlib.sha256()
                for lo in range(0, seg.nbytes, CHUNK_BYTES):
                    part = seg[lo:lo + CHUNK_BYTES]
                    if fh.readinto(part) != part.nbytes:
                        raise _bad(f"{file}: expected {offset + seg.nbytes} bytes, got fewer")
                    h.update(part)
                if h.hexdigest() != want:
                    raise DigestError(f"{name}, rows {start}..{end}")
                start = end
            out[name] = a
    finally:
        for fh, _ in files.values():
            fh.close()
    return out
