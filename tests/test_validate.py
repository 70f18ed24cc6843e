import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from export_helpers import make_run
from trisplit.cli.main import main
from trisplit.errors import RunDirError
from trisplit.io.export import export, load_frames
from trisplit.io.export.vtu import field_values, frame_mesh, write_mesh_vtu
from trisplit.io.files import read_npz, write_npz
from trisplit.io.validate.files import right_angle_first, snap_to_lattice, validate_path

TILE = "grains tile the specimen (exact, no gap or overlap)"
AREA = "areas sum to the specimen (exact)"
SHAPE = "right-isosceles of their level (exact)"
C_EXACT = "C equals the exact recompute"
TILING = {AREA, TILE, "shapely: areas sum to the specimen", "shapely: union is the specimen",
          "shapely: no overlaps"}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return make_run(tmp_path_factory.mktemp("run"))


@pytest.fixture(scope="module")
def last(run):
    (frame,) = load_frames(run, "last")
    return frame


def _failures(reports):
    out = set()
    for rep in reports.values():
        out |= set(rep.failures)
    return out


def _broken_vtu(frame, path, edit):
    """Write ``frame`` as VTU after ``edit(points, triangles, cell_data)``
    changed the arrays in place (or returned replacements)."""
    mesh = frame_mesh(frame)
    pts, tri = mesh.points.copy(), mesh.cells[0].data.copy()
    cells = {k: v[0].copy() for k, v in mesh.cell_data.items()}
    got = edit(pts, tri, cells)
    if got is not None:
        pts, tri, cells = got
    mesh.points = pts
    mesh.cells[0].data = tri
    mesh.cell_data = {k: [v] for k, v in cells.items()}
    return write_mesh_vtu(mesh, field_values(frame), path)


def test_good_run_and_its_exports_validate(run, tmp_path, capsys):
    reports = validate_path(run)
    assert list(reports)[0].startswith("A ") and list(reports)[-1].startswith("last ")
    assert all(r.ok for r in reports.values()), _failures(reports)
    names = set(next(iter(reports.values())).checks)
    assert TILING | {SHAPE, C_EXACT, "shapely: right-isosceles of their level",
                     "shapely: C equals the shared-edge recompute", "C >= 3", "cell data consistent"} <= names
    export(run, "vtu", out=tmp_path / "c.pvd")
    assert main(["validate", str(tmp_path / "c.pvd")]) == 0
    assert main(["validate", str(tmp_path / "c_last.vtu")]) == 0
    assert main(["validate", str(run)]) == 0
    out = capsys.readouterr().out
    assert "4 of 4 frame(s) valid" in out and "FAIL" not in out


def _move_vertex(pts, tri, cells):
    p = tri[len(tri) // 2, 0]
    pts[p, 0] += 0.01


def _drop_grain(pts, tri, cells):
    keep = np.arange(len(tri)) != 7
    return pts, tri[keep], {k: v[keep] for k, v in cells.items()}


def _overlap(pts, tri, cells):
    # grain 3 replaced by a copy of another grain of the same level: same total area
    lv = cells["level"]
    j = int(np.flatnonzero((lv == lv[3]) & (np.arange(len(lv)) != 3))[0])
    tri[3] = tri[j]


def _wrong_level(pts, tri, cells):
    cells["level"][5] += 1


def _wrong_coordination(pts, tri, cells):
    cells["coordination"][11] += 1


def _c_below_three(pts, tri, cells):
    cells["coordination"][0] = 2


def _wrong_size(pts, tri, cells):
    cells["size_mm"][2] *= 1.001


BROKEN = {
    "moved vertex": (_move_vertex, {"points on the lattice", "shapely: union is the specimen"}),
    "missing grain": (_drop_grain, {AREA, TILE, "shapely: areas sum to the specimen",
                                    "shapely: union is the specimen"}),
    "overlap": (_overlap, {TILE, "shapely: no overlaps", "shapely: union is the specimen"}),
    "wrong level": (_wrong_level, {SHAPE, AREA, "shapely: right-isosceles of their level",
                                   "shapely: areas sum to the specimen", "cell data consistent"}),
    "wrong C": (_wrong_coordination, {C_EXACT, "shapely: C equals the shared-edge recompute",
                                      "cell data consistent"}),
    "C below 3": (_c_below_three, {"C >= 3", C_EXACT, "shapely: C equals the shared-edge recompute"}),
    "wrong size": (_wrong_size, {"cell data consistent"}),
}


@pytest.mark.parametrize("name", list(BROKEN))
def test_broken_vtu_is_caught(last, tmp_path, capsys, name):
    edit, expected = BROKEN[name]
    path = _broken_vtu(last, tmp_path / "bad.vtu", edit)
    failures = _failures(validate_path(path))
    assert expected <= failures, failures
    assert main(["validate", str(path)]) == 1
    out = capsys.readouterr().out
    for check in expected:
        assert f"FAIL  {check}" in out


def test_truncated_vtu_is_caught(run, tmp_path, capsys):
    (path,) = export(run, "vtu", at="last", out=tmp_path / "t.vtu")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    assert _failures(validate_path(path)) == {"readable VTU"}
    assert main(["validate", str(path)]) == 1
    assert "FAIL  readable VTU" in capsys.readouterr().out


def _edit_grains(run, tmp_path, edit):
    bad = tmp_path / "bad_run"
    bad.mkdir()
    for name in ("summary.json", "series.csv", "scene.toml"):
        (bad / name).write_bytes((run / name).read_bytes())
    z = read_npz(run / "grains.npz")
    edit(z)
    write_npz(bad / "grains.npz", z)
    return bad


@pytest.mark.parametrize("name, edit, expected", [
    ("missing grain", lambda z: z.update(leaves=z["leaves"][1:]),
     {AREA, TILE, "shapely: union is the specimen", "grains match summary.json"}),
    ("wrong level", lambda z: z["level"].__setitem__(z["leaves"][4], z["level"][z["leaves"][4]] + 2),
     {AREA, TILE, "cell data consistent", "grains match summary.json"}),
    ("moved grain", lambda z: z["rx"].__setitem__(z["leaves"][9], z["rx"][z["leaves"][9]] + 2**50),
     {TILE, "shapely: no overlaps", "shapely: union is the specimen"}),
    ("duplicated grain", lambda z: z.update(leaves=np.concatenate([z["leaves"][:-1], z["leaves"][:1]])),
     {TILE, "shapely: no overlaps", "cell data consistent"}),
    ("wrong coordination", lambda z: z["cnt"].__setitem__(z["leaves"][6], z["cnt"][z["leaves"][6]] + 1),
     {C_EXACT, "shapely: C equals the shared-edge recompute"}),
])
def test_broken_run_dir_is_caught(run, tmp_path, name, edit, expected):
    bad = _edit_grains(run, tmp_path, edit)
    failures = _failures(validate_path(bad, "last"))
    assert expected <= failures, failures
    assert main(["validate", str(bad), "--at", "last"]) == 1


def test_non_dyadic_d0_validates_after_export(tmp_path):
    run = make_run(tmp_path / "r", "--set", "material.d0=0.3", "--set", "loading.sigma_max=1.0")
    (path,) = export(run, "vtu", at="last", out=tmp_path / "d.vtu")
    reports = validate_path(path)
    assert all(r.ok for r in reports.values()), _failures(reports)


def test_periodic_run_exports_and_validates(tmp_path):
    run = make_run(tmp_path / "p", "--set", "specimen.boundary=periodic",
                   "--set", "specimen.pattern=alternating", "--set", "loading.sigma_max=1.0")
    export(run, "vtu", out=tmp_path / "p.pvd")
    reports = {**validate_path(run), **validate_path(tmp_path / "p.pvd")}
    assert len(reports) >= 4 and all(r.ok for r in reports.values()), _failures(reports)


def test_bad_paths(tmp_path):
    with pytest.raises(RunDirError, match="no such path"):
        validate_path(tmp_path / "nope.vtu")
    (tmp_path / "x.txt").write_text("hi")
    with pytest.raises(RunDirError, match="expected a run directory"):
        validate_path(tmp_path / "x.txt")
    assert main(["validate", str(tmp_path / "nope")]) == 2


@given(st.integers(0, 5), st.integers(0, 7), st.integers(0, 12))
def test_right_angle_vertex_is_found_in_any_order(shift, direction, level):
    from trisplit.engine.lattice import to_float, vertices

    v = to_float(vertices([2**20], [2**20], [direction], [level], 21), 21)
    order = [[0, 1, 2], [1, 2, 0], [2, 0, 1], [0, 2, 1], [2, 1, 0], [1, 0, 2]][shift]
    got = right_angle_first(v[:, order])
    assert np.array_equal(got[0, 0], v[0, 0])
    snapped, ok = snap_to_lattice(got * (1 + 1e-15), level, 2)
    assert ok and np.array_equal(np.sort(snapped.reshape(-1)), np.sort(v.reshape(-1)))


@pytest.mark.slow  # the same, in-process: test_good_run_and_its_exports_validate
def test_real_subprocess_export_then_validate(run, tmp_path):
    import subprocess
    import sys

    out = tmp_path / "s.pvd"
    proc = subprocess.run([sys.executable, "-m", "trisplit.cli.main", "export", str(run), "--format", "vtu",
                           "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    proc = subprocess.run([sys.executable, "-m", "trisplit.cli.main", "validate", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "4 of 4 frame(s) valid" in proc.stdout


@pytest.mark.slow  # 25 random examples: 4-18 s
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzzed_vtu_and_pvd_give_a_verdict_or_one_line(last, tmp_path, data):
    """Corrupted bytes, fields or indices: a report, or a one-line TrisplitError; never a traceback."""
    from trisplit.errors import TrisplitError

    path = tmp_path / "f.vtu"
    mesh = frame_mesh(last)
    fields = field_values(last)
    kind = data.draw(st.sampled_from(["bytes", "field", "index", "level", "pvd"]))
    if kind == "field":
        name = data.draw(st.sampled_from(sorted(fields)))
        fields[name] = data.draw(st.sampled_from([0.0, -1.0, float("nan"), float("inf"), 1e300, 0, -3]))
    elif kind == "index":
        mesh.cells[0].data[data.draw(st.integers(0, len(mesh.cells[0].data) - 1)), 0] = data.draw(
            st.sampled_from([-1, len(mesh.points), 2**31 - 1]))
    elif kind == "level":
        mesh.cell_data["level"][0][0] = data.draw(st.sampled_from([-1, 200, 2**30]))
    write_mesh_vtu(mesh, fields, path)
    if kind == "bytes":
        raw = bytearray(path.read_bytes())
        for _ in range(data.draw(st.integers(1, 4))):
            raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
        path.write_bytes(bytes(raw))
    target = path
    if kind == "pvd":
        target = tmp_path / "f.pvd"
        target.write_text(data.draw(st.sampled_from([
            '<VTKFile><Collection><DataSet file="f.vtu"/></Collection></VTKFile>',
            '<VTKFile><Collection><DataSet timestep="0"/></Collection></VTKFile>',
            "<VTKFile><Collection>", "",
            '<VTKFile><Collection><DataSet file="nope.vtu"/></Collection></VTKFile>'])))
    try:
        reports = validate_path(target)
    except TrisplitError as exc:
        assert "\n" not in str(exc) and str(exc)
        return
    assert reports and all(isinstance(r.ok, bool) for r in reports.values())
    if kind in ("field", "index", "level"):
        assert not all(r.ok for r in reports.values()) or kind == "field"


@pytest.mark.parametrize("shift", [0.0, 0.25])
def test_one_relate_per_pair_gives_the_relate_pattern_verdicts_both_ways(last, shift):
    """Pairs: the overlap and shared-edge verdicts of one DE-9IM matrix per pair i < j are those of
    the intersects query and relate_pattern in either direction (a moved grain overlaps some)."""
    import shapely

    from trisplit.io.validate.geometry import Pairs

    v = right_angle_first(last.verts_d0())
    v[::50] += shift  # every 50th grain slid along x: overlaps and lost contacts
    polys = shapely.polygons(v)
    got = Pairs.of(polys)
    qi, qj = shapely.STRtree(polys).query(polys, predicate="intersects")
    keep = qi < qj
    qi, qj = qi[keep], qj[keep]
    over = shapely.relate_pattern(polys[qi], polys[qj], "T********")
    edge = shapely.relate_pattern(polys[qi], polys[qj], "****1****")
    assert np.array_equal(shapely.relate_pattern(polys[qj], polys[qi], "****1****"), edge)
    mine = got.overlap | got.edge
    assert {(i, j) for i, j, o in zip(qi.tolist(), qj.tolist(), over) if o} == \
        {(i, j) for i, j, o in zip(got.i.tolist(), got.j.tolist(), got.overlap) if o}
    assert {(i, j) for i, j, e in zip(qi.tolist(), qj.tolist(), edge) if e} == \
        {(i, j) for i, j, e in zip(got.i.tolist(), got.j.tolist(), got.edge) if e}
    assert mine.any() and (got.overlap.any() == bool(shift))
