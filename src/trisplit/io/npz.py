"""Writing and reading ``.npz`` files on every core: the same files :func:`numpy.load` reads.

Writing (:func:`write_members`). :mod:`zipfile` deflates a member on one
core with zlib (``grains.npz`` of 10^7 grains, 880 MB of arrays, took 22 s
at zlib's level 6). Here each member is deflated by libdeflate (the
``deflate`` package, a dependency) at :data:`LEVEL`, members on a thread
pool (libdeflate lets go of the GIL), written one after the other in
the arrays' order as they finish, straight to the file: no copy of an array
is made (the ``.npy`` header goes first as one stored deflate block, the
array's own buffer is deflated after it, one valid deflate stream), and at
most ``threads + 1`` compressed members wait in memory. The zip container
is the minimal one :mod:`zipfile` reads (zip64 sizes on every member, as
``ZipFile.open(..., force_zip64=True)`` writes them, fixed timestamps):
Python's own :mod:`zipfile` cannot take a member deflated elsewhere, and a
zip of ``.npy`` members is what ``numpy.load`` opens. Why level 1 (sizes
and times of a 10^7-grain state, one core each): docs/development/speed.md.

Reading (:func:`read_members`). ``numpy.load`` and :mod:`zipfile` inflate a
member through Python-level chunked reads with zlib, which for a large
``grains.npz`` (1 GB of arrays at 10^7 grains) was most of an export's
time (docs/speed.md). Here each wanted member's compressed bytes are read
at once and inflated in one call, by libdeflate (2-3x faster than zlib)
when it is installed, else by :func:`zlib.decompress`; both drop the GIL, so
members are inflated on a thread pool. The arrays are those ``numpy.load``
returns.

Every safety check of :func:`trisplit.io.files.read_npz` holds: the declared
sizes must fit ``max_bytes`` (and no member declare more than
:data:`MAX_RATIO` times its compressed size: a zip bomb) before anything is
allocated, the inflated length must equal the declared one (libdeflate
refuses any other), the CRC-32 must match, and object arrays are refused.
Byte ranges are read from one open file under a lock (portable; the
inflating, which is the time, runs in parallel outside it).
"""

from __future__ import annotations

import io
import math
import os
import struct
import threading
import zipfile
import zlib
from concurrent.futures import ThreadPoolExecutor

import numpy as np

try:  # libdeflate: optional, a faster inflate of the same streams
    import deflate as _libdeflate
except ImportError:  # pragma: no cover - exercised where the package is missing
    _libdeflate = None

__all__ = ["read_members", "write_members", "INFLATE", "LEVEL", "MAX_RATIO"]

INFLATE = "libdeflate" if _libdeflate is not None else "zlib"
_LOCAL = struct.Struct("<4sHHHHHIIIHH")  # a zip local file header
_PAR_MIN = 8 << 20  # members smaller than this are not worth a thread


def _inflate(comp: bytes, size: int) -> bytearray:
    if _libdeflate is not None:
        try:
            return _libdeflate.deflate_decompress(comp, size)
        except _libdeflate.DeflateError as exc:
            raise ValueError(f"corrupt deflate stream ({exc})") from None
    out = zlib.decompress(comp, -15, max(size, 1))
    if len(out) != size:
        raise ValueError(f"inflated to {len(out)} bytes, {size} declared")
    return bytearray(out)


def _crc(buf) -> int:
    return _libdeflate.crc32(buf) if _libdeflate is not None else zlib.crc32(buf)


# no stream inflates past this ratio: deflate's limit is 1032:1, so a member declaring more
# (of any method: bzip2 and lzma members are held to it too) is a bomb, not an array
MAX_RATIO = 1100


class _Reader:
    """Reads of byte ranges of one open file, from any thread (portable: no ``os.pread``)."""

    def __init__(self, fh):
        self.fh, self.lock = fh, threading.Lock()

    def read(self, n: int, offset: int) -> bytes:
        with self.lock:
            self.fh.seek(offset)
            return self.fh.read(n)


def _parse(name: str, buf) -> np.ndarray:
    """The array of one ``.npy`` member's bytes (writable, owning its buffer)."""
    fh = io.BytesIO(memoryview(buf)[:min(len(buf), 1 << 16)])
    version = np.lib.format.read_magic(fh)
    header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
              else np.lib.format.read_array_header_2_0)
    shape, fortran, dtype = header(fh)
    if dtype.hasobject:
        raise ValueError(f"{name}: object arrays are not read")
    offset = fh.tell()
    count = math.prod(shape)
    if count * dtype.itemsize != len(buf) - offset:
        raise ValueError(f"{name}: header asks for {count * dtype.itemsize} bytes, "
                         f"{len(buf) - offset} stored")
    flat = np.frombuffer(buf, dtype=dtype, count=count, offset=offset)
    if fortran:
        return flat.reshape(shape[::-1]).transpose()
    return flat.reshape(shape)


def _member(src: _Reader, info: zipfile.ZipInfo) -> np.ndarray:
    """One stored or deflated ``.npy`` member as an array."""
    head = src.read(_LOCAL.size, info.header_offset)
    if len(head) != _LOCAL.size or head[:4] != b"PK\x03\x04":
        raise ValueError(f"{info.filename}: bad local header")
    name_len, extra_len = _LOCAL.unpack(head)[9:11]
    start = info.header_offset + _LOCAL.size + name_len + extra_len
    comp = src.read(info.compress_size, start)
    if len(comp) != info.compress_size:
        raise ValueError(f"{info.filename}: truncated ({len(comp)} of {info.compress_size} bytes)")
    if info.compress_type == zipfile.ZIP_STORED:
        buf = bytearray(comp)
    else:
        buf = _inflate(comp, info.file_size)
    del comp
    if len(buf) != info.file_size:
        raise ValueError(f"{info.filename}: {len(buf)} bytes, {info.file_size} declared")
    if _crc(buf) != info.CRC:
        raise ValueError(f"{info.filename}: CRC-32 mismatch (corrupt member)")
    return _parse(info.filename, buf)


def _other(zf: zipfile.ZipFile, info: zipfile.ZipInfo) -> np.ndarray:
    """A bzip2 or lzma member through :mod:`zipfile`, never past its declared size."""
    with zf.open(info) as fh:
        buf = bytearray(fh.read(info.file_size))
        if len(buf) != info.file_size or fh.read(1):
            raise ValueError(f"{info.filename}: {len(buf)} bytes, {info.file_size} declared")
    return _parse(info.filename, buf)


def read_members(source, keys=None, max_bytes: int | None = None,
                 threads: int | None = None) -> dict[str, np.ndarray]:
    """The arrays ``keys`` (all without ``keys``) of the ``.npz`` ``source`` (a path or an open file).

    Members compressed other than stored or deflated are read through
    :mod:`zipfile`. Keys not in the file are left out (the caller decides
    whether that is an error). Every member's declared size must be within
    :data:`MAX_RATIO` of its compressed size, and their sum within
    ``max_bytes``, before anything is inflated.

    Raises
    ------
    OSError, ValueError, MemoryError
        As :func:`trisplit.io.files.read_npz`; zip errors are raised as they come.
    """
    if isinstance(source, (str, os.PathLike)):
        with open(source, "rb") as fh:
            return read_members(fh, keys, max_bytes, threads)
    with zipfile.ZipFile(source) as zf:
        infos = [i for i in zf.infolist() if i.filename.endswith(".npy")]
        if keys is not None:
            want = set(keys)
            infos = [i for i in infos if i.filename[:-4] in want]
        for i in infos:
            if i.file_size > MAX_RATIO * i.compress_size + 4096:
                raise ValueError(f"{i.filename}: declares {i.file_size} bytes from "
                                 f"{i.compress_size} compressed, past any array's compression "
                                 f"(a zip bomb?)")
        total = sum(i.file_size for i in infos)
        if max_bytes is not None and total > max_bytes:
            raise MemoryError(f"{total} bytes of arrays, more than {max_bytes}")
        if any(i.flag_bits & 0x1 for i in infos):
            raise NotImplementedError("encrypted members")
        other = [i for i in infos if i.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED)]
        out = {}
        for info in other:  # bzip2 / lzma: the slow, general path
            out[info.filename[:-4]] = _other(zf, info)
        fast = sorted((i for i in infos if i not in other), key=lambda i: -i.file_size)
    src = _Reader(source)
    big = [i for i in fast if i.file_size >= _PAR_MIN]
    n_threads = min(threads or os.cpu_count() or 1, len(big))
    if n_threads > 1:
        with ThreadPoolExecutor(n_threads) as pool:
            for info, arr in zip(big, pool.map(lambda i: _member(src, i), big)):
                out[info.filename[:-4]] = arr
        fast = [i for i in fast if i.file_size < _PAR_MIN]
    for info in fast:
        out[info.filename[:-4]] = _member(src, info)
    order = [i.filename[:-4] for i in infos]  # the file's order, as numpy.load gives it
    return {k: out[k] for k in order}


# -- writing ---------------------------------------------------------------------------------

#: libdeflate's level for state and snapshot files: level 1 deflates a 10^7-grain state
#: (880 MB) in 1.5 s on two cores to 173 MB; level 6 takes 2.6x as long for 11 % less
LEVEL = 1
_DOS_DATE = (1 << 5) | 1  # 1980-01-01 00:00:00, the fixed time of every member
_CENTRAL = struct.Struct("<4sBBHHHHHIIIHHHHHII")
_ZIP64_EXTRA = struct.Struct("<HHQQ")
_ZIP64_EXTRA3 = struct.Struct("<HHQQQ")
_EOCD64 = struct.Struct("<4sQHHIIQQQQ")
_LOCATOR = struct.Struct("<4sIQI")
_EOCD = struct.Struct("<4sHHHHIIH")
_U32 = 0xFFFFFFFF


def _npy_header(arr: np.ndarray) -> bytes:
    """The ``.npy`` header :func:`numpy.lib.format.write_array` writes for ``arr``."""
    fh = io.BytesIO()
    d = np.lib.format.header_data_from_array_1_0(arr)
    try:
        np.lib.format.write_array_header_1_0(fh, d)
    except ValueError:  # a header too long for format 1.0, as numpy falls back
        fh = io.BytesIO()
        np.lib.format.write_array_header_2_0(fh, d)
    return fh.getvalue()


def _crc_of(parts) -> int:
    crc = 0
    for part in parts:
        crc = _libdeflate.crc32(part, crc) if _libdeflate is not None else zlib.crc32(part, crc)
    return crc


def _deflated(header: bytes, data: memoryview, level: int) -> bytes:
    """One raw deflate stream of ``header + data``: a stored block, then ``data`` deflated.

    A stored block (RFC 1951 3.2.4: BFINAL 0, BTYPE 00, then LEN, NLEN) ends
    on a byte boundary, where the next block may start: the stream libdeflate
    makes of ``data`` alone follows it as it is, with the final block.
    """
    if len(header) > 0xFFFF:
        raise ValueError(f"an .npy header of {len(header)} bytes (a stored block holds 65535)")
    if _libdeflate is not None:
        body = _libdeflate.deflate_compress(data, level)
    else:  # pragma: no cover - deflate is a dependency
        c = zlib.compressobj(level, zlib.DEFLATED, -15)
        body = c.compress(data) + c.flush()
    n = len(header)
    return b"".join((struct.pack("<BHH", 0, n, n ^ 0xFFFF), header, body))


def _encoded(arr: np.ndarray, compress: bool, level: int):
    """``(header, payload parts, crc, size)`` of one member."""
    arr = np.ascontiguousarray(arr)
    if arr.dtype.hasobject:
        raise ValueError("object arrays are not written")
    header = _npy_header(arr)
    data = memoryview(arr.reshape(-1).view(np.uint8))  # the array's own bytes, not a copy
    crc = _crc_of((header, data))
    size = len(header) + arr.nbytes
    parts = (_deflated(header, data, level),) if compress else (header, data)
    return parts, crc, size


def write_members(fh, arrays: dict, compress: bool = True, level: int = LEVEL,
                  threads: int | None = None) -> None:
    """Write the ``.npz`` of ``arrays`` (name -> array) to the open binary file ``fh``.

    Members are ``<name>.npy`` in the dict's order; deflated at ``level``
    (libdeflate) on ``threads`` threads (all cores by default), or stored
    with ``compress=False``. The same arrays come back from
    :func:`numpy.load` and :func:`read_members`; the bytes are the same
    for the same arrays, whatever the number of threads.
    """
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    items = list(arrays.items())
    if threads is None and sum(np.asarray(a).nbytes for _, a in items) < _PAR_MIN:
        threads = 1  # a small file: deflated in less time than a pool takes to start
    threads = max(1, min(threads or os.cpu_count() or 1, len(items)))
    entries, offset = [], 0

    def emit(name: str, parts, crc: int, size: int) -> None:
        nonlocal offset
        raw = name.encode()
        comp = sum(len(p) for p in parts)
        fh.write(_LOCAL.pack(b"PK\x03\x04", 45, 0, method, 0, _DOS_DATE, crc, _U32, _U32,
                             len(raw), _ZIP64_EXTRA.size))
        fh.write(raw)
        fh.write(_ZIP64_EXTRA.pack(1, 16, size, comp))
        for p in parts:
            fh.write(p)
        entries.append((raw, crc, size, comp, offset))
        offset += _LOCAL.size + len(raw) + _ZIP64_EXTRA.size + comp

    if threads == 1 or not compress:
        for name, arr in items:
            emit(f"{name}.npy", *_encoded(arr, compress, level))
    else:
        # members finish out of order; they are written in order, and at most
        # threads + 1 deflated members wait (memory bounded by the largest few)
        with ThreadPoolExecutor(threads) as pool:
            pending = []
            for name, arr in items:
                pending.append((name, pool.submit(_encoded, arr, True, level)))
                while len(pending) > threads:
                    done, fut = pending.pop(0)
                    emit(f"{done}.npy", *fut.result())
            for done, fut in pending:
                emit(f"{done}.npy", *fut.result())
    _central(fh, entries, method, offset)


def _central(fh, entries: list, method: int, start: int) -> None:
    """The central directory and its end records (zip64 where a field overflows)."""
    size = 0
    for raw, crc, usize, comp, offset in entries:
        big = offset >= _U32 or usize >= _U32 or comp >= _U32
        extra = _ZIP64_EXTRA3.pack(1, 24, usize, comp, offset) if big else b""
        fields = (_U32, _U32, _U32) if big else (comp, usize, offset)
        rec = _CENTRAL.pack(b"PK\x01\x02", 45, 3, 45, 0, method, 0, _DOS_DATE, crc,
                            fields[0], fields[1], len(raw), len(extra), 0, 0, 0, 0, fields[2])
        fh.write(rec + raw + extra)
        size += len(rec) + len(raw) + len(extra)
    n, end = len(entries), start + size
    if n >= 0xFFFF or start >= _U32 or size >= _U32:
        fh.write(_EOCD64.pack(b"PK\x06\x06", _EOCD64.size - 12, 45, 45, 0, 0, n, n, size, start))
        fh.write(_LOCATOR.pack(b"PK\x06\x07", 0, end, 1))
        fh.write(_EOCD.pack(b"PK\x05\x06", 0, 0, min(n, 0xFFFF), min(n, 0xFFFF),
                            min(size, _U32), min(start, _U32), 0))
    else:
        fh.write(_EOCD.pack(b"PK\x05\x06", 0, 0, n, n, size, start, 0))
