"""A conforming mesh of the tiling, for finite-element and DEM codes.

The tiling has hanging nodes: a split puts the midpoint ``M`` of a
hypotenuse on the neighbour's side, so as triangles the grains do not form a
conforming mesh (``shapely.coverage_is_valid`` is False on them). Here each
grain becomes a polygon carrying every vertex that lies on its boundary, in
counter-clockwise order, so two neighbours share exactly the same boundary
points along their common side:

* ``trisplit export --conforming --format vtu``: one ``VTK_POLYGON`` cell per
  grain, with the usual cell data (:data:`~trisplit.io.export.CELL_FIELDS`);
* ``--format msh`` (Gmsh 4.1, through meshio): the same polygons
  triangulated by a fan from each grain's centroid (a point added per grain;
  every boundary segment gets its own triangle, none degenerate), with the
  grain's data on each of its triangles and ``gmsh:physical`` = level + 1.

Vertices on a side are found from the geometry alone, as in the exact
validation: every side's endpoints are put on their supporting line
(family and offset), sorted by position; the points of a side are the
endpoints on its line between its own two, all of them exact integers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trisplit.errors import CapacityError, ExportError
from trisplit.io.export._load import LENGTH_UNIT, Frame
from trisplit.io.export._registry import ExportOptions
from trisplit.io.export._unique import unique_points
from trisplit.io.export.vtk_xml import VTK_POLYGON, write_unstructured
from trisplit.io.files import atomic_write

__all__ = ["PEAK_BYTES_PER_GRAIN", "check_memory", "conforming_polygons", "fan_triangles",
           "write_conforming_vtu", "write_conforming_frames",
           "write_msh"]


# peak bytes a grain of the step, reading the run included (scripts/bench_export.py at 10^6
# grains: 400 for the VTU, 1271 for the .msh, mostly meshio's writer), with a margin; the
# memory guard stops an export that cannot fit
PEAK_BYTES_PER_GRAIN = {"vtu": 450, "msh": 1350}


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
    if 2 + ob + pbits > 63:
        raise ExportError(f"frames this deep (level {int(np.max(frame.cells['level']))}) "
                          f"are beyond the 63-bit line keys of the conforming mesh", argument="conforming")
    # every side endpoint on its line (family, offset, position) as one key: starts, then ends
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
    first, rank = done
    del key, done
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


def fan_triangles(points: np.ndarray, conn: np.ndarray, offsets: np.ndarray):
    """Centroid-fan triangulation: ``(points + centroids, (t, 3) triangles, grain of each)``."""
    n = offsets.size
    sizes = np.diff(np.concatenate([[0], offsets]))
    grain = np.repeat(np.arange(n), sizes)
    cent = np.zeros((n, points.shape[1]))
    for d in range(points.shape[1]):
        cent[:, d] = np.bincount(grain, weights=points[conn, d], minlength=n) / sizes
    nxt = np.arange(conn.size) + 1
    nxt[offsets - 1] = offsets - sizes     # each polygon's last point wraps to its first
    tri = np.stack([conn, conn[nxt], points.shape[0] + grain], axis=1)
    return np.concatenate([points, cent]), tri, grain


def write_msh(frame: Frame, out: str | Path, options: ExportOptions) -> list[Path]:
    """Write the conforming mesh, fan-triangulated, as Gmsh 4.1 (meshio), atomically."""
    import tempfile

    import meshio

    from trisplit.io.export.vtu import cell_arrays

    check_memory(frame, "msh")
    pts2, conn, offsets = conforming_polygons(frame)
    pts, tri, grain = fan_triangles(pts2, conn, offsets)
    pts3 = np.zeros((pts.shape[0], 3))
    pts3[:, :2] = pts
    cells = {k: [v[grain]] for k, v in cell_arrays(frame).items()}
    level = np.asarray(frame.cells["level"], dtype=np.int64)[grain]
    cells["gmsh:physical"] = [(level + 1).astype(np.int32)]
    cells["gmsh:geometrical"] = [(level + 1).astype(np.int32)]
    mesh = meshio.Mesh(pts3, [("triangle", tri)], cell_data=cells)
    with tempfile.TemporaryDirectory(prefix="trisplit-msh-") as tmp:
        scratch = Path(tmp) / "mesh.msh"
        meshio.write(scratch, mesh, file_format="gmsh", binary=True)
        return [atomic_write(out, scratch.read_bytes())]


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
