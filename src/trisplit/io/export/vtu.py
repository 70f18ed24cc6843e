"""ParaView output: one ``.vtu`` per frame (meshio) and a ``.pvd`` collection.

The grains change every step (they split), so each frame is its own
unstructured grid and the ``.pvd`` lists them with ``timestep = sigma/sigma0``;
ParaView animates the crushing. Points are in mm with ``z = 0``, merged on the
exact lattice coordinates so neighbouring grains share points. Cell data are
:data:`~trisplit.io.export.CELL_FIELDS`. meshio does not write VTU field data, so
the per-file values (``TimeValue``, ``increment``, ``sigma``, ``sigma_MPa``,
``d0_mm``, ``m``, ``a``, ``nx``, ``ny``, ``periodic``, ``max_level``) are
added as a ``<FieldData>`` block, which VTK and meshio both read back.
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np

from trisplit.io.export._load import CELL_FIELDS, LENGTH_UNIT, Frame
from trisplit.io.export._registry import ExportOptions, register_format
from trisplit.io.files import atomic_write

__all__ = ["frame_mesh", "field_values", "write_mesh_vtu", "write_vtu", "write_pvd", "write_frames"]

_DTYPES = {"grain_id": np.int64, "level": np.int32, "size_mm": np.float64,
           "coordination": np.int32, "parent_id": np.int64, "birth_stress": np.float64,
           "failure_probability": np.float64}


def frame_mesh(frame: Frame) -> meshio.Mesh:
    """A meshio triangle mesh of one frame: points ``(p, 3)`` in mm, z = 0."""
    pts2, tri = frame.shared_points()
    pts = np.zeros((pts2.shape[0], 3), dtype=np.float64)
    pts[:, :2] = pts2
    cell_data = {name: [np.asarray(frame.cells[name], dtype=_DTYPES[name])] for name in CELL_FIELDS}
    return meshio.Mesh(pts, [("triangle", tri)], cell_data=cell_data)


def field_values(frame: Frame) -> dict[str, float | int]:
    """The per-file values written as VTU field data."""
    return {
        "TimeValue": float(frame.sigma),
        "sigma": float(frame.sigma),
        "sigma_MPa": float(frame.sigma * frame.sigma0),
        "increment": int(frame.increment),
        "d0_mm": float(frame.d0),
        "m": float(frame.m),
        "a": float(frame.a),
        "nx": int(frame.nx),
        "ny": int(frame.ny),
        "periodic": int(frame.periodic),
        "max_level": -1 if frame.max_level is None else int(frame.max_level),
    }


def _field_xml(values: dict, comment: str = "") -> bytes:
    lines = ([f"<!-- {comment.replace('--', '- -')} -->"] if comment else []) + ["<FieldData>"]
    for name, v in values.items():
        kind = "Float64" if isinstance(v, float) else "Int64"
        lines.append(f'<DataArray type="{kind}" Name="{name}" NumberOfTuples="1" '
                     f'format="ascii">{v!r}</DataArray>')
    lines.append("</FieldData>")
    return "\n".join(lines).encode()


def write_mesh_vtu(mesh: meshio.Mesh, fields: dict, out: str | Path, comment: str = "") -> Path:
    """Write ``mesh`` as a zlib-compressed binary ``.vtu``, atomically.

    ``fields`` become VTU field data (one value each). meshio writes only to
    a path, so it writes into a private temporary directory (never next to
    ``out``, where a crash would leave it); the bytes then go to ``out``
    through :func:`~trisplit.io.files.atomic_write`.
    """
    with tempfile.TemporaryDirectory(prefix="trisplit-vtu-") as tmp:
        scratch = Path(tmp) / "frame.vtu"
        meshio.write(scratch, mesh, file_format="vtu", binary=True, compression="zlib")
        data = scratch.read_bytes()
    tag = b"<UnstructuredGrid>"
    at = data.find(tag)
    if at < 0:  # meshio changed its layout; refuse rather than write a file without times
        raise RuntimeError("meshio VTU output has no <UnstructuredGrid> tag")
    at += len(tag)
    return atomic_write(out, data[:at] + b"\n" + _field_xml(fields, comment) + data[at:])


def write_vtu(frame: Frame, out: str | Path) -> Path:
    """Write one frame as a ``.vtu`` (see :func:`write_mesh_vtu`)."""
    comment = (f"trisplit frame {frame.label}: points in {LENGTH_UNIT} (d0 = {frame.d0!r} "
               f"{LENGTH_UNIT}), stresses as sigma/sigma0 (sigma0 = {frame.sigma0!r} MPa)")
    return write_mesh_vtu(frame_mesh(frame), field_values(frame), out, comment)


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
    else ``<stem>_<label>.vtu`` per frame plus ``<stem>.pvd``.
    """
    out = Path(out)
    if out.suffix.lower() == ".vtu" and len(frames) == 1:
        return [write_vtu(frames[0], out)]
    pvd = out.with_suffix(".pvd")
    written = []
    for frame in frames:
        written.append(write_vtu(frame, pvd.with_name(f"{pvd.stem}_{frame.label}.vtu")))
    written.append(write_pvd([(f.sigma, p.name) for f, p in zip(frames, written)], pvd))
    return written


register_format("vtu", [".vtu", ".pvd"], write_frames, at="all", multi=True,
                description="ParaView: one .vtu per frame and a .pvd collection")
