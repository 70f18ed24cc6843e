"""Issue 26, items 1-2: Gmsh itself opens the .msh; its triangulation conforms with angles >= 45 degrees."""

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from export_helpers import make_run
from trisplit.cli.main import main
from trisplit.io.export import export, load_frames
from trisplit.io.export.conforming import conforming_polygons, mesh_quality, quality_triangles


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return make_run(tmp_path_factory.mktemp("run"))


@pytest.fixture(scope="module")
def last(run):
    (frame,) = load_frames(run, "last")
    return frame


@pytest.fixture(scope="module")
def msh(run, tmp_path_factory):
    report = {}
    (path,) = export(run, "msh", out=tmp_path_factory.mktemp("msh") / "c.msh", report=report)
    return path, report


def test_gmsh_opens_the_msh_with_one_physical_group_per_level_tagged_level_plus_one(msh, last):
    gmsh = pytest.importorskip("gmsh")
    import meshio

    path, _ = msh
    mesh = meshio.read(path)
    level = mesh.cell_data["level"][0]
    gmsh.initialize(["gmsh", "-v", "0"])  # no signal handler taken, no terminal output
    try:
        gmsh.open(str(path))
        types, tags, _ = gmsh.model.mesh.getElements(2)
        assert [int(t) for t in types] == [2]  # triangles only
        assert len(tags[0]) == len(level) == mesh_quality(*quality_triangles(last)[:2])["triangles"]
        groups = gmsh.model.getPhysicalGroups(2)
        assert sorted(g for _, g in groups) == sorted(np.unique(last.cells["level"]) + 1)
        seen = 0
        for _, g in groups:
            assert gmsh.model.getPhysicalName(2, g) == f"level {g - 1}"
            for entity in gmsh.model.getEntitiesForPhysicalGroup(2, g):
                _, etags, _ = gmsh.model.mesh.getElements(2, entity)
                e = np.asarray(etags[0], dtype=np.int64)
                assert np.all(level[e - 1] == g - 1)  # the element's tag is its grain's level + 1
                seen += e.size
        assert seen == len(level)
    finally:
        gmsh.finalize()


def test_msh_cell_data_reads_back_per_grain_with_meshio(msh, last):
    import meshio

    mesh = meshio.read(msh[0])
    gid = mesh.cell_data["grain_id"][0]
    assert set(gid.tolist()) == set(last.cells["grain_id"].tolist())
    assert np.array_equal(mesh.cell_data["gmsh:physical"][0], mesh.cell_data["level"][0] + 1)
    assert np.array_equal(mesh.cell_data["gmsh:geometrical"][0], mesh.cell_data["level"][0] + 1)


def _edges(tri):
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)


def test_quality_triangulation_conforms_tiles_each_grain_and_bounds_the_angles(last):
    pts, tri, grain = quality_triangles(last)
    q = mesh_quality(pts, tri)
    # the bound: every piece right-isosceles (the fan of main had 0.0045 degrees)
    assert q["min_angle_deg"] >= 45 - 1e-9 and q["max_angle_deg"] <= 90 + 1e-9
    assert q["max_aspect"] <= 1 / (2 * 2**0.5 - 2) + 1e-9 and q["under_1_deg"] == 0
    assert len(np.unique(pts, axis=0)) == len(pts)
    # conforming: an edge is shared by two triangles, or lies on the specimen's outline
    edges, count = _edges(tri)
    assert count.max() == 2
    W, H = last.nx * last.d0, last.ny * last.d0
    a, b = pts[edges[count == 1, 0]], pts[edges[count == 1, 1]]
    on = ((a[:, 0] == b[:, 0]) & np.isin(a[:, 0], [0, W])) | ((a[:, 1] == b[:, 1]) & np.isin(a[:, 1], [0, H]))
    assert on.all()
    # each grain's triangles tile it: the areas sum to the grain's
    p = pts[tri]
    area = 0.5 * ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
                  - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0]))
    assert area.min() > 0  # counter-clockwise
    grain_area = 0.5 * np.asarray(last.cells["size_mm"]) ** 2
    assert np.allclose(np.bincount(grain, area, minlength=last.n), grain_area, rtol=1e-12, atol=0)
    # every hanging node of the tiling is a vertex of the triangles of both its grains
    ppts, conn, offs = conforming_polygons(last)
    owner = np.repeat(np.arange(last.n), np.diff(np.concatenate([[0], offs])))
    mine = {(g, tuple(x)) for g, x in zip(grain.repeat(3).tolist(), pts[tri.ravel()].tolist())}
    assert {(g, tuple(x)) for g, x in zip(owner.tolist(), ppts[conn].tolist())} <= mine


def test_p1_laplace_reproduces_a_linear_field_exactly_on_the_msh(last):
    """The patch test: on a conforming mesh P1 is exact for u = x (a hanging node breaks it)."""
    pts, tri, _ = quality_triangles(last)
    p = pts[tri]
    area = 0.5 * np.abs((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
                        - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0]))
    # gradients of the hat functions: rot90 of the opposite edge / (2 area)
    g = np.stack([p[:, 2] - p[:, 1], p[:, 0] - p[:, 2], p[:, 1] - p[:, 0]], axis=1)
    k = np.einsum("tik,tjk->tij", g, g) / (4 * area[:, None, None])
    K = sp.coo_matrix((k.ravel(), (np.repeat(tri, 3, axis=1).ravel(), np.tile(tri, 3).ravel())),
                      shape=(len(pts),) * 2).tocsr()
    W, H = last.nx * last.d0, last.ny * last.d0
    x = pts[:, 0]
    fixed = np.isin(pts[:, 0], [0, W]) | np.isin(pts[:, 1], [0, H])
    free = ~fixed
    u = x.copy()
    u[free] = spsolve(K[free][:, free].tocsc(), -K[free][:, fixed] @ x[fixed])
    assert np.abs(u - x).max() < 1e-11 * W
    # the flux through the left wall balances the one through the right one
    r = K @ u
    assert abs(r[pts[:, 0] == 0].sum() + r[pts[:, 0] == W].sum()) < 1e-11


def test_cli_prints_the_mesh_quality(run, tmp_path, capsys):
    assert main(["export", str(run), "--format", "msh", "--out", str(tmp_path / "c.msh")]) == 0
    out = capsys.readouterr().out
    assert "mesh quality:" in out and "angles 45 to 90 degrees" in out


def _closure_reference(lattice):
    """The closure as first written: passes over every piece, a dict of points, coordinates kept."""
    pieces, grain, index, pts = [], [], {}, []
    for t, tri in enumerate(np.asarray(lattice).tolist()):
        r, p, q = tri
        if (p[0] - r[0]) * (q[1] - r[1]) - (p[1] - r[1]) * (q[0] - r[0]) < 0:
            p, q = q, p
        for v in (r, p, q):
            if tuple(v) not in index:
                index[tuple(v)] = len(pts)
                pts.append(tuple(v))
        pieces.append([tuple(r), tuple(p), tuple(q)])
        grain.append(t)

    def has(a, b):
        sx, sy = a[0] + b[0], a[1] + b[1]
        return sx % 2 == 0 and sy % 2 == 0 and (sx // 2, sy // 2) in index

    changed = True
    while changed:
        changed, t = False, 0
        while t < len(pieces):
            r, p, q = pieces[t]
            if not (has(p, q) or has(r, p) or has(r, q)):
                t += 1
                continue
            changed = True
            m = ((p[0] + q[0]) >> 1, (p[1] + q[1]) >> 1)
            if m not in index:
                index[m] = len(pts)
                pts.append(m)
            pieces.append([m, q, r])
            grain.append(grain[t])
            pieces[t] = [m, r, p]
    return [[index[v] for v in pc] for pc in pieces], grain, pts


@pytest.mark.parametrize("every", [1, 3])
def test_the_closure_equals_the_sequential_reference_piece_for_piece(last, every):
    """Same pieces, points and order as the plain passes (the bitmap only skips clean pieces).

    Every third grain: grains that share few vertices (more than 2 n points), as a region can be.
    """
    from trisplit.io.export import _conform_nb

    lattice = np.ascontiguousarray(last.lattice[::every])
    tri, grain, x, y = _conform_nb.nvb_closure(lattice, np.int64(0))
    want_tri, want_grain, want_pts = _closure_reference(lattice)
    assert tri.tolist() == want_tri and grain.tolist() == want_grain
    assert np.stack([x, y], axis=1).tolist() == [list(p) for p in want_pts]
    if every > 1:
        assert len(want_pts) > 2 * lattice.shape[0] + 16  # past the first allocation


def test_mesh_quality_equals_the_numpy_formulas_on_any_triangles():
    rng = np.random.default_rng(7)
    pts = rng.random((500, 2))
    tri = rng.integers(0, 500, (20_000, 3))
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
    p = pts[tri]
    a = np.linalg.norm(p[:, 1] - p[:, 2], axis=1)
    b = np.linalg.norm(p[:, 2] - p[:, 0], axis=1)
    c = np.linalg.norm(p[:, 0] - p[:, 1], axis=1)
    cos = np.stack([(b * b + c * c - a * a) / (2 * b * c), (c * c + a * a - b * b) / (2 * c * a),
                    (a * a + b * b - c * c) / (2 * a * b)], axis=1)
    ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    s = (a + b + c) / 2
    area = np.sqrt(np.maximum(s * (s - a) * (s - b) * (s - c), 0.0))
    aspect = (a * b * c / (4 * area)) / (2 * area / s)
    q = mesh_quality(pts, tri)
    assert q["triangles"] == len(tri) and q["under_1_deg"] == int(np.count_nonzero(ang.min(axis=1) < 1.0)) > 0
    assert np.isclose(q["min_angle_deg"], ang.min(), rtol=1e-12)
    assert np.isclose(q["max_angle_deg"], ang.max(), rtol=1e-12)
    assert q["min_aspect"] == aspect.min() and q["max_aspect"] == aspect.max()
