"""A streaming writer of VTK XML unstructured grids (``.vtu``), binary and zlib-compressed.

meshio's VTU writer spent 60% of an export in ``zlib.compress`` at its default
level and builds the whole file in memory. This one writes the same format
(``format="binary"``, ``vtkZLibDataCompressor``, ``header_type="UInt64"``),
which ParaView, VTK's ``vtkXMLUnstructuredGridReader`` and meshio read, but:

* compresses 1 MiB blocks at :data:`ZLIB_LEVEL` (1: about 4x faster than 6,
  files about 10% larger) on a thread pool (zlib drops the GIL);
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


def _encode(data: np.ndarray, pool: ThreadPoolExecutor) -> list[bytes]:
    """Base64 pieces of one compressed binary DataArray (header, then blocks)."""
    raw = memoryview(np.ascontiguousarray(data).view(np.uint8).reshape(-1))
    n = len(raw)
    starts = range(0, n, _BLOCK) if n else [0]
    blocks = list(pool.map(lambda s: zlib.compress(raw[s:s + _BLOCK], ZLIB_LEVEL), starts))
    last = n - (len(blocks) - 1) * _BLOCK if n else 0
    header = np.array([len(blocks), _BLOCK, last] + [len(b) for b in blocks], dtype="<u8")
    # header and data are base64-encoded separately, as VTK expects
    return [base64.b64encode(header.tobytes()), base64.b64encode(b"".join(blocks))]


def field_xml(values: dict, comment: str = "") -> bytes:
    """A ``<FieldData>`` block of one-value arrays (float -> Float64, int -> Int64)."""
    lines = ([f"<!-- {comment.replace('--', '- -')} -->"] if comment else []) + ["<FieldData>"]
    for name, v in values.items():
        kind = "Float64" if isinstance(v, float) else "Int64"
        lines.append(f'<DataArray type="{kind}" Name={quoteattr(name)} NumberOfTuples="1" '
                     f'format="ascii">{v!r}</DataArray>')
    lines.append("</FieldData>")
    return ("\n".join(lines) + "\n").encode()


def _array(fh, name: str, data: np.ndarray, pool, components: int | None = None) -> None:
    data = np.asarray(data)
    if data.dtype.byteorder == ">":
        data = data.astype(data.dtype.newbyteorder("<"))
    kind = _TYPES[np.dtype(data.dtype.str.replace("<", "="))]
    comp = f' NumberOfComponents="{components}"' if components else ""
    fh.write(f'<DataArray type="{kind}" Name={quoteattr(name)}{comp} format="binary">\n'.encode())
    for piece in _encode(data, pool):
        fh.write(piece)
    fh.write(b"\n</DataArray>\n")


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
        fh.write(b'<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="1.0" '
                 b'byte_order="LittleEndian" header_type="UInt64" compressor="vtkZLibDataCompressor">\n'
                 b"<UnstructuredGrid>\n")
        if fields:
            fh.write(field_xml(fields, comment))
        fh.write(f'<Piece NumberOfPoints="{points.shape[0]}" NumberOfCells="{n}">\n<Points>\n'.encode())
        _array(fh, "Points", points, pool, 3)
        fh.write(b"</Points>\n<Cells>\n")
        _array(fh, "connectivity", conn, pool)
        _array(fh, "offsets", offs, pool)
        _array(fh, "types", types, pool)
        fh.write(b"</Cells>\n<CellData>\n")
        for name, values in cell_data.items():
            _array(fh, name, values, pool)
        fh.write(b"</CellData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n")
    return Path(out)
