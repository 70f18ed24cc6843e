"""ParaView output: one ``.vtu`` per frame and a ``.pvd`` collection.

The grains change every step (they split), so each frame is its own
unstructured grid and the ``.pvd`` lists them with ``timestep = sigma/sigma0``;
ParaView animates the crushing. Points are in mm with ``z = 0``, merged on the
exact lattice coordinates so neighbouring grains share points. Cell data are
:data:`~trisplit.io.export.CELL_FIELDS` (``failure_probability`` only for rules
with a per-grain Pf). The per-file values (``TimeValue``, ``increment``,
``sigma``, ``sigma_MPa``, ``d0_mm``, ``m``, ``a``, ``nx``, ``ny``, ``periodic``,
``max_level``) are a ``<FieldData>`` block, which VTK and meshio both read.

Files are written by :mod:`trisplit.io.export.vtk_xml` (streamed, zlib level 1
on two threads); :func:`frame_mesh` still gives the frame as a meshio mesh.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from trisplit.io.export._load import CELL_FIELDS, LENGTH_UNIT, Frame, LazyCells
from trisplit.io.export._registry import ExportOptions
from trisplit.io.export.vtk_xml import (
    VTK_TETRA,
    VTK_TRIANGLE,
    write_unstructured,
)
from trisplit.io.files import atomic_write

if TYPE_CHECKING:
    import meshio

__all__ = ["frame_mesh", "cell_arrays", "field_values", "write_mesh_vtu", "write_vtu", "write_pvd",
           "write_frames"]

_DTYPES = {"grain_id": np.int64, "level": np.int32, "size_mm": np.float64,
           "coordination": np.int32, "parent_id": np.int64, "birth_stress": np.float64,
           "failure_probability": np.float64, "species": np.int32}


def frame_mesh(frame: Frame) -> meshio.Mesh:
    """A meshio triangle mesh of one frame: points ``(p, 3)`` in mm, z = 0."""
    import meshio

    pts2, tri = frame.shared_points()
    pts = np.zeros((pts2.shape[0], 3), dtype=np.float64)
    pts[:, :2] = pts2
    cell_data = {name: [values] for name, values in cell_arrays(frame).items()}
    return meshio.Mesh(pts, [("triangle", tri)], cell_data=cell_data)


def cell_arrays(frame: Frame) -> dict[str, np.ndarray]:
    """The frame's cell data in :data:`CELL_FIELDS` order and VTU dtypes (absent ones left out)."""
    return {name: np.asarray(frame.cells[name], dtype=_DTYPES[name])
            for name in CELL_FIELDS if name in frame.cells}


# the field data only 3D files carry (2D files as they were before 3D existed)
_FIELDS_3D = ("nz", "dim", "S")


def field_values(frame: Frame) -> dict[str, float | int]:
    """The per-file values a 2D VTU writes as field data: :attr:`Frame.fields` less nz, dim, S."""
    return {k: v for k, v in frame.fields.items() if k not in _FIELDS_3D}


# meshio cell type -> (VTK cell type, points per cell) of the meshes trisplit writes
_VTK_CELLS = {"triangle": (VTK_TRIANGLE, 3), "tetra": (VTK_TETRA, 4)}


def write_mesh_vtu(mesh: meshio.Mesh, fields: dict, out: str | Path, comment: str = "") -> Path:
    """Write a meshio ``mesh`` as a compressed binary ``.vtu``, atomically.

    The mesh holds cells of one type: triangles, or tetrahedra in 3D.
    ``fields`` become VTU field data (one value each); see
    :func:`trisplit.io.export.vtk_xml.write_unstructured`.
    """
    kinds = {b.type for b in mesh.cells}
    if len(kinds) != 1 or not kinds <= set(_VTK_CELLS):
        raise ValueError(f"mesh: expected cells of one type from {sorted(_VTK_CELLS)}, "
                         f"got {sorted(kinds)}")
    kind = kinds.pop()
    vtk_type, per_cell = _VTK_CELLS[kind]
    conn = np.concatenate([b.data for b in mesh.cells]).astype(np.int64)
    cells = {k: np.concatenate(v) for k, v in mesh.cell_data.items()}
    offsets = per_cell * np.arange(1, conn.shape[0] + 1, dtype=np.int64)
    return write_unstructured(out, mesh.points, vtk_type, conn.reshape(-1), offsets, cells,
                              fields, comment)


def _shared(frame: Frame):
    """``(points (p, 3), flat connectivity, offsets)`` of a frame's VTU, points shared on the lattice."""
    small = 3 * frame.n < 2**31 - 1  # Int32 connectivity and offsets, as the writer stores them
    pts2, tri = frame.shared_points(np.int32 if small else np.int64)
    pts = np.zeros((pts2.shape[0], 3), dtype=np.float64)
    pts[:, :2] = pts2
    del pts2
    offsets = 3 * np.arange(1, tri.shape[0] + 1, dtype=np.int32 if small else np.int64)
    return pts, tri.reshape(-1), offsets


def write_vtu(frame: Frame, out: str | Path, shared=None) -> Path:
    """Write one frame as a ``.vtu`` (see :func:`write_mesh_vtu`); ``shared``: its :func:`_shared`."""
    comment = (f"trisplit frame {frame.label}: points in {LENGTH_UNIT} (d0 = {frame.d0!r} "
               f"{LENGTH_UNIT}), stresses as sigma/sigma0 (sigma0 = {frame.sigma0!r} MPa)")
    pts, conn, offsets = _shared(frame) if shared is None else shared
    del shared
    return write_unstructured(out, pts, VTK_TRIANGLE, conn, offsets, _StreamedCells(frame),
                              field_values(frame), comment)


class _StreamedCells(Mapping):
    """:func:`cell_arrays` made one array at a time and dropped from the frame once written.

    At 10^7 grains the seven arrays are 560 MB; the writer needs one at a time.
    """

    def __init__(self, frame: Frame):
        self._frame = frame
        self._names = [name for name in CELL_FIELDS if name in frame.cells]

    def __getitem__(self, name: str) -> np.ndarray:
        values = np.asarray(self._frame.cells[name], dtype=_DTYPES[name])
        if isinstance(self._frame.cells, LazyCells) and name not in ("level", "coordination"):
            self._frame.cells.forget(name)  # level and C feed others (size, Pf): kept
        return values

    def __iter__(self):
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


def write_pvd(entries: list[tuple[float, str]], out: str | Path) -> Path:
    """A ParaView collection: ``entries`` are ``(timestep, relative file)``."""
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    coll = ET.SubElement(root, "Collection")
    for t, name in entries:
        ET.SubElement(coll, "DataSet", timestep=repr(float(t)), group="", part="0", file=name)
    ET.indent(root)
    return atomic_write(out, b'<?xml version="1.0"?>\n' + ET.tostring(root) + b"\n")


def write_frames(frames: list[Frame], out: str | Path, options: ExportOptions | None = None) -> list[Path]:
    """Write ``frames`` as VTU files.

    A single ``.vtu`` if ``out`` ends in ``.vtu`` and there is one frame,
    else ``<stem>_<label>.vtu`` per frame plus ``<stem>.pvd``. With
    ``options.conforming``, polygons carrying every boundary vertex
    (:mod:`trisplit.io.export.conforming`).
    """
    if options is not None and options.conforming:
        from trisplit.io.export.conforming import write_conforming_frames

        return write_conforming_frames(frames, out)
    out = Path(out)
    if out.suffix.lower() == ".vtu" and len(frames) == 1:
        return [write_vtu(frames[0], out)]
    pvd = out.with_suffix(".pvd")
    written = []
    # the next frame's shared points are found (compiled, sorting: the GIL released) while
    # this one is compressed and written
    with ThreadPoolExecutor(1) as ahead:
        nxt = ahead.submit(_shared, frames[0])
        for k, frame in enumerate(frames):
            shared = nxt.result()
            if k + 1 < len(frames):
                nxt = ahead.submit(_shared, frames[k + 1])
            written.append(write_vtu(frame, pvd.with_name(f"{pvd.stem}_{frame.label}.vtu"), shared))
            del shared
    written.append(write_pvd([(f.sigma, p.name) for f, p in zip(frames, written)], pvd))
    return written
