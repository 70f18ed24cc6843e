"""Validating files: run directories, ``.vtu`` and ``.pvd`` (``trisplit validate``).

Each frame is rebuilt as vertex arrays and handed to the independent shapely
checks of :mod:`trisplit.io.validate.geometry`, plus checks of the cell data (size from
level, ``Pf`` from eq. (13), ids, parents, birth stress).
"""

from __future__ import annotations

import numpy as np

from trisplit.io.validate.geometry import Report, check_grains

__all__ = ["check_cell_data", "right_angle_first", "snap_to_lattice", "validate_run",
           "validate_vtu", "validate_path"]

_REL = 1e-12  # relative agreement of recomputed float cell data (sizes, Pf)


def right_angle_first(verts: np.ndarray) -> np.ndarray:
    """Reorder each triangle so the vertex opposite its longest side comes first.

    ``verts`` is ``(n, 3, 2)``; a VTU cell does not say which vertex is ``R``.
    """
    v = np.asarray(verts, dtype=np.float64)
    opp = np.stack([np.sum((v[:, 2] - v[:, 1]) ** 2, axis=1),
                    np.sum((v[:, 0] - v[:, 2]) ** 2, axis=1),
                    np.sum((v[:, 1] - v[:, 0]) ** 2, axis=1)], axis=1)
    r = np.argmax(opp, axis=1)
    order = (r[:, None] + np.arange(3)[None, :]) % 3
    return np.take_along_axis(v, order[:, :, None], axis=1)


def snap_to_lattice(verts_d0: np.ndarray, max_level: int, span: int) -> tuple[np.ndarray, bool]:
    """Round float vertices (units of ``d0``) to the dyadic grid of ``max_level``.

    Vertices of grains down to level ``k`` lie on multiples of
    ``2**-(k//2 + 1)``; a file in mm divided by a non-dyadic ``d0`` is off by
    a few ulps, which this undoes by rounding to a grid four times finer, so a
    vertex moved by more than an eighth of the finest lattice step is still
    seen as moved. Returns ``(verts, snapped)``; no snapping (``False``)
    where float64 cannot resolve that grid for a specimen of ``span`` squares.

    Examples
    --------
    >>> v, ok = snap_to_lattice(np.array([0.1 / 0.2, 0.3 / 0.6]), max_level=2, span=5)
    >>> v.tolist(), ok
    ([0.5, 0.5], True)
    """
    e = int(max_level) // 2 + 3
    if 2.0 ** -e <= 16 * max(int(span), 1) * 2.0 ** -52:
        return np.asarray(verts_d0, dtype=np.float64), False
    return np.ldexp(np.round(np.ldexp(verts_d0, e)), -e), True


def check_cell_data(report: Report, cells: dict, d0: float, sigma: float, m: float, a: float,
                    max_level: int | None) -> None:
    """Cell data against what it must equal.

    Size from level, Pf from eq. (13) at the frame's stress, unique ids,
    parents, birth stress in ``[0, sigma]``.
    """
    from trisplit.engine.breakage import PaperRule

    level = np.asarray(cells["level"], dtype=np.int64)
    problems = []
    size = np.asarray(cells["size_mm"], dtype=np.float64)
    want = d0 * np.exp2(-0.5 * level)
    bad = np.flatnonzero(np.abs(size - want) > _REL * want)
    if bad.size:
        problems.append(f"{bad.size} size_mm != d0*2**(-k/2) (first #{bad[0]})")
    pf = np.asarray(cells["failure_probability"], dtype=np.float64)
    want = PaperRule(m, a, max_level).probability(level, cells["coordination"], sigma)
    undefined = pf.size > 0 and bool(np.isnan(pf).all())  # a rule with no per-grain Pf
    bad = np.empty(0, dtype=np.int64) if undefined else \
        np.flatnonzero(~(np.abs(pf - want) <= _REL * np.maximum(want, 1e-300)))
    if bad.size:
        problems.append(f"{bad.size} failure_probability != eq. (13) at sigma {sigma:.6g} "
                        f"(first #{bad[0]})")
    ids = np.asarray(cells["grain_id"], dtype=np.int64)
    if np.unique(ids).size != ids.size:
        problems.append(f"{ids.size - np.unique(ids).size} repeated grain_id")
    parent = np.asarray(cells["parent_id"], dtype=np.int64)
    bad = np.flatnonzero(((parent < 0) != (level == 0)) | (parent >= ids))
    if bad.size:
        problems.append(f"{bad.size} parent_id inconsistent with level/grain_id (first #{bad[0]})")
    birth = np.asarray(cells["birth_stress"], dtype=np.float64)
    bad = np.flatnonzero(~((birth >= 0) & (birth <= sigma) & ((birth == 0) == (level == 0))))
    if bad.size:
        problems.append(f"{bad.size} birth_stress outside [0, sigma] or 0 on a split grain "
                        f"(first #{bad[0]})")
    report.add("cell data consistent", "; ".join(problems) or None)


def _check_frame(verts_d0, cells, nx, ny, periodic, d0, sigma, m, a, max_level) -> Report:
    report = check_grains(verts_d0, cells["level"], cells["coordination"], nx, ny, periodic)
    if "C >= 3" not in report.checks:  # check_grains stops early on an empty frame
        return report
    check_cell_data(report, cells, d0, sigma, m, a, max_level)
    return report


def validate_run(run_dir, at: str = "all") -> dict[str, Report]:
    """Check every frame of a run directory (``at`` as in ``trisplit export``).

    The final state is also checked against ``summary.json``: grain count and
    counts per level.
    """
    from trisplit.io.export._load import load_frames
    from trisplit.io.export.vtu3d import is_3d
    from trisplit.io.rundir import RunDir

    if is_3d(run_dir):  # tetrahedra (trisplit.io.validate.three)
        from trisplit.io.validate.three import validate_run3

        return validate_run3(run_dir, at)
    out: dict[str, Report] = {}
    summary = RunDir(run_dir).read_summary()
    for f in load_frames(run_dir, at):
        rep = _check_frame(f.verts_d0(), f.cells, f.nx, f.ny, f.periodic, f.d0, f.sigma, f.m,
                           f.a, f.max_level)
        if f.label == "last":
            want = summary.get("level_counts")
            have = np.bincount(np.asarray(f.cells["level"], dtype=np.int64)).tolist() if f.n else []
            same = f.n == summary.get("grains") and (want is None or have == want)
            rep.add("grains match summary.json", None if same else
                    f"{f.n} grains, per level {have}; summary.json: {summary.get('grains')}, {want}")
        out[f"{f.label} (increment {f.increment}, {f.n} grains)"] = rep
    return out


_FIELDS = ("d0_mm", "nx", "ny", "periodic", "sigma", "m", "a", "max_level")


def validate_vtu(path) -> Report:
    """Check a ``.vtu`` written by ``trisplit export`` (read with meshio)."""
    import meshio.vtu

    from trisplit.io.export._load import CELL_FIELDS

    report = Report()
    try:
        mesh = meshio.vtu.read(str(path))  # meshio.read would sys.exit on a bad file
    except Exception as exc:  # meshio raises ReadError, ParseError, ValueError, zlib.error...
        report.add("readable VTU", f"{type(exc).__name__}: {exc}".strip()[:200])
        return report
    report.add("readable VTU", None)
    if any(b.type == "tetra" for b in mesh.cells):  # a 3D run's (trisplit.io.validate.three)
        from trisplit.io.validate.three import validate_vtu3

        report.checks.update(validate_vtu3(mesh).checks)
        return report
    tri = [b.data for b in mesh.cells if b.type == "triangle"]
    other = sorted({b.type for b in mesh.cells if b.type != "triangle"})
    names = set(mesh.cell_data)
    missing = [k for k in CELL_FIELDS if k not in names] + [k for k in _FIELDS if k not in mesh.field_data]
    problem = ((f"cell types {other} besides triangle; " if other else "") +
               (f"missing arrays {missing}" if missing else "")).strip("; ")
    report.add("triangles with trisplit arrays", problem or (None if tri else "no triangle cells"))
    if problem or not tri:
        return report
    tri = np.concatenate(tri)
    cells = {k: np.concatenate(mesh.cell_data[k]) for k in CELL_FIELDS}
    fd = {k: np.asarray(mesh.field_data[k]).reshape(-1)[0].item() for k in _FIELDS}
    nx, ny, d0 = int(fd["nx"]), int(fd["ny"]), float(fd["d0_mm"])
    pts = np.asarray(mesh.points, dtype=np.float64)
    flat = pts.shape[1] == 2 or not np.any(pts[:, 2])
    report.add("points at z = 0", None if flat else f"{int(np.count_nonzero(pts[:, 2]))} point(s) off z = 0")
    kmax = int(np.max(cells["level"])) if tri.size else 0
    verts, _ = snap_to_lattice(pts[tri][:, :, :2] / d0, kmax, max(nx, ny))
    max_level = None if int(fd["max_level"]) < 0 else int(fd["max_level"])
    sub = _check_frame(right_angle_first(verts), cells, nx, ny, bool(fd["periodic"]), d0,
                       float(fd["sigma"]), float(fd["m"]), float(fd["a"]), max_level)
    report.checks.update(sub.checks)
    return report


def validate_path(path, at: str = "all") -> dict[str, Report]:
    """Check a run directory, a ``.vtu`` or a ``.pvd``; one report per frame.

    Raises :class:`~trisplit.errors.RunDirError` for a path that is none of these.
    """
    import xml.etree.ElementTree as ET
    from pathlib import Path

    from trisplit.errors import RunDirError

    p = Path(path)
    if p.is_dir():
        return validate_run(p, at)
    if not p.is_file():
        raise RunDirError(f"{str(p)!r}: expected a run directory, a .vtu or a .pvd, got no such path")
    if p.suffix.lower() == ".vtu":
        return {p.name: validate_vtu(p)}
    if p.suffix.lower() == ".pvd":
        try:
            files = [d.attrib["file"] for d in ET.parse(p).getroot().iter("DataSet")]
        except (ET.ParseError, KeyError) as exc:
            raise RunDirError(f"{str(p)!r}: expected a ParaView collection, got {exc}") from None
        if not files:
            raise RunDirError(f"{str(p)!r}: expected DataSet entries, got none")
        return {f: validate_vtu(p.parent / f) for f in files}
    raise RunDirError(f"{str(p)!r}: expected a run directory, a .vtu or a .pvd, "
                      f"got a {p.suffix or 'plain'} file")
