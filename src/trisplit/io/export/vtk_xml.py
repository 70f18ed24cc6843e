"""A streaming writer of VTK XML unstructured grids (``.vtu``), binary and zlib-compressed.

meshio's VTU writer spent 60% of an export in ``zlib.compress`` at its default
level and builds the whole file in memory. This one writes the same format
(``format="binary"``, ``vtkZLibDataCompressor``, ``header_type="UInt64"``),
which ParaView, VTK's ``vtkXMLUnstructuredGridReader`` and meshio read, but:

* compresses 1 MiB blocks at :data:`ZLIB_LEVEL` (1: about 4x faster than 6,
  files about 10% larger) on a thread pool (zlib drops the GIL), the next
  array's blocks while one is written;
* streams each array to the file as it is encoded (:func:`atomic_stream`);
* writes connectivity and offsets as Int32 when they fit, types as UInt8.

A cell block is ``(vtk_type, connectivity, offsets)``: flat connectivity and
the end offset of each cell, as VTK stores it, so triangles (type 5) and
polygons (type 7) share one path.
"""

from __future__ import annotations

import base64
import os
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from trisplit.io.files import atomic_stream

__all__ = ["ZLIB_LEVEL", "VTK_TRIANGLE", "VTK_POLYGON", "VTK_TETRA", "write_unstructured", "field_xml"]

ZLIB_LEVEL = 1
VTK_TRIANGLE = 5
VTK_POLYGON = 7
VTK_TETRA = 10
_BLOCK = 1 << 20
_TYPES = {np.dtype(np.float64): "Float64", np.dtype(np.float32): "Float32",
          np.dtype(np.int64): "Int64", np.dtype(np.int32): "Int32", np.dtype(np.int16): "Int16",
          np.dtype(np.int8): "Int8", np.dtype(np.uint8): "UInt8", np.dtype(np.uint32): "UInt32",
          np.dtype(np.uint64): "UInt64"}


class _Encoder:
    """Compressed binary DataArrays written in order, the next array compressing while one is written.

    Each array's 1 MiB blocks go to the thread pool as soon as it is given;
    what came before it is then written (base64) while the pool compresses,
    and the caller makes the next array meanwhile. At most two arrays are held
    at once; the bytes are those of compressing and writing one at a time.
    """

    def __init__(self, fh, pool: ThreadPoolExecutor):
        self.fh, self.pool = fh, pool
        self.pending = None  # (head, size, block futures, data) of the array being compressed
        self.after: list[bytes] = []  # text that follows it

    def array(self, head: bytes, data: np.ndarray) -> None:
        raw = memoryview(np.ascontiguousarray(data).view(np.uint8).reshape(-1))
        n = len(raw)
        starts = range(0, n, _BLOCK) if n else [0]
        blocks = [self.pool.submit(zlib.compress, raw[s:s + _BLOCK], ZLIB_LEVEL) for s in starts]
        self.flush()
        self.pending = (head, n, blocks, raw)

    def write(self, text: bytes) -> None:
        """Plain XML, after every array given so far."""
        if self.pending is None:
            self.fh.write(text)
        else:
            self.after.append(text)

    def flush(self) -> None:
        """Write the array being compressed (when done) and the text after it."""
        if self.pending is not None:
            head, n, futures, _ = self.pending
            self.pending = None
            blocks = [f.result() for f in futures]
            last = n - (len(blocks) - 1) * _BLOCK if n else 0
            header = np.array([len(blocks), _BLOCK, last] + [len(b) for b in blocks], dtype="<u8")
            # header and data are base64-encoded separately, as VTK expects
            self.fh.write(head)
            self.fh.write(base64.b64encode(header.tobytes()))
            self.fh.write(base64.b64encode(b"".join(blocks)))
            self.fh.write(b"\n</DataArray>\n")
        for text in self.after:
            self.fh.write(text)
        self.after = []


def field_xml(values: dict, comment: str = "") -> bytes:
    """A ``<FieldData>`` block of one-value arrays (float -> Float64, int -> Int64)."""
    lines = ([f"<!-- {comment.replace('--', '- -')} -->"] if comment else []) + ["<FieldData>"]
    for name, v in values.items():
        kind = "Float64" if isinstance(v, float) else "Int64"
        lines.append(f'<DataArray type="{kind}" Name={quoteattr(name)} NumberOfTuples="1" '
                     f'format="ascii">{v!r}</DataArray>')
    lines.append("</FieldData>")
    return ("\n".join(lines) + "\n").encode()


def _array(enc: _Encoder, name: str, data: np.ndarray, components: int | None = None) -> None:
    data = np.asarray(data)
    if data.dtype.byteorder == ">":
        data = data.astype(data.dtype.newbyteorder("<"))
    kind = _TYPES[np.dtype(data.dtype.str.replace("<", "="))]
    comp = f' NumberOfComponents="{components}"' if components else ""
    enc.array(f'<DataArray type="{kind}" Name={quoteattr(name)}{comp} format="binary">\n'.encode(), data)


def _index_dtype(top: int):
    return np.int32 if top < 2**31 - 1 else np.int64


def write_unstructured(out: str | Path, points: np.ndarray, cell_type: int, connectivity: np.ndarray,
                       offsets: np.ndarray, cell_data: dict[str, np.ndarray], fields: dict | None = None,
                       comment: str = "", threads: int | None = None) -> Path:
    """Write one unstructured grid with cells of one VTK type, atomically.

    Parameters
    ----------
    points : (p, 3) float64
    cell_type : int
        :data:`VTK_TRIANGLE` or :data:`VTK_POLYGON` (any linear VTK type).
    connectivity, offsets : int arrays
        Flat point indices and each cell's end offset into them.
    cell_data : dict
        Name -> one value per cell (written in this order).
    fields : dict, optional
        One-value field data (see :func:`field_xml`).
    """
    points = np.asarray(points, dtype=np.float64)
    n = int(offsets.size)
    conn = np.asarray(connectivity).astype(_index_dtype(points.shape[0]), copy=False)
    offs = np.asarray(offsets).astype(_index_dtype(int(conn.size)), copy=False)
    types = np.full(n, cell_type, dtype=np.uint8)
    threads = threads or min(4, os.cpu_count() or 1)
    with ThreadPoolExecutor(threads) as pool, atomic_stream(out) as fh:
        enc = _Encoder(fh, pool)
        enc.write(b'<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="1.0" '
                  b'byte_order="LittleEndian" header_type="UInt64" compressor="vtkZLibDataCompressor">\n'
                  b"<UnstructuredGrid>\n")
        if fields:
            enc.write(field_xml(fields, comment))
        enc.write(f'<Piece NumberOfPoints="{points.shape[0]}" NumberOfCells="{n}">\n<Points>\n'.encode())
        _array(enc, "Points", points, 3)
        enc.write(b"</Points>\n<Cells>\n")
        _array(enc, "connectivity", conn)
        _array(enc, "offsets", offs)
        _array(enc, "types", types)
        enc.write(b"</Cells>\n<CellData>\n")
        for name, values in cell_data.items():
            _array(enc, name, values)
        enc.write(b"</CellData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n")
        enc.flush()
    return Path(out)
