"""Validating files: run directories, ``.vtu`` and ``.pvd`` (``trisplit validate``).

Each frame is rebuilt as integer lattice vertices (a run directory stores
them; a ``.vtu``'s float points are mapped back onto the dyadic lattice, and
any point more than a few float64 ulps off it is reported) and checked twice,
independently:

* exactly, in integers, by :func:`trisplit.io.validate.exact.check_lattice`
  (tiling, shapes, areas, contacts and ``C``; O(N log N), any depth);
* by shapely (:mod:`trisplit.io.validate.geometry`): the whole frame up to
  :data:`FULL_BELOW` grains or with ``full=True``, else a random sample
  (:mod:`trisplit.io.validate.sample`). Frames deeper than float64 can hold
  (:func:`~trisplit.engine.lattice.float_exact_level`) skip shapely with a
  note: their float vertices are rounded, so a float check would raise
  false alarms there.

plus checks of the cell data (size from level, ``Pf`` from eq. (13), ids,
parents, birth stress).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from trisplit.errors import RunDirError
from trisplit.io.validate.exact import check_lattice
from trisplit.io.validate.geometry import Report, check_grains
from trisplit.io.validate.sample import DEFAULT_SAMPLE, check_sample

__all__ = ["FULL_BELOW", "DEFAULT_SAMPLE", "check_cell_data", "check_frame", "right_angle_first",
           "snap_to_lattice", "points_to_lattice", "validate_run", "validate_vtu", "validate_path"]

FULL_BELOW = 20_000  # frames with at most this many grains get shapely on every grain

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
                    max_level: int | None, graded: bool = False, rule=None) -> None:
    """Cell data against what it must equal.

    Size from level, Pf from eq. (13) at the frame's stress, unique ids,
    parents, birth stress in ``[0, sigma]``. A ``graded`` start has grains
    of level > 0 born at increment 0 (its initial splits); a mixture's Pf is
    each grain's species' eq. (13), checked with the scene's ``rule``
    (:class:`~trisplit.engine.species.SpeciesRule`), or not at all without it.
    """
    from trisplit.engine.breakage import PaperRule

    level = np.asarray(cells["level"], dtype=np.int64)
    problems = []
    size = np.asarray(cells["size_mm"], dtype=np.float64)
    want = d0 * np.exp2(-0.5 * level)
    bad = np.flatnonzero(np.abs(size - want) > _REL * want)
    if bad.size:
        problems.append(f"{bad.size} size_mm != d0*2**(-k/2) (first #{bad[0]})")
    # a rule with no per-grain Pf writes no such array (older files: all NaN)
    pf = np.asarray(cells.get("failure_probability", np.full(level.size, np.nan)), dtype=np.float64)
    undefined = pf.size > 0 and bool(np.isnan(pf).all())
    if undefined:
        bad = np.empty(0, dtype=np.int64)
    elif "species" in cells:
        bad = np.empty(0, dtype=np.int64)
        if rule is None:
            report.notes.append("failure_probability not checked: a mixture's species "
                                "parameters are not in the file (validate the run directory)")
        else:
            want = rule.probability(level, cells["coordination"], sigma, cells["species"])
            bad = np.flatnonzero(~(np.abs(pf - want) <= _REL * np.maximum(want, 1e-300)))
    else:
        want = PaperRule(m, a, max_level).probability(level, cells["coordination"], sigma)
        bad = np.flatnonzero(~(np.abs(pf - want) <= _REL * np.maximum(want, 1e-300)))
    if bad.size:
        problems.append(f"{bad.size} failure_probability != eq. (13) at sigma {sigma:.6g} "
                        f"(first #{bad[0]})")
    ids = np.asarray(cells["grain_id"], dtype=np.int64)
    sid = np.sort(ids)
    repeated = int(np.count_nonzero(sid[1:] == sid[:-1]))
    if repeated:
        problems.append(f"{repeated} repeated grain_id")
    parent = np.asarray(cells["parent_id"], dtype=np.int64)
    bad = np.flatnonzero(((parent < 0) != (level == 0)) | (parent >= ids))
    if bad.size:
        problems.append(f"{bad.size} parent_id inconsistent with level/grain_id (first #{bad[0]})")
    birth = np.asarray(cells["birth_stress"], dtype=np.float64)
    initial = (birth == 0) >= (level == 0) if graded else (birth == 0) == (level == 0)
    bad = np.flatnonzero(~((birth >= 0) & (birth <= sigma) & initial))
    if bad.size:
        problems.append(f"{bad.size} birth_stress outside [0, sigma] or 0 on a split grain "
                        f"(first #{bad[0]})")
    report.add("cell data consistent", "; ".join(problems) or None)


def check_frame(lattice, cells, nx, ny, S, periodic, d0, sigma, m, a, max_level, full=False,
                sample=DEFAULT_SAMPLE, seed=0, inplace=False, graded=False, rule=None) -> Report:
    """Every check of one frame: exact, shapely (all or a sample), cell data.

    ``lattice`` is ``(n, 3, 2)`` int64 in units with ``d0 = 2**S``; with
    ``inplace`` its vertices are reordered (same triangles) instead of copied.
    """
    from trisplit.engine.lattice import float_exact_level, to_float

    lattice = np.asarray(lattice, dtype=np.int64)
    levels = np.asarray(cells["level"], dtype=np.int64)
    report = check_lattice(lattice, levels, cells["coordination"], nx, ny, S, periodic, inplace=inplace)
    n = lattice.shape[0]
    if n == 0:
        return report
    kmax = int(levels.max())
    if kmax > float_exact_level(nx, ny):
        report.notes.append(f"shapely skipped: level-{kmax} vertices need more bits than float64 "
                            f"holds (exact to level {float_exact_level(nx, ny)}); the exact "
                            f"integer checks above cover every depth")
    elif full or n <= FULL_BELOW:
        verts = to_float(lattice, S, 1.0)
        sub = check_grains(right_angle_first(verts), levels, cells["coordination"], nx, ny, periodic)
        for name, failure in sub.checks.items():
            if name not in ("grains present", "C >= 3"):
                report.add(f"shapely: {name}", failure)
    else:  # floats for the sampled grains only
        check_sample(report, lattice, cells["coordination"], nx, ny, periodic, sample, seed, S=S)
    check_cell_data(report, cells, d0, sigma, m, a, max_level, graded, rule)
    return report


def _check_tetrahedra(f, full: bool, sample: int, rule=None) -> Report:
    """Exact checks of a frame of tetrahedra; contacts through ``C`` (the recorded against the recomputed)."""
    from trisplit.io.validate.tetrahedra import check_tetrahedra

    box = np.array([f.nx, f.ny, f.nz], np.int64) << f.S
    return check_tetrahedra(f.lattice, f.cells["level"], f.S, box, f.cells["coordination"],
                            periodic=f.periodic)


def _check_triangles(f, full: bool, sample: int, rule=None) -> Report:
    return check_frame(f.lattice, f.cells, f.nx, f.ny, f.S, f.periodic, f.d0, f.sigma, f.m,
                       f.a, f.max_level, full, sample, inplace=True, graded=f.graded, rule=rule)


# the checks of a frame, by the name of its grains' geometry (trisplit.engine.geometry)
_FRAME_CHECKS = {"triangles": _check_triangles, "tetrahedra": _check_tetrahedra}


def _cost(n: int, full: bool, sample: int) -> float:
    """Seconds a frame's checks take, roughly (10^6 grains: ~1 us a grain exact, 80 us shapely)."""
    return 1e-6 * n + 8e-5 * (n if full or n <= FULL_BELOW else sample)


def validate_run(run, at: str = "all", full: bool = False,
                 sample: int = DEFAULT_SAMPLE) -> dict[str, Report]:
    """Check every frame of a run (``at`` as in ``trisplit export``), in either dimension.

    ``run`` is a :class:`~trisplit.model.run.Run` (in memory or read back)
    or a run directory. The final state is also checked against the run's
    summary: grain count and counts per level.
    """
    from trisplit.io.export._load import load_frames
    from trisplit.io.rundir import RunDir
    from trisplit.model.run import Run

    out: dict[str, Report] = {}
    summary = run.summary if isinstance(run, Run) else RunDir(run).read_summary()
    rule = None
    if summary.get("scene", {}).get("species"):  # a mixture: eq. (13) per species
        from trisplit.engine.geometry import geometry_of
        from trisplit.model.scene import Scene

        scene = Scene.from_dict(summary["scene"])
        rule = geometry_of(scene).rule(scene)
    frames = load_frames(run, at)
    # frames are checked on two threads (the compiled kernels and shapely release the GIL),
    # the costliest first so the rest share the other thread; reports in the frames' order
    with ThreadPoolExecutor(min(2, os.cpu_count() or 1)) as pool:
        futures = {id(f): pool.submit(_FRAME_CHECKS[f.geometry.name], f, full, sample, rule)
                   for f in sorted(frames, key=lambda f: -_cost(f.n, full, sample))}
        reports = [futures[id(f)].result() for f in frames]
    for f, rep in zip(frames, reports):
        if f.label == "last":
            want = summary.get("level_counts")
            have = np.bincount(np.asarray(f.cells["level"], dtype=np.int64)).tolist() if f.n else []
            same = f.n == summary.get("grains") and (want is None or have == want)
            rep.add("grains match summary.json", None if same else
                    f"{f.n} grains, per level {have}; summary.json: {summary.get('grains')}, {want}")
        out[f"{f.label} (increment {f.increment}, {f.n} grains)"] = rep
    return out


_FIELDS = ("d0_mm", "nx", "ny", "periodic", "sigma", "m", "a", "max_level")


def points_to_lattice(pts_d0: np.ndarray, kmax: int, span: int) -> tuple[np.ndarray, int, np.ndarray] | None:
    """Float points (units of ``d0``) back to integers on the lattice of depth ``kmax``.

    Level-``k`` vertices are multiples of ``2**-(k//2 + 1)`` d0, so with
    ``S = kmax//2 + 1`` they are integers. A file in mm divided by ``d0`` is
    off by a few ulps; a point further than eight ulps of the specimen's
    span (about ``1e-14`` d0 for 5 x 5 squares, far below any lattice step)
    from an integer is reported as off the lattice. Returns ``(lattice, S,
    off)`` with ``off`` the indices of such points, or None where float64
    cannot resolve the lattice (deeper than
    :func:`~trisplit.engine.lattice.float_exact_level`).
    """
    S = int(kmax) // 2 + 1
    if S > 52:  # no float64 resolves that lattice (and ldexp would overflow)
        return None
    tol = np.ldexp(8.0 * max(int(span), 1), S - 52)
    if tol >= 0.25:
        return None
    scaled = np.ldexp(np.asarray(pts_d0, dtype=np.float64), S)
    ints = np.round(scaled)
    np.subtract(scaled, ints, out=scaled)  # in place: |scaled - ints| without two more copies
    np.abs(scaled, out=scaled)
    off = np.flatnonzero(np.any(scaled > tol, axis=1))
    del scaled
    return ints.astype(np.int64), S, off


def _field(mesh, path, name, kind):
    value = np.asarray(mesh.field_data[name]).reshape(-1)
    v = float(value[0]) if value.size else float("nan")
    ok = np.isfinite(v) and (v > 0 if name == "d0_mm" else v >= 0 if kind is float else v == int(v))
    if not ok or (name in ("nx", "ny") and v < 1):
        raise RunDirError(f"{str(path)!r}: expected field {name} "
                          f"{'> 0' if name in ('d0_mm', 'nx', 'ny') else 'finite'}, got {v!r}")
    return kind(v)


def _compressed(path) -> bool:
    """Whether a VTU's header names a compressor (meshio would inflate it unbounded)."""
    with open(path, "rb") as fh:
        return b"compressor=" in fh.read(4096)


def validate_vtu(path, full: bool = False, sample: int = DEFAULT_SAMPLE) -> Report:
    """Check a ``.vtu`` written by ``trisplit export`` (read with meshio).

    Raises :class:`~trisplit.errors.RunDirError` (one line) for a file whose
    structure cannot describe grains: a cell index past the point count, a
    ``d0_mm`` that is not a positive number, and the like. An unreadable or
    truncated file is a failed check ("readable VTU").
    """
    import meshio.vtu

    from trisplit.io.export._load import CELL_FIELDS
    from trisplit.io.files import check_regular, guard_bytes
    from trisplit.io.validate.vtu_read import read_trisplit_vtu

    try:  # the one checked reader: a regular file (never a FIFO or a device), within the guard
        size = check_regular(path)
    except (OSError, ValueError) as exc:
        raise RunDirError(f"{str(path)!r}: {exc}") from None
    report = Report()
    try:  # trisplit's own layout read lean; any other file (or a damaged one) by meshio
        mesh = read_trisplit_vtu(path)
        if mesh is None:
            guard = guard_bytes()
            if guard is not None and 1100 * size > guard and _compressed(path):
                raise MemoryError(f"a compressed VTU not of trisplit's layout that may inflate "
                                  f"past the memory guard ({guard} bytes)")
            mesh = meshio.vtu.read(str(path))  # meshio.read would sys.exit
    except Exception as exc:  # meshio raises ReadError, ParseError, ValueError, zlib.error...
        report.add("readable VTU", f"{type(exc).__name__}: {exc}".strip()[:200])
        return report
    report.add("readable VTU", None)
    if any(b.type == "tetra" for b in mesh.cells):  # a 3D run's (trisplit.io.validate.tetrahedra)
        from trisplit.io.validate.tetrahedra import validate_vtu3

        report.checks.update(validate_vtu3(mesh).checks)
        return report
    if any(b.type == "polygon" for b in mesh.cells):  # --conforming (trisplit.io.validate.conforming)
        from trisplit.io.validate.conforming import validate_polygons

        sub = validate_polygons(mesh, path, full, sample)
        report.checks.update(sub.checks)
        report.notes.extend(sub.notes)
        return report
    tri = [b.data for b in mesh.cells if b.type == "triangle"]
    other = sorted({b.type for b in mesh.cells if b.type != "triangle"})
    names = set(mesh.cell_data)
    required = [k for k in CELL_FIELDS if k not in ("failure_probability", "species")]
    missing = [k for k in required if k not in names] + [k for k in _FIELDS if k not in mesh.field_data]
    problem = ((f"cell types {other} besides triangle; " if other else "") +
               (f"missing arrays {missing}" if missing else "")).strip("; ")
    report.add("triangles with trisplit arrays", problem or (None if tri else "no triangle cells"))
    if problem or not tri:
        return report
    tri = np.concatenate(tri).astype(np.int64)
    pts = np.asarray(mesh.points, dtype=np.float64)
    if tri.size and (tri.min() < 0 or tri.max() >= pts.shape[0]):
        raise RunDirError(f"{str(path)!r}: expected cell point indices in 0..{pts.shape[0] - 1}, "
                          f"got {int(tri.min())}..{int(tri.max())}")
    cells = {k: (mesh.cell_data[k][0] if len(mesh.cell_data[k]) == 1 else np.concatenate(mesh.cell_data[k]))
             for k in CELL_FIELDS if k in names}  # one block: the array itself, not a copy
    if any(v.shape[0] != tri.shape[0] for v in cells.values()):
        raise RunDirError(f"{str(path)!r}: expected one value per cell in every cell array, got "
                          f"lengths {sorted({v.shape[0] for v in cells.values()})} for {tri.shape[0]} cells")
    kinds = {"d0_mm": float, "sigma": float, "m": float, "a": float}
    fd = {k: _field(mesh, path, k, kinds.get(k, int)) for k in _FIELDS}
    if "graded" in mesh.field_data:  # a graded or mixed start (written only then)
        fd["graded"] = _field(mesh, path, "graded", int)
    nx, ny, d0 = fd["nx"], fd["ny"], fd["d0_mm"]
    level = np.asarray(cells["level"])
    if level.size and (not np.issubdtype(level.dtype, np.integer) or level.min() < 0):
        raise RunDirError(f"{str(path)!r}: expected integer levels >= 0, got {level.dtype} "
                          f"{level.min()!r}..{level.max()!r}")
    flat = pts.shape[1] == 2 or not np.any(pts[:, 2])
    report.add("points at z = 0", None if flat else f"{int(np.count_nonzero(pts[:, 2]))} point(s) off z = 0")
    kmax = int(level.max()) if level.size else 0
    pts_d0 = pts[:, :2] / d0
    del pts, mesh  # the file's arrays are in tri, cells and pts_d0 now
    mapped = points_to_lattice(pts_d0, kmax, max(nx, ny))
    del pts_d0
    max_level = fd["max_level"]
    if mapped is None:
        from trisplit.engine.lattice import max_level as deepest
        from trisplit.engine.lattice import scale_exponent

        limit = deepest(scale_exponent(nx, ny))
        report.add("levels within the lattice depth", None if kmax <= limit else
                   f"level {kmax} is deeper than the {nx} x {ny} specimen's exact lattice holds ({limit})")
        report.notes.append(f"geometry not checked: level-{kmax} points need more bits than "
                            f"float64 holds; validate the run directory (exact integers) instead")
        check_cell_data(report, cells, d0, fd["sigma"], fd["m"], fd["a"],
                        None if max_level < 0 else max_level, bool(fd.get("graded", 0)))
        return report
    lattice, S, off = mapped
    report.add("points on the lattice", None if off.size == 0 else
               f"{off.size} point(s) off the dyadic lattice of level {kmax} (first point #{int(off[0])})")
    verts = lattice[tri]
    del lattice, tri
    sub = check_frame(verts, cells, nx, ny, S, bool(fd["periodic"]), d0, fd["sigma"], fd["m"],
                      fd["a"], None if max_level < 0 else max_level, full, sample, inplace=True,
                      graded=bool(fd.get("graded", 0)))
    report.checks.update(sub.checks)
    report.notes.extend(sub.notes)
    return report


def validate_path(path, at: str = "all", full: bool = False,
                  sample: int = DEFAULT_SAMPLE) -> dict[str, Report]:
    """Check a run directory, a ``.vtu`` or a ``.pvd``; one report per frame.

    Raises :class:`~trisplit.errors.RunDirError` for a path that is none of these.
    """
    import xml.etree.ElementTree as ET
    from pathlib import Path

    p = Path(path)
    if p.is_dir():
        return validate_run(p, at, full, sample)
    if not p.is_file():
        got = "a device, FIFO or socket" if p.exists() else "no such path"
        raise RunDirError(f"{str(p)!r}: expected a run directory, a .vtu or a .pvd, got {got}")
    if p.suffix.lower() == ".vtu":
        return {p.name: validate_vtu(p, full, sample)}
    if p.suffix.lower() == ".pvd":
        from trisplit.io.files import read_bytes

        try:  # the one checked reader: a regular file of at most 64 MiB
            files = [d.attrib["file"] for d in ET.fromstring(read_bytes(p)).iter("DataSet")]
        except (ET.ParseError, KeyError, OSError, ValueError) as exc:
            raise RunDirError(f"{str(p)!r}: expected a ParaView collection, got {exc}") from None
        if not files:
            raise RunDirError(f"{str(p)!r}: expected DataSet entries, got none")
        return {f: validate_vtu(p.parent / f, full, sample) for f in files}
    raise RunDirError(f"{str(p)!r}: expected a run directory, a .vtu or a .pvd, "
                      f"got a {p.suffix or 'plain'} file")
