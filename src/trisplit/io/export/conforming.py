"""A conforming mesh of the tiling, for finite-element and DEM codes.

The tiling has hanging nodes: a split puts the midpoint ``M`` of a
hypotenuse on the neighbour's side, so as triangles the grains do not form a
conforming mesh (``shapely.coverage_is_valid`` is False on them). Here each
grain becomes a polygon carrying every vertex that lies on its boundary, in
counter-clockwise order, so two neighbours share exactly the same boundary
points along their common side:

* ``trisplit export --conforming --format vtu``: one ``VTK_POLYGON`` cell per
  grain, with the usual cell data (:data:`~trisplit.io.export.CELL_FIELDS`);
* ``--format msh`` (Gmsh 2.2 binary, streamed): each grain cut by the
  altitude bisections of the splits until no vertex hangs on a side of its
  pieces (the conforming closure, :func:`quality_triangles`): every triangle
  right-isosceles, angles 45 to 90 degrees, with the grain's data on each of
  its triangles and physical = elementary tag = level + 1.

Vertices on a side are found from the geometry alone, as in the exact
validation: every side's endpoints are put on their supporting line
(family and offset), sorted by position; the points of a side are the
endpoints on its line between its own two, all of them exact integers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trisplit.errors import CapacityError
from trisplit.io.export._load import LENGTH_UNIT, Frame
from trisplit.io.export._registry import ExportOptions
from trisplit.io.export._unique import unique_points
from trisplit.io.export.vtk_xml import VTK_POLYGON, write_unstructured

__all__ = ["PEAK_BYTES_PER_GRAIN", "check_memory", "conforming_polygons", "quality_triangles",
           "mesh_quality", "write_conforming_vtu", "write_conforming_frames", "write_msh"]


# peak bytes a grain of the step, reading the run included (scripts/bench_export.py at 10^6
# grains: 400 for the VTU; the .msh's closure and streamed writer add 267 a grain from 10^6 to
# 3 x 10^6 grains, 315 at 3 x 10^6 with start-up, was 558), with a margin; the memory guard
# stops an export that cannot fit
PEAK_BYTES_PER_GRAIN = {"vtu": 450, "msh": 300}


_KEY_BITS = 63  # one packed side key: family (2 bits) | offset | position


def check_memory(frame: Frame, what: str) -> None:
    """Refuse, before anything is allocated, a conforming export that would not fit in memory.

    The budget is the machine's (``MemAvailable``) or ``TRISPLIT_MAX_MEMORY_GB``
    (:class:`trisplit.engine.memory.Budget`, as for runs).

    Raises
    ------
    CapacityError
        With the grain count, the estimate, the limit and what to do instead.
    """
    from trisplit.engine.memory import ENV_MAX_MEMORY, Budget

    per = PEAK_BYTES_PER_GRAIN[what]
    need = per * frame.n
    limit, source = Budget().limit()
    if limit is not None and need > limit:
        raise CapacityError(f"conforming {what}: frame {frame.label!r} has {frame.n} grains, about "
                            f"{need / 1e9:.3g} GB ({per} bytes a grain), more than {source} GB allow; "
                            f"export a region (--roi x0,y0,x1,y1), an earlier snapshot (--at), or "
                            f"allow more ({ENV_MAX_MEMORY})")


def conforming_polygons(frame: Frame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(points_mm (p, 2), connectivity, offsets)`` of one CCW polygon per grain.

    ``connectivity[offsets[i-1]:offsets[i]]`` are grain ``i``'s boundary points.

    Examples
    --------
    >>> v = np.array([[[0, 0], [8, 0], [0, 8]], [[4, 4], [8, 8], [8, 0]], [[4, 4], [0, 8], [8, 8]]])
    >>> f = Frame("x", 0, 1.0, v, 3, 1, 1, False, 1.0, 5.0, 5.0, 50.0, None, {})
    >>> pts, conn, offs = conforming_polygons(f)
    >>> offs.tolist()   # the big grain carries the hanging node (4, 4): 4 points
    [4, 7, 10]
    """
    from trisplit.engine.lattice import to_float
    from trisplit.io.export import _conform_nb as _k
    from trisplit.io.export._unique import unique_inverse

    tri = np.array(frame.lattice, dtype=np.int64, order="C")
    n = tri.shape[0]
    common = int(np.bitwise_or.reduce(tri.ravel())) if tri.size else 1
    tz = max((common & -common).bit_length() - 1, 0) if common else 0
    _k.orient_shift(tri, np.int64(tz))  # counter-clockwise, common zero bits dropped
    pts, pid = unique_points(tri.reshape(-1, 2))
    pid = pid.reshape(n, 3)
    omin, omax, pmin, pmax = _k.side_bounds(tri)
    ob, pbits = (int(omax) - int(omin)).bit_length(), (int(pmax) - int(pmin)).bit_length()
    if 2 + ob + pbits > _KEY_BITS:  # too deep for one packed key: (line, position) pairs, lexsorted
        head, pos = _k.side_parts(tri, np.int64(omin), np.int64(pmin))
        del tri
        order = np.lexsort((pos, head))
        sh, sp = head[order], pos[order]
        del head, pos
        keep = np.concatenate([[True], (sh[1:] != sh[:-1]) | (sp[1:] != sp[:-1])])
        del sh, sp
        rank = np.empty(order.size, dtype=np.int64)
        rank[order] = np.cumsum(keep) - 1
        done = order[keep], rank
    else:  # every side endpoint on its line (family, offset, position) as one key: starts, then ends
        key = _k.side_keys(tri, np.int64(omin), np.int64(pmin), np.int64(ob), np.int64(pbits))
        del tri
        done = unique_inverse(key)  # each endpoint's index among the distinct sorted keys
        if done is None:  # key and rank do not pack: the argsort
            tri = _k.orient_shift(np.array(frame.lattice, dtype=np.int64, order="C"), np.int64(tz))
            key = _k.side_keys(tri, np.int64(omin), np.int64(pmin), np.int64(ob), np.int64(pbits))
            del tri
            order = np.argsort(key)
            sk = key[order]
            keep = np.concatenate([[True], sk[1:] != sk[:-1]])
            rank = np.empty(order.size, dtype=np.int64)
            rank[order] = np.cumsum(keep) - 1
            done = order[keep], rank
        del key
    first, rank = done
    del done
    # side s runs from its start's rank to its end's: the endpoints between are on it
    conn, offsets = _k.polygons(rank, first, pid)
    return to_float(pts << tz, frame.S, frame.d0), conn, offsets


def write_conforming_vtu(frame: Frame, out: str | Path) -> Path:
    """Write ``frame`` as VTK_POLYGON cells carrying every boundary vertex, atomically."""
    from trisplit.io.export.vtu import _StreamedCells, field_values

    check_memory(frame, "vtu")
    pts2, conn, offsets = conforming_polygons(frame)
    pts = np.zeros((pts2.shape[0], 3))
    pts[:, :2] = pts2
    comment = (f"trisplit frame {frame.label}, conforming polygons: points in {LENGTH_UNIT} "
               f"(d0 = {frame.d0!r} {LENGTH_UNIT}), stresses as sigma/sigma0")
    return write_unstructured(out, pts, VTK_POLYGON, conn, offsets, _StreamedCells(frame),
                              field_values(frame), comment)


def _closure(frame: Frame):
    """:func:`~trisplit.io.export._conform_nb.nvb_closure` of the frame: pieces, grains, x, y, tz."""
    from trisplit.io.export import _conform_nb as _k

    if 4 * frame.n + 64 >= 2**31:  # int32 piece and point indices (and 32-bit slots)
        raise CapacityError(f"msh: frame {frame.label!r} has {frame.n} grains, more than the "
                            f"{(2**31 - 64) // 4} the closure indexes; export a region (--roi)")
    lat = np.ascontiguousarray(frame.lattice, dtype=np.int64)
    common = int(np.bitwise_or.reduce(lat.ravel())) if lat.size else 1
    tz = max((common & -common).bit_length() - 1, 0) if common else 0
    return (*_k.nvb_closure(lat, np.int64(tz)), tz)


def _points_mm(x: np.ndarray, y: np.ndarray, tz: int, frame: Frame, a: int = 0, b: int | None = None):
    """``(b - a, 2)`` float64 mm of the closure's points ``a..b-1`` (as ``to_float`` of all)."""
    from trisplit.engine.lattice import to_float

    b = x.size if b is None else b
    return to_float(np.stack([x[a:b], y[a:b]], axis=1) << tz, frame.S, frame.d0)


def quality_triangles(frame: Frame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(points_mm (p, 2), triangles (t, 3), grain of each)``: the conforming quality triangulation.

    The smallest conforming newest-vertex-bisection refinement of the tiling
    (:func:`trisplit.io.export._conform_nb.nvb_closure`): each grain is cut,
    by the same altitude bisection as a split, until no vertex hangs on a
    side of its pieces. Every triangle is right-isosceles (angles 45, 45 and
    90 degrees, whatever the grain's neighbours), every hanging node of the
    tiling is a vertex of the triangles on both sides, and the triangles of
    a grain tile it exactly. Counter-clockwise. Indices are int32.

    Examples
    --------
    >>> v = np.array([[[0, 0], [8, 0], [0, 8]], [[4, 4], [8, 8], [8, 0]], [[4, 4], [0, 8], [8, 8]]])
    >>> f = Frame("x", 0, 1.0, v, 3, 1, 1, False, 1.0, 5.0, 5.0, 50.0, None, {})
    >>> pts, tri, grain = quality_triangles(f)
    >>> grain.tolist()   # the big grain is halved at its hanging node (4, 4)
    [0, 1, 2, 0]
    """
    tri, grain, x, y, tz = _closure(frame)
    return _points_mm(x, y, tz, frame), tri, grain


def mesh_quality(points: np.ndarray, tri: np.ndarray) -> dict[str, float]:
    """Minimum and maximum angles (degrees) and aspect ratios of triangles.

    The aspect ratio is the circumradius over twice the inradius, ``R / 2r``:
    1 for an equilateral triangle, ``1 / (2 sqrt 2 - 2) = 1.2071`` for a
    right-isosceles one, unbounded for a sliver. One compiled pass
    (:func:`trisplit.io.export._conform_nb.quality`), no temporaries.

    Examples
    --------
    >>> q = mesh_quality(np.array([[0.0, 0], [1, 0], [0, 1]]), np.array([[0, 1, 2]]))
    >>> round(q["min_angle_deg"], 9), round(q["max_angle_deg"], 9), round(q["max_aspect"], 4)
    (45.0, 90.0, 1.2071)
    """
    from trisplit.io.export import _conform_nb as _k

    lo, hi, amin, amax, below = _k.quality(np.ascontiguousarray(points, dtype=np.float64),
                                           np.ascontiguousarray(tri))
    return {"triangles": int(tri.shape[0]), "min_angle_deg": float(lo), "max_angle_deg": float(hi),
            "min_aspect": float(amin), "max_aspect": float(amax), "under_1_deg": int(below)}


# Gmsh 2.2: version, file type 1 (binary), sizeof(double), then the int 1 (its byte order)
_MSH_HEAD = b"$MeshFormat\n2.2 1 8\n" + np.int32(1).tobytes() + b"\n$EndMeshFormat\n"
_CHUNK = 1 << 20


def write_msh(frame: Frame, out: str | Path, options: ExportOptions) -> list[Path]:
    """Write the conforming quality triangulation as Gmsh 2.2 binary, streamed and atomic.

    Triangles (Gmsh element type 2) carry two tags, physical and elementary,
    both ``level + 1`` of their grain; ``$PhysicalNames`` names the groups
    ``level K``; every field of :data:`~trisplit.io.export.CELL_FIELDS` is an
    ``$ElementData`` block (meshio reads them as cell data). Points in mm.
    ``options.report`` (a dict), when given, gets :func:`mesh_quality`.

    Nodes, elements and data go out in blocks of :data:`_CHUNK`: besides the
    closure (16 bytes a piece, 16 a point) only the point coordinates in mm
    and one cell array at a time are whole arrays.
    """
    from trisplit.io.export.vtu import _StreamedCells
    from trisplit.io.files import atomic_stream

    check_memory(frame, "msh")
    tri, grain, x, y, tz = _closure(frame)
    t, p = tri.shape[0], x.size
    pts = np.empty((p, 2), np.float64)
    for a in range(0, p, _CHUNK):
        pts[a:a + _CHUNK] = _points_mm(x, y, tz, frame, a, min(a + _CHUNK, p))
    del x, y
    if options.report is not None:
        options.report["mesh quality"] = mesh_quality(pts, tri)
    level = np.asarray(frame.cells["level"], dtype=np.int64)
    groups = np.unique(level)
    with atomic_stream(out) as fh:
        fh.write(_MSH_HEAD)
        fh.write(f"$PhysicalNames\n{groups.size}\n".encode())
        for k in groups.tolist():
            fh.write(f'2 {k + 1} "level {k}"\n'.encode())
        fh.write(f"$EndPhysicalNames\n$Nodes\n{p}\n".encode())
        node = np.dtype([("id", "<i4"), ("xyz", "<f8", 3)])
        block = np.zeros(min(_CHUNK, p), node)
        for a in range(0, p, _CHUNK):
            b = min(a + _CHUNK, p)
            part = block[:b - a]
            part["id"] = np.arange(a + 1, b + 1)
            part["xyz"][:, :2] = pts[a:b]
            fh.write(part)
        del pts, block
        # one header (type 2, t elements, 2 tags), then id, physical, elementary, 3 nodes each
        fh.write(f"\n$EndNodes\n$Elements\n{t}\n".encode())
        fh.write(np.array([2, t, 2], "<i4").tobytes())
        block = np.empty((min(_CHUNK, t), 6), "<i4")
        for a in range(0, t, _CHUNK):
            b = min(a + _CHUNK, t)
            part = block[:b - a]
            part[:, 0] = np.arange(a + 1, b + 1)
            part[:, 1] = part[:, 2] = level[grain[a:b]] + 1
            np.add(tri[a:b], 1, out=part[:, 3:])
            fh.write(part)
        fh.write(b"\n$EndElements\n")
        del level, block
        data = np.dtype([("id", "<i4"), ("value", "<f8")])
        block = np.empty(min(_CHUNK, t), data)
        cells = _StreamedCells(frame)
        for name in cells:
            values = cells[name]
            fh.write(f'$ElementData\n1\n"{name}"\n1\n0.0\n3\n0\n1\n{t}\n'.encode())
            for a in range(0, t, _CHUNK):
                b = min(a + _CHUNK, t)
                part = block[:b - a]
                part["id"] = np.arange(a + 1, b + 1)
                part["value"] = values[grain[a:b]]
                fh.write(part)
            del values
            fh.write(b"\n$EndElementData\n")
    return [Path(out)]


def write_conforming_frames(frames: list[Frame], out: str | Path) -> list[Path]:
    """Conforming ``.vtu`` files: one ``.vtu``, or one per frame and a ``.pvd``."""
    from trisplit.io.export.vtu import write_pvd

    out = Path(out)
    if out.suffix.lower() == ".vtu" and len(frames) == 1:
        return [write_conforming_vtu(frames[0], out)]
    pvd = out.with_suffix(".pvd")
    written = [write_conforming_vtu(f, pvd.with_name(f"{pvd.stem}_{f.label}.vtu")) for f in frames]
    written.append(write_pvd([(f.sigma, p.name) for f, p in zip(frames, written)], pvd))
    return written
