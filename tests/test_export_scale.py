"""Issue 12: exact validation, conforming mesh, streamed outlines, one colour scale, clear refusals."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest
import shapely

from export_helpers import make_run, read_vtu_vtk
from trisplit.cli.main import main
from trisplit.errors import ExportError, RunDirError
from trisplit.io.export import export, load_frames
from trisplit.io.validate.exact import check_lattice, tiling_and_contacts
from trisplit.io.validate.geometry import exact_contacts, shapely_contacts

TILE = "grains tile the specimen (exact, no gap or overlap)"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return make_run(tmp_path_factory.mktemp("run"))


@pytest.fixture(scope="module")
def last(run):
    (frame,) = load_frames(run, "last")
    return frame


def _check(frame, lattice=None, levels=None, coordination=None):
    return check_lattice(frame.lattice if lattice is None else lattice,
                         frame.cells["level"] if levels is None else levels,
                         frame.cells["coordination"] if coordination is None else coordination,
                         frame.nx, frame.ny, frame.S, frame.periodic)


def test_exact_check_passes_and_its_contacts_equal_two_independent_recomputes(last):
    rep = _check(last)
    assert rep.ok, rep.failures
    _, _, pairs, off = tiling_and_contacts(last.lattice, last.nx, last.ny, last.S)
    assert off.size == 0
    mine = {tuple(p) for p in pairs.tolist()}
    assert mine == exact_contacts(last.lattice, last.nx, last.ny, 1 << last.S)
    ref = shapely_contacts(last.verts_d0(), last.nx, last.ny)
    assert mine == {tuple(p) for p in ref.tolist()}


def _moved(f):
    v = f.lattice.copy()
    v[10, 1, 0] += 1 << (f.S - 12)  # a vertex moved by d0/4096, still on a lattice point
    return {"lattice": v}


def _missing(f):
    return {"lattice": f.lattice[1:], "levels": f.cells["level"][1:],
            "coordination": f.cells["coordination"][1:]}


def _overlap(f):
    v, lv = f.lattice.copy(), f.cells["level"]
    j = int(np.flatnonzero((lv == lv[3]) & (np.arange(lv.size) != 3))[0])
    v[3] = v[j]
    return {"lattice": v}


def _level(f):
    lv = f.cells["level"].copy()
    lv[5] += 1
    return {"levels": lv}


def _coordination(f):
    c = f.cells["coordination"].copy()
    c[11] += 1
    return {"coordination": c}


BROKEN = {
    "moved vertex": (_moved, {"right-isosceles of their level (exact)", TILE}),
    "missing grain": (_missing, {"areas sum to the specimen (exact)", TILE}),
    "overlap": (_overlap, {TILE}),
    "wrong level": (_level, {"right-isosceles of their level (exact)", "areas sum to the specimen (exact)"}),
    "wrong coordination": (_coordination, {"C equals the exact recompute"}),
}


@pytest.mark.parametrize("name", list(BROKEN))
def test_exact_check_catches_each_broken_state(last, name):
    edit, expected = BROKEN[name]
    rep = _check(last, **edit(last))
    assert expected <= set(rep.failures), rep.failures
    assert set(rep.failures) <= expected | {"C equals the exact recompute", "C >= 3"}


def test_exact_check_of_a_periodic_run(tmp_path):
    run = make_run(tmp_path / "p", "--set", "specimen.boundary=periodic", "--set", "loading.sigma_max=1.2")
    (f,) = load_frames(run, "last")
    rep = _check(f)
    assert rep.ok, rep.failures
    _, _, pairs, _ = tiling_and_contacts(f.lattice, f.nx, f.ny, f.S, True)
    assert {tuple(p) for p in pairs.tolist()} == exact_contacts(f.lattice, f.nx, f.ny, 1 << f.S, True)


@pytest.mark.slow
def test_exact_check_catches_broken_states_at_a_million_grains(tmp_path):
    run = tmp_path / "big"
    assert main(["run", "--out", str(run), "--quiet", "--set", "loading.max_grains=1000000",
                 "--set", "loading.sigma_max=1e9", "--set", "output.geometry=false"]) == 0
    (f,) = load_frames(run, "last")
    assert f.n > 10**6 and _check(f).ok
    for name, (edit, expected) in BROKEN.items():
        assert expected <= set(_check(f, **edit(f)).failures), name


def test_validate_samples_large_frames_and_full_checks_all(run, monkeypatch, capsys):
    import trisplit.io.validate.files as files

    monkeypatch.setattr(files, "FULL_BELOW", 100)
    rep = files.validate_path(run, "last", sample=300)
    (r,) = rep.values()
    assert r.ok and "shapely sample: no gap or overlap" in r.checks
    assert any("random sample" in n for n in r.notes)
    (r,) = files.validate_path(run, "last", full=True).values()
    assert "shapely: no overlaps" in r.checks and not any("sample" in k for k in r.checks)
    assert main(["validate", str(run), "--at", "all", "--sample", "300"]) == 0
    out = capsys.readouterr().out
    announced = int(out.split("checks (")[1].split(")")[0])
    reported = max(int(line.split("(")[-1].split(" ")[0]) for line in out.splitlines() if ": ok (" in line)
    assert announced == reported


def test_deep_run_validates_without_float_false_alarms(tmp_path, capsys):
    run = tmp_path / "deep"
    assert main(["run", "--out", str(run), "--quiet", "--set", "breakage.rule=palmer-sanderson",
                 "--set", "breakage.p=0.52", "--set", "loading.max_level=113",
                 "--set", "loading.max_grains=20000"]) == 0
    (f,) = load_frames(run, "last")
    assert int(f.cells["level"].max()) > 100  # deeper than float64 holds exactly
    assert main(["validate", str(run), "--at", "last"]) == 0
    out = capsys.readouterr().out
    assert "shapely skipped" in out and "FAIL" not in out


def test_conforming_vtu_is_a_valid_coverage_read_by_vtk(run, last, tmp_path):
    from trisplit.io.export.conforming import conforming_polygons

    pts, conn, offs = conforming_polygons(last)
    starts = np.concatenate([[0], offs[:-1]])
    polys = np.array([shapely.Polygon(pts[conn[a:b]]) for a, b in zip(starts, offs)])
    assert not shapely.coverage_is_valid(shapely.polygons(last.verts_mm()))  # hanging nodes
    assert shapely.coverage_is_valid(polys)
    assert shapely.area(polys).sum() == pytest.approx(25 * 0.5**2, rel=1e-12)
    np.testing.assert_allclose(shapely.area(polys), 0.5 * last.cells["size_mm"] ** 2, rtol=1e-12)
    assert int(offs[-1]) > 3 * last.n  # the hanging nodes are in
    (path,) = export(run, "vtu", at="last", out=tmp_path / "c.vtu", conforming=True)
    got = _read_polygons_vtk(path)
    assert got["n_cells"] == last.n and set(got["types"]) == {7}  # VTK_POLYGON
    np.testing.assert_array_equal(got["cells"]["grain_id"], last.cells["grain_id"])
    assert main(["export", str(run), "--format", "png", "--conforming"]) == 2


def _read_polygons_vtk(path):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

    reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(path))
    reader.Update()
    grid = reader.GetOutput()
    cd = grid.GetCellData()
    return {"n_cells": grid.GetNumberOfCells(),
            "types": {grid.GetCellType(i) for i in range(grid.GetNumberOfCells())},
            "cells": {cd.GetArrayName(i): vtk_to_numpy(cd.GetArray(i))
                      for i in range(cd.GetNumberOfArrays())}}


def test_msh_reads_back_with_meshio_as_a_conforming_triangulation(run, last, tmp_path):
    import meshio

    (path,) = export(run, "msh", out=tmp_path / "c.msh")
    mesh = meshio.read(path)
    tri = mesh.cells_dict["triangle"]
    p = mesh.points[:, :2]
    a, b = p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]]
    area = 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    assert area.min() > 0 and area.sum() == pytest.approx(25 * 0.25, rel=1e-12)
    gid = np.concatenate(mesh.cell_data["grain_id"])
    assert set(gid.tolist()) == set(last.cells["grain_id"].tolist())
    assert shapely.coverage_is_valid(shapely.polygons(p[tri]))


def test_svg_outlines_have_fill_stroke_and_y_down(run, last, tmp_path):
    (path,) = export(run, "svg", out=tmp_path / "o.svg")
    root = ET.parse(path).getroot()
    ns = "{http://www.w3.org/2000/svg}"
    groups = [g for g in root.iter(f"{ns}g") if "fill" in g.attrib]
    assert groups and all(g.attrib["fill"].startswith("#") for g in groups)
    assert root.find(f"{ns}g").attrib["stroke"].startswith("#")
    polys = list(root.iter(f"{ns}polygon"))
    assert len(polys) == last.n
    H = float(root.attrib["viewBox"].split()[3])
    unit = 2.5 / H  # mm per SVG unit
    # y down: every polygon is the mirror image (y -> 2.5 mm - y) of a grain, as a set
    def back(p):
        x, y = (float(c) for c in p.split(","))
        return round(x * unit, 9), round(2.5 - y * unit, 9)

    drawn = {tuple(sorted(back(p) for p in poly.attrib["points"].split())) for poly in polys}
    grains = {tuple(sorted((round(x, 9), round(y, 9)) for x, y in tri)) for tri in last.verts_mm().tolist()}
    assert drawn == grains


def test_dxf_reads_back_with_ezdxf(run, last, tmp_path):
    ezdxf = pytest.importorskip("ezdxf")
    (path,) = export(run, "dxf", out=tmp_path / "o.dxf")
    doc = ezdxf.readfile(path)
    lines = list(doc.modelspace().query("POLYLINE"))
    assert len(lines) == last.n and all(pl.is_closed for pl in lines)
    pts = np.array([tuple(v.dxf.location)[:2] for v in lines[0].vertices])
    assert pts.shape == (3, 2) and pts.min() >= 0 and pts.max() <= 2.5


def test_png_and_the_array_figure_share_one_size_scale(run, last):
    from trisplit.io.export._colors import color_scale
    from trisplit.plots.paper import fractured_array

    values, norm, cmap, label = color_scale(last, "size")
    fig = fractured_array(last.verts_mm(), last.cells["level"], last.d0)
    pc = fig.axes[0].collections[0]
    assert pc.get_cmap().name == cmap.name and type(pc.norm) is type(norm)
    assert (pc.norm.vmin, pc.norm.vmax) == (norm.vmin, norm.vmax)
    np.testing.assert_allclose(pc.to_rgba(pc.get_array()), cmap(norm(values)))
    big = int(np.argmax(values))
    assert cmap(norm(values[big]))[0] > 0.8  # large grains yellow, in both


@pytest.mark.parametrize("roi, message", [
    ("5,5,6,6", "expected a rectangle meeting the specimen"),
    ("-2,-2,-1,-1", "expected a rectangle meeting the specimen"),
])
@pytest.mark.parametrize("fmt", ["png", "svg", "dxf", "ply"])
def test_roi_off_the_specimen_is_refused_in_one_line(run, tmp_path, capsys, fmt, roi, message):
    out = tmp_path / f"r.{fmt}"
    assert main(["export", str(run), "--format", fmt, f"--roi={roi}", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--roi '{roi}': {message}" in err and not out.exists()
    with pytest.raises(ExportError, match="roi="):
        export(run, fmt, roi=roi, out=out)


def test_no_geometry_names_the_scene_keys(tmp_path, capsys):
    run = make_run(tmp_path / "ng", "--set", "output.geometry=false", "--set", "output.state=false")
    assert main(["export", str(run), "--format", "vtu"]) == 2
    err = capsys.readouterr().err
    assert "output.geometry" in err and err.count("\n") == 1
    with pytest.raises(RunDirError, match="output.geometry"):
        load_frames(run, "all")


def test_vtu_with_bad_indices_or_d0_is_one_line_exit_2(last, tmp_path, capsys):
    from trisplit.io.export.vtu import field_values, frame_mesh, write_mesh_vtu

    mesh = frame_mesh(last)
    mesh.cells[0].data[0, 0] = len(mesh.points) + 5
    bad = write_mesh_vtu(mesh, field_values(last), tmp_path / "i.vtu")
    assert main(["validate", str(bad)]) == 2
    assert "expected cell point indices" in capsys.readouterr().err
    for d0 in (0.0, float("nan")):
        fields = {**field_values(last), "d0_mm": d0}
        path = write_mesh_vtu(frame_mesh(last), fields, tmp_path / "d.vtu")
        assert main(["validate", str(path)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "d0_mm" in err


def test_vtu_matches_vtk_and_keeps_exact_points(run, last, tmp_path):
    (path,) = export(run, "vtu", at="last", out=tmp_path / "x.vtu")
    got = read_vtu_vtk(path)
    pts, tri = last.shared_points()
    np.testing.assert_array_equal(got["points"][:, :2], pts)
    np.testing.assert_array_equal(got["conn"], tri)
